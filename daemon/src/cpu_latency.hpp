// A PM QoS CPU latency request (/dev/cpu_dma_latency), held while the sending thread runs.
#pragma once

#include <cstdint>  // int32_t

namespace pinarrayd {

// While held, idle CPUs stay in states that wake within `us` microseconds. With 0 they stay in
// the shallowest one, so waking the sending thread (a message, a deadline) costs microseconds
// instead of a deep-idle exit, or in a VM a halted vCPU's round trip through the host. The
// kernel drops the request when the file is closed, also when the process dies.
class CpuLatencyRequest {
 public:
  CpuLatencyRequest() = default;
  ~CpuLatencyRequest() { release(); }
  CpuLatencyRequest(const CpuLatencyRequest&) = delete;
  CpuLatencyRequest& operator=(const CpuLatencyRequest&) = delete;

  // False when not permitted (the device is root's, and hidden by PrivateDevices): nothing
  // changes then, as with SCHED_FIFO and mlockall.
  bool acquire(int32_t us);
  void release();
  bool held() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

}  // namespace pinarrayd
