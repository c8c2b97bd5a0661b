// Hardware in the loop on real SocketCAN vcan (runs in the vcan VM): simulated modules on vcan0
// answer a raw host, follow the real pinarrayd, and show the delay experiments' timing.
#include <gtest/gtest.h>  // TEST, GTEST_SKIP, EXPECT_*

#include <atomic>  // std::atomic
#include <chrono>  // std::chrono
#include <cmath>   // std::abs
#include <cstdio>  // std::printf
#include <memory>  // std::unique_ptr
#include <mutex>   // std::mutex
#include <string>  // std::string
#include <thread>  // std::thread
#include <vector>  // std::vector

#include <lcm/lcm-cpp.hpp>  // lcm::LCM

#include "pinarray/daemon_process.hpp"      // pinarray::DaemonProcess
#include "pinarray/plan_t.hpp"              // pinarray::plan_t
#include "pinarray/sim/array.hpp"           // SimArray
#include "pinarray/sim/socketcan_port.hpp"  // SocketCanPort, attach, hil_step
#include "vcan_rig.hpp"                     // vcan::Daemon, vcan::unavailable
#include "pinarray/protocol.h"              // PA_LAYOUT_HASH

using namespace pinarray::sim;
using Clock = std::chrono::steady_clock;

using vcan::unavailable;

namespace {

// N simulated modules on vcan0, stepped in real time by a thread (1 ms steps).
class HilArray {
 public:
  explicit HilArray(int rows, int cols, bool home) : port_("vcan0") {
    ArrayConfig c;
    c.rows = rows;
    c.cols = cols;
    c.buses = 1;
    a_ = std::make_unique<SimArray>(c);
    attach(*a_, {&port_});
    if (home) {
      pa_msg m{};
      for (uint8_t k : {uint8_t{PA_K_CTL_ENABLE}, uint8_t{PA_K_CTL_HOME}}) {
        m.kind = k;
        pa_frame f;
        pa_encode(&m, &f, nullptr);
        a_->inject(0, f);
      }
    }
    th_ = std::thread([this] {
      const auto t0 = Clock::now();
      while (run_) {
        {
          std::lock_guard<std::mutex> lk(mu_);
          hil_step(*a_, {&port_});
        }
        std::this_thread::sleep_until(t0 + std::chrono::nanoseconds(a_->now_ns()));
      }
    });
  }
  ~HilArray() {
    run_ = false;
    th_.join();
  }
  template <typename F>
  void with(F f) {
    std::lock_guard<std::mutex> lk(mu_);
    f(*a_);
  }

 private:
  SocketCanPort port_;
  std::unique_ptr<SimArray> a_;
  std::mutex mu_;
  std::atomic<bool> run_{true};
  std::thread th_;
};

pa_frame enc(pa_msg m) {
  pa_frame f;
  EXPECT_EQ(pa_encode(&m, &f, nullptr), PA_OK);
  return f;
}

// The real daemon on vcan0 (the AF_CAN tests' rig): its own LCM port, 2 x 2 or 1 x N, 5 ms.
std::unique_ptr<vcan::Daemon> daemon_on_vcan(int rows, int cols) {
  auto d = std::make_unique<vcan::Daemon>(
      std::vector<std::string>{"--rows", std::to_string(rows), "--cols", std::to_string(cols),
                               "--no-realtime", "--t-msg", "0.005"});
  // Its first status: subscribed to plans (a plan published before that would be lost). A hang
  // guard: a daemon starts in well under a second, also in the TCG VM.
  EXPECT_TRUE(d->wait_status(30)) << "pinarrayd on vcan0 published no status";
  return d;
}

pinarray::plan_t plan_of(const std::vector<pa_msg>& items, int64_t id) {
  pinarray::plan_t p{};
  p.version = pinarray::plan_t::VERSION;
  p.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
  p.first_item = 0;  // a whole plan, not a streamed part
  p.more = false;
  p.plan_id = id;
  p.source = "vcan_sim_hil";
  p.display = pinarray::plan_t::DISPLAY_PROGRESSIVE;
  for (const pa_msg& m : items) {
    pinarray::plan_item_t it{};
    it.kind = m.kind;
    it.node = m.node;
    it.replace = m.replace != 0;
    for (int k = 0; k < 7; ++k) it.field[k] = m.f[k];
    p.items.push_back(it);
  }
  p.num_items = static_cast<int32_t>(p.items.size());
  return p;
}
}  // namespace

TEST(VcanSimHil, ModulesHomeFollowASetpointAndAnswerFeedback) {
  const std::string why = unavailable();
  if (!why.empty()) GTEST_SKIP() << why;
  HilArray hil(2, 2, false);
  SocketCanPort host("vcan0");
  pa_msg m{};
  m.kind = PA_K_CTL_ENABLE;
  host.send(enc(m));
  m.kind = PA_K_CTL_HOME;
  host.send(enc(m));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  pa_msg sp{};
  sp.kind = PA_K_SETPOINT;
  sp.node = 2;
  sp.f[PA_SETPOINT_VALUE] = 16384;  // level + 0.25 stroke
  host.send(enc(sp));
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  std::vector<pa_frame> rx;
  host.receive_all(rx);  // heartbeats so far
  pa_msg fb{};
  fb.kind = PA_K_CTL_FEEDBACK;
  fb.node = 2;
  host.send(enc(fb));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  host.receive_all(rx);
  int heartbeats = 0;
  bool got_fb = false;
  for (const pa_frame& f : rx) {
    pa_msg d;
    ASSERT_EQ(pa_decode(&f, &d), PA_OK);
    if (d.kind == PA_K_HEARTBEAT) {
      ++heartbeats;
      EXPECT_EQ(static_cast<uint32_t>(d.f[PA_HEARTBEAT_LAYOUT_HASH]), PA_LAYOUT_HASH);
    }
    if (d.kind == PA_K_FEEDBACK && d.node == 2) {
      got_fb = true;
      EXPECT_NEAR(d.f[PA_FEEDBACK_POSITION] / 65536.0, 0.75, 0.01);
      EXPECT_EQ(d.f[PA_FEEDBACK_TARGET], 32768 + 16384);
      EXPECT_TRUE(d.f[PA_FEEDBACK_FLAGS] & PA_FLAG_HOMED);
    }
  }
  EXPECT_TRUE(got_fb);
  EXPECT_GE(heartbeats, 4);  // every module about once a second
  hil.with([](SimArray& a) {
    EXPECT_NEAR(a.module(1).actuator().position_mm(), 52.5, 0.7);
    EXPECT_NEAR(a.module(0).actuator().position_mm(), 35.0, 0.7);
  });
}

TEST(VcanSimHil, DaemonPlanDrivesTheSimulatedModules) {
  const std::string why = unavailable();
  if (!why.empty()) GTEST_SKIP() << why;
  HilArray hil(2, 2, true);
  const auto d = daemon_on_vcan(2, 2);
  ASSERT_TRUE(d->alive());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // homing
  pa_msg t{};
  t.kind = PA_K_T_DCT1D;
  t.replace = 1;
  t.f[PA_T_DCT1D_A] = 4096;  // a_0: every module +0.25 stroke
  d->publish(plan_of({t}, 1));
  // Until every module is there (~0.2 s; at most 15 s, a hang guard), then each is checked.
  const auto until = Clock::now() + std::chrono::seconds(15);
  for (bool there = false; !there && Clock::now() < until;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    hil.with([&](SimArray& a) {
      there = true;
      for (int n = 0; n < a.size(); ++n)
        there = there && a.module(n).target_hu() == 32768 + 16384 &&
                std::abs(a.module(n).actuator().position_mm() - 52.5) < 0.5;
    });
  }
  hil.with([](SimArray& a) {
    for (int n = 0; n < a.size(); ++n) {
      EXPECT_EQ(a.module(n).target_hu(), 32768 + 16384) << n;
      EXPECT_NEAR(a.module(n).actuator().position_mm(), 52.5, 0.7) << n;
    }
  });
}

// Paper Fig. 4 on vcan: the daemon sends the refresh stream, the simulated modules' computed
// inputs change (first-to-last) T_msg (N - 1) apart for setpoints and together for a term.
TEST(VcanSimHil, BinaryRefreshDelayThroughTheDaemon) {
  const std::string why = unavailable();
  if (!why.empty()) GTEST_SKIP() << why;
  const int N = 8;
  HilArray hil(1, N, false);
  std::vector<std::vector<int64_t>> ev(2);
  hil.with([&](SimArray& a) {
    a.watch = {0, N - 1};
    a.on_target = [&](int n, int64_t t, uint16_t) { ev[n == 0 ? 0 : 1].push_back(t); };
  });
  const auto d = daemon_on_vcan(1, N);
  for (int method = 0; method < 2; ++method) {
    std::vector<pa_msg> items;
    for (int c = 0; c < 20; ++c) {
      const int32_t v = c % 2 == 0 ? 16384 : 0;
      for (int i = 0; i < N; ++i) {
        pa_msg m{};
        if (method == 0) {
          m.kind = PA_K_SETPOINT;
          m.node = static_cast<uint8_t>(i + 1);
          m.f[PA_SETPOINT_VALUE] = v;
        } else if (i == 0) {
          m.kind = PA_K_T_DCT1D;  // one term, then N - 1 heartbeats keep the same rhythm
          m.replace = 1;
          m.f[PA_T_DCT1D_A] = v / 4;
        } else {
          m.kind = PA_K_CTL_HEARTBEAT;
        }
        items.push_back(m);
      }
    }
    hil.with([&](SimArray&) {
      ev[0].clear();
      ev[1].clear();
    });
    d->publish(plan_of(items, 10 + method));
    // 20 x N frames at T_msg (or slower where the machine is slow): wait for all of them.
    const auto deadline = Clock::now() + std::chrono::seconds(15);
    for (bool done = false; !done && Clock::now() < deadline;) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      hil.with([&](SimArray&) { done = ev[0].size() >= 20 && ev[1].size() >= 20; });
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    hil.with([&](SimArray&) {
      ASSERT_EQ(ev[0].size(), 20u) << "method " << method;
      ASSERT_EQ(ev[1].size(), 20u);
      double mean = 0;
      for (size_t k = 0; k < 20; ++k) mean += static_cast<double>(ev[1][k] - ev[0][k]) / 1e6;
      mean /= 20;
      // The period the daemon achieved (a TCG VM is slow): module 0 changes every N frames.
      const double t_msg = static_cast<double>(ev[0][19] - ev[0][0]) / 1e6 / (19.0 * N);
      const double expect = method == 0 ? t_msg * (N - 1) : 0.0;
      std::printf(
          "%s: first-to-last %.2f ms (predicted T_msg (N - 1) = %.2f ms, achieved "
          "T_msg %.3f ms)\n",
          method == 0 ? "sequential" : "broadcast", mean, expect, t_msg);
      // Never faster than configured; slower where the machine is (TCG VM: ~7 ms).
      EXPECT_GT(t_msg, 4.9);
      // 5 % (the tolerance; the VM's period jitter) + one 1 ms HIL step.
      EXPECT_NEAR(mean, expect, 0.05 * expect + 1.0);
    });
  }
}
