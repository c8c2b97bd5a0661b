// Raw SocketCAN sockets for pinarray-sim's hardware-in-the-loop mode (vcan or a real bus).
#pragma once

#include <string>  // std::string
#include <vector>  // std::vector

#include "pinarray/protocol.h"     // pa_frame
#include "pinarray/sim/array.hpp"  // SimArray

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

// Hardware in the loop: bus b of the array is ports[b]. attach() routes the modules' frames to
// the sockets; each hil_step() hands every received frame to its bus's modules, then advances
// the simulation one sub-step (call it once per dt of wall time for real time).
void attach(SimArray& a, const std::vector<SocketCanPort*>& ports);
void hil_step(SimArray& a, const std::vector<SocketCanPort*>& ports);

}  // namespace pinarray::sim
