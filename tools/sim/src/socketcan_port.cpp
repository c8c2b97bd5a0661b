// Raw AF_CAN socket: bind to an interface, non-blocking receive and send of classical frames.
#include "pinarray/sim/socketcan_port.hpp"

#include <linux/can.h>      // struct can_frame, CAN_*_FLAG
#include <linux/can/raw.h>  // CAN_RAW
#include <net/if.h>         // if_nametoindex
#include <sys/socket.h>     // socket, bind
#include <unistd.h>         // read, write, close

#include <cerrno>     // errno
#include <cstring>    // std::strerror, std::memcpy
#include <stdexcept>  // std::runtime_error, std::invalid_argument
#include <string>     // std::to_string

namespace pinarray::sim {

SocketCanPort::SocketCanPort(const std::string& iface) : name_(iface) {
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0) {
    throw std::runtime_error("socket(PF_CAN): " + std::string(std::strerror(errno)) +
                             " (no SocketCAN in this kernel? run it in the vcan VM)");
  }
  const unsigned idx = ::if_nametoindex(iface.c_str());
  if (idx == 0) {
    ::close(fd_);
    throw std::runtime_error("no CAN interface " + iface);
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(idx);
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd_);
    throw std::runtime_error("bind " + iface + ": " + why);
  }
}

SocketCanPort::~SocketCanPort() {
  if (fd_ >= 0) ::close(fd_);
}

void SocketCanPort::receive_all(std::vector<pa_frame>& out) {
  for (;;) {
    can_frame cf;
    const ssize_t n = ::read(fd_, &cf, sizeof cf);
    if (n != static_cast<ssize_t>(sizeof cf)) return;  // EAGAIN, or a short read
    if (cf.can_id & (CAN_ERR_FLAG | CAN_RTR_FLAG | CAN_EFF_FLAG)) continue;
    pa_frame f{};
    f.id = static_cast<uint16_t>(cf.can_id & CAN_SFF_MASK);
    f.dlc = cf.len > 8 ? 8 : cf.len;
    std::memcpy(f.data, cf.data, 8);
    out.push_back(f);
  }
}

bool SocketCanPort::send(const pa_frame& f) {
  can_frame cf{};
  cf.can_id = f.id & CAN_SFF_MASK;
  cf.len = f.dlc > 8 ? 8 : f.dlc;
  std::memcpy(cf.data, f.data, 8);
  if (::write(fd_, &cf, sizeof cf) != static_cast<ssize_t>(sizeof cf)) {
    ++send_failures_;
    return false;
  }
  return true;
}

void attach(SimArray& a, const std::vector<SocketCanPort*>& ports) {
  if (static_cast<int>(ports.size()) != a.buses()) {
    throw std::invalid_argument("the array has " + std::to_string(a.buses()) + " buses, " +
                                std::to_string(ports.size()) + " interfaces given");
  }
  a.on_module_tx = [ports](int b, const pa_frame& f) { ports[static_cast<size_t>(b)]->send(f); };
}

void hil_step(SimArray& a, const std::vector<SocketCanPort*>& ports) {
  static thread_local std::vector<pa_frame> rx;
  for (size_t b = 0; b < ports.size(); ++b) {
    rx.clear();
    ports[b]->receive_all(rx);
    for (const pa_frame& f : rx) a.inject(static_cast<int>(b), f);
  }
  a.run_until(a.now_ns() + static_cast<int64_t>(a.config().dt_s * 1e9 + 0.5));
}

}  // namespace pinarray::sim
