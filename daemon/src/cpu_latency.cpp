// PM QoS CPU latency request: open /dev/cpu_dma_latency, write the bound, keep it open.
#include "cpu_latency.hpp"

#include <fcntl.h>   // open, O_WRONLY, O_CLOEXEC
#include <unistd.h>  // write, close

namespace pinarrayd {

bool CpuLatencyRequest::acquire(int32_t us) {
  release();
  const int fd = open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
  if (fd < 0) return false;
  // The interface takes a binary s32 in microseconds; the request lasts while fd is open.
  if (write(fd, &us, sizeof(us)) != static_cast<ssize_t>(sizeof(us))) {
    close(fd);
    return false;
  }
  fd_ = fd;
  return true;
}

void CpuLatencyRequest::release() {
  if (fd_ < 0) return;
  close(fd_);
  fd_ = -1;
}

}  // namespace pinarrayd
