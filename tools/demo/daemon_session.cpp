// DaemonSession: start pinarrayd on the sim bus (pinarray::DaemonProcess), talk to it over real LCM
// multicast.
#include "daemon_session.hpp"

#include <unistd.h>  // getpid

#include <chrono>     // std::chrono::steady_clock
#include <cmath>      // std::fabs, std::isnan
#include <stdexcept>  // std::runtime_error
#include <vector>     // std::vector

namespace pinarray::demo {

namespace {
double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

DaemonSession::DaemonSession(const std::string& daemon, int rows, int cols, double t_msg_s) {
  // A port of our own so that parallel runs (ctest -j) and other LCM users do not interfere.
  const int port = 20000 + static_cast<int>(getpid() % 20000);
  url_ = "udpm://239.255.76.67:" + std::to_string(port) + "?ttl=0";
  prefix_ = "DEMO_";
  lcm_ = new lcm::LCM(url_);
  if (!lcm_->good()) throw std::runtime_error("LCM could not start on " + url_);
  lcm_->subscribe(prefix_ + "STATUS", &DaemonSession::on_status, this);
  lcm_->subscribe(prefix_ + "ARRAY", &DaemonSession::on_array, this);

  const std::vector<std::string> args = {"--bus",     "sim",
                                         "--rows",    std::to_string(rows),
                                         "--cols",    std::to_string(cols),
                                         "--lcm-url", url_,
                                         "--prefix",  prefix_,
                                         "--t-msg",   std::to_string(t_msg_s)};
  daemon_ = std::make_unique<DaemonProcess>(daemon, args);
  const double t_end = now_s() + 15.0;
  while (!(status_ && array_) && now_s() < t_end) pump(0.1);
  if (!(status_ && array_)) throw std::runtime_error("pinarrayd did not report status on " + url_);
}

DaemonSession::~DaemonSession() {
  daemon_.reset();  // SIGTERM, then wait for it
  delete lcm_;
}

void DaemonSession::send(const pinarray::plan_t& plan) {
  lcm_->publish(prefix_ + "PLAN", &plan);
}

void DaemonSession::on_status(const lcm::ReceiveBuffer*, const std::string&,
                              const pinarray::status_t* s) {
  status_ = *s;
}

void DaemonSession::on_array(const lcm::ReceiveBuffer*, const std::string&,
                             const pinarray::array_state_t* a) {
  array_ = *a;
}

bool DaemonSession::pump(double seconds) {
  const int ms = static_cast<int>(seconds * 1000);
  return lcm_->handleTimeout(ms) > 0;
}

bool DaemonSession::wait_settled(int64_t plan_id, double tol, double timeout_s) {
  const double t_end = now_s() + timeout_s;
  double still_since = -1;
  while (now_s() < t_end) {
    pump(0.05);
    if (!status_ || status_->current_plan_id != plan_id || status_->queue_depth != 0) {
      still_since = -1;
      continue;
    }
    bool settled = array_.has_value();
    if (settled) {
      for (size_t i = 0; i < array_->position.size(); ++i) {
        if (std::isnan(array_->position[i])) continue;
        if (std::fabs(array_->position[i] - array_->target[i]) > tol) settled = false;
      }
    }
    if (!settled) {
      still_since = -1;
    } else if (still_since < 0) {
      still_since = now_s();
    } else if (now_s() - still_since >= 0.1) {
      return true;
    }
  }
  return false;
}

}  // namespace pinarray::demo
