// A pinarrayd child process on its embedded simulated bus, and an LCM client to drive it.
#pragma once

#include <lcm/lcm-cpp.hpp>  // lcm::LCM

#include <memory>    // std::unique_ptr
#include <optional>  // std::optional
#include <string>    // std::string

#include "pinarray/array_state_t.hpp"   // pinarray::array_state_t
#include "pinarray/daemon_process.hpp"  // pinarray::DaemonProcess
#include "pinarray/plan_t.hpp"          // pinarray::plan_t
#include "pinarray/status_t.hpp"        // pinarray::status_t

namespace pinarray::demo {

class DaemonSession {
 public:
  // Starts `daemon --bus sim --rows R --cols C` on a private LCM port (ttl=0) and channel prefix,
  // and waits for its first status. Throws std::runtime_error if it does not come up.
  DaemonSession(const std::string& daemon, int rows, int cols, double t_msg_s);
  ~DaemonSession();  // SIGTERM, then waits for the child
  DaemonSession(const DaemonSession&) = delete;
  DaemonSession& operator=(const DaemonSession&) = delete;

  void send(const pinarray::plan_t& plan);
  // Until the daemon reports plan_id done (queue empty) and every module's position is within
  // tol strokes of its target for 0.1 s; false on timeout.
  bool wait_settled(int64_t plan_id, double tol, double timeout_s);
  const std::optional<pinarray::array_state_t>& array() const { return array_; }
  const std::optional<pinarray::status_t>& status() const { return status_; }
  const std::string& url() const { return url_; }

 private:
  void on_status(const lcm::ReceiveBuffer*, const std::string&, const pinarray::status_t* s);
  void on_array(const lcm::ReceiveBuffer*, const std::string&, const pinarray::array_state_t* a);
  bool pump(double seconds);

  std::string url_, prefix_;
  std::unique_ptr<DaemonProcess> daemon_;
  lcm::LCM* lcm_ = nullptr;
  std::optional<pinarray::status_t> status_;
  std::optional<pinarray::array_state_t> array_;
};

}  // namespace pinarray::demo
