// Shared rig of the daemon's AF_CAN tests: skip without vcan0, run the real pinarrayd on it,
// capture every frame with a raw socket and kernel timestamps, publish plans over LCM.
#pragma once

#include <gtest/gtest.h>  // GTEST_SKIP, ADD_FAILURE

#include <linux/can.h>      // can_frame, sockaddr_can, CAN_ERR_FLAG
#include <linux/can/raw.h>  // CAN_RAW
#include <net/if.h>         // if_nametoindex
#include <poll.h>           // poll
#include <sys/socket.h>     // socket, recvmsg
#include <unistd.h>         // getpid

#include <algorithm>  // std::sort
#include <atomic>     // std::atomic
#include <cmath>      // std::fabs
#include <cstdlib>    // std::system
#include <chrono>     // std::chrono
#include <cstring>    // std::memcpy
#include <memory>     // std::unique_ptr
#include <mutex>      // std::mutex
#include <string>     // std::string
#include <thread>     // std::thread
#include <vector>     // std::vector

#include <lcm/lcm-cpp.hpp>  // lcm::LCM

#include "pinarray/daemon_process.hpp"  // pinarray::DaemonProcess
#include "pinarray/plan_t.hpp"          // pinarray::plan_t
#include "pinarray/status_t.hpp"        // pinarray::status_t
#include "test_helpers.hpp"             // testing_pa::*

namespace vcan {

struct Cap {
  pa_frame f;
  int64_t t_ns;  // kernel receive timestamp (CLOCK_REALTIME)
};

// Why the AF_CAN tests cannot run here, or empty.
inline std::string unavailable(const char* ifname = "vcan0") {
  const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return "no AF_CAN in this kernel (runs in the vcan VM: tests/vcan/run.sh)";
  close(fd);
  if (if_nametoindex(ifname) == 0)
    return std::string("no ") + ifname + " (ip link add dev vcan0 type vcan)";
  return "";
}

inline int sh(const std::string& cmd) {
  return std::system(cmd.c_str());
}

class Capture {
 public:
  explicit Capture(const char* ifname = "vcan0") {
    fd_ = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    const int one = 1;
    setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof(one));
    int rcv = 4 << 20;
    setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcv, sizeof(rcv));
    sockaddr_can a{};
    a.can_family = AF_CAN;
    a.can_ifindex = static_cast<int>(if_nametoindex(ifname));
    bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a));
    th_ = std::thread([this] { loop(); });
  }
  ~Capture() {
    run_ = false;
    th_.join();
    close(fd_);
  }
  std::vector<Cap> frames() {
    std::lock_guard<std::mutex> lk(mu_);
    return v_;
  }
  void clear() {
    std::lock_guard<std::mutex> lk(mu_);
    v_.clear();
  }
  // Wait until pred(frames) holds or timeout.
  template <typename P>
  bool wait(P pred, double seconds) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end) {
      if (pred(frames())) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return pred(frames());
  }

 private:
  void loop() {
    while (run_) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 50) <= 0) continue;
      can_frame cf{};
      iovec iov{&cf, sizeof(cf)};
      alignas(cmsghdr) char ctrl[CMSG_SPACE(sizeof(timespec))];
      msghdr m{};
      m.msg_iov = &iov;
      m.msg_iovlen = 1;
      m.msg_control = ctrl;
      m.msg_controllen = sizeof(ctrl);
      if (recvmsg(fd_, &m, 0) != static_cast<ssize_t>(sizeof(cf))) continue;  // down: ENETDOWN
      Cap c{};
      for (cmsghdr* h = CMSG_FIRSTHDR(&m); h; h = CMSG_NXTHDR(&m, h)) {
        if (h->cmsg_level == SOL_SOCKET && h->cmsg_type == SO_TIMESTAMPNS) {
          timespec ts;
          std::memcpy(&ts, CMSG_DATA(h), sizeof(ts));
          c.t_ns = static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
        }
      }
      if (cf.can_id & (CAN_ERR_FLAG | CAN_EFF_FLAG | CAN_RTR_FLAG)) continue;
      c.f.id = static_cast<uint16_t>(cf.can_id);
      c.f.dlc = cf.can_dlc;
      std::memcpy(c.f.data, cf.data, 8);
      std::lock_guard<std::mutex> lk(mu_);
      v_.push_back(c);
    }
  }
  int fd_ = -1;
  std::atomic<bool> run_{true};
  std::mutex mu_;
  std::vector<Cap> v_;
  std::thread th_;
};

// The real daemon on vcan0, and an LCM client on the daemon's own multicast port.
class Daemon {
 public:
  explicit Daemon(std::vector<std::string> extra) {
    port_ = 20000 + static_cast<int>((getpid() * 131 +
                                      std::chrono::steady_clock::now().time_since_epoch().count()) %
                                     40000);
    url_ = "udpm://239.255.76.67:" + std::to_string(port_) + "?ttl=0";
    std::vector<std::string> args{"--bus", "socketcan", "--interface", "vcan0", "--lcm-url", url_};
    args.insert(args.end(), extra.begin(), extra.end());
    proc_ = std::make_unique<pinarray::DaemonProcess>(PINARRAYD_BIN, args);
    lcm_ = std::make_unique<lcm::LCM>(url_);
    lcm_->subscribe("PINARRAY_STATUS", &Daemon::on_status, this);
    th_ = std::thread([this] {
      while (run_) lcm_->handleTimeout(20);
    });
  }
  ~Daemon() {
    stop();
    run_ = false;
    th_.join();
  }
  int stop() { return proc_->stop(); }
  bool alive() { return proc_->alive(); }
  void publish(const pinarray::plan_t& p) { lcm_->publish("PINARRAY_PLAN", &p); }
  pinarray::status_t status() {
    std::lock_guard<std::mutex> lk(mu_);
    return status_;
  }
  bool have_status() {
    std::lock_guard<std::mutex> lk(mu_);
    return got_;
  }
  // Wait for a status that counts at least `frames` frames sent (status is ~10 Hz).
  bool wait_frames_sent(int64_t frames, double s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(s);
    while (std::chrono::steady_clock::now() < end) {
      if (have_status() && status().frames_sent >= frames) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  bool wait_status(double s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(s);
    while (!have_status() && std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return have_status();
  }

 private:
  void on_status(const lcm::ReceiveBuffer*, const std::string&, const pinarray::status_t* s) {
    std::lock_guard<std::mutex> lk(mu_);
    status_ = *s;
    got_ = true;
  }
  int port_ = 0;
  std::string url_;
  std::unique_ptr<pinarray::DaemonProcess> proc_;
  std::unique_ptr<lcm::LCM> lcm_;
  std::atomic<bool> run_{true};
  std::thread th_;
  std::mutex mu_;
  pinarray::status_t status_{};
  bool got_ = false;
};

inline std::vector<pa_frame> only(const std::vector<Cap>& v, uint8_t fc) {
  std::vector<pa_frame> out;
  for (const Cap& c : v) {
    if (PA_ID_FC(c.f.id) == fc) out.push_back(c.f);
  }
  return out;
}

// Interval statistics of consecutive timestamps, in microseconds: p50, p99, max of |dt - T|.
struct Periods {
  double p50_err, p99_err, max_err, median_dt;
  size_t n;
};
inline Periods periods(const std::vector<int64_t>& t, double t_us) {
  std::vector<double> err, dt;
  for (size_t i = 1; i < t.size(); ++i) {
    const double d = static_cast<double>(t[i] - t[i - 1]) / 1000.0;
    dt.push_back(d);
    err.push_back(std::fabs(d - t_us));
  }
  Periods p{0, 0, 0, 0, dt.size()};
  if (dt.empty()) return p;
  std::sort(err.begin(), err.end());
  std::sort(dt.begin(), dt.end());
  p.p50_err = err[err.size() / 2];
  p.p99_err = err[static_cast<size_t>(0.99 * static_cast<double>(err.size() - 1))];
  p.max_err = err.back();
  p.median_dt = dt[dt.size() / 2];
  return p;
}

// A raw-display plan of n DCT1D frames whose amplitude field numbers them 0 .. n-1, and the
// number a captured frame carries: loss and reordering show as gaps and inversions.
inline pinarray::plan_t numbered_plan(int n, int64_t id) {
  std::vector<pinarray::plan_item_t> items;
  for (int i = 0; i < n; ++i) items.push_back(testing_pa::item(PA_K_T_DCT1D, 0, {i, 1}));
  return testing_pa::plan(items, pinarray::plan_t::DISPLAY_RAW, false, id);
}
inline int frame_number(const pa_frame& f) {
  return static_cast<int16_t>(f.data[0] | (f.data[1] << 8));
}

}  // namespace vcan
