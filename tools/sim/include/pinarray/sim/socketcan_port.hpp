// Raw SocketCAN sockets for pinarray-sim's hardware-in-the-loop mode (vcan or a real bus).
#pragma once

#include <string>  // std::string
#include <vector>  // std::vector

#include "pinarray/protocol.h"  // pa_frame

namespace pinarray::sim {

class SocketCanPort {
 public:
  // Opens and binds a raw CAN socket (non-blocking); throws std::runtime_error with the reason
  // (no AF_CAN in this kernel, no such interface, ...).
  explicit SocketCanPort(const std::string& iface);
  ~SocketCanPort();
  SocketCanPort(const SocketCanPort&) = delete;
  SocketCanPort& operator=(const SocketCanPort&) = delete;
  // Every classical data frame waiting (error, remote and extended frames are skipped).
  void receive_all(std::vector<pa_frame>& out);
  // Send one frame; false if the kernel queue is full or the interface is down (counted).
  bool send(const pa_frame& f);
  int fd() const { return fd_; }
  const std::string& name() const { return name_; }
  long long send_failures() const { return send_failures_; }

 private:
  int fd_ = -1;
  std::string name_;
  long long send_failures_ = 0;
};

}  // namespace pinarray::sim
