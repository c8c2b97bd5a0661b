// The paper's first delay experiment (Sec. IV-A) on vcan0: refresh between the uniform patterns 0
// and 1 with the sequential method (one SETPOINT per module) and with broadcast (one term for
// all), and measure the first-to-last module delay. Modules are pa_core instances fed with the
// captured frames at their kernel receive timestamps, so "input changed" is what a module sees.
// Expected: sequential T_msg (N - 1), broadcast 0. Shortened for the emulated VM: N = 1..16 at
// 5 ms, N = 1, 4, 8, 16 at 10 and 20 ms, two transitions (0 -> 1, 1 -> 0) per point.
#include <cmath>  // std::fabs

#include "pinarray/module_core.h"  // pa_core
#include "vcan_rig.hpp"            // vcan::Capture, vcan::Daemon

using testing_pa::item;
using testing_pa::plan;

namespace {

constexpr int32_t kOne = 16384;  // pattern 1: a quarter stroke above the level, in hu

struct Modules {
  std::vector<pa_core> cores;
  size_t fed = 0;
  Modules() : cores(16) {
    for (int n = 0; n < 16; ++n)
      pa_core_init(&cores[static_cast<size_t>(n)], 0, static_cast<uint8_t>(n + 1));
  }
  // Feed captured frames not seen yet; change[n] = time of the frame that changed module n.
  void feed(const std::vector<vcan::Cap>& v, std::vector<int64_t>* change) {
    for (; fed < v.size(); ++fed) {
      for (size_t n = 0; n < cores.size(); ++n) {
        const uint16_t before = pa_core_target(&cores[n]);
        pa_core_handle(&cores[n], &v[fed].f);
        if (change && pa_core_target(&cores[n]) != before) (*change)[n] = v[fed].t_ns;
      }
    }
  }
};

pinarray::plan_t refresh(bool broadcast, int n_mod, bool one, double t_msg, int64_t id) {
  std::vector<pinarray::plan_item_t> items;
  if (broadcast) {
    // DCT1D t = 0 with replace: f_n = a_0 at every module, in one frame. A in units of 4 hu.
    items.push_back(item(PA_K_T_DCT1D, 0, {one ? kOne / 4 : 0, 0}, true));
  } else {
    for (int n = 1; n <= n_mod; ++n)
      items.push_back(item(PA_K_SETPOINT, static_cast<int16_t>(n), {one ? kOne : 0}));
  }
  pinarray::plan_t p = plan(items, pinarray::plan_t::DISPLAY_RAW, false, id);
  p.t_msg_s = t_msg;
  return p;
}

}  // namespace

TEST(VcanDelay, SequentialGrowsAsTmsgTimesNMinusOneBroadcastStaysZero) {
  const std::string why = vcan::unavailable();
  if (!why.empty()) GTEST_SKIP() << why;
  vcan::Capture cap;
  vcan::Daemon d({"--rows", "4", "--cols", "4"});
  Modules mods;
  ASSERT_TRUE(cap.wait([](const std::vector<vcan::Cap>& v) { return v.size() >= 16; }, 10))
      << "geometry";
  mods.feed(cap.frames(), nullptr);
  int64_t id = 1;
  ASSERT_TRUE(d.wait_frames_sent(16, 5));
  int64_t sent = d.status().frames_sent;
  std::printf("method      T_msg_ms  N  delay_ms  expected_ms  deadline_misses\n");
  struct Point {
    double t;
    std::vector<int> ns;
  };
  const std::vector<Point> points{{0.005, {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16}},
                                  {0.010, {1, 4, 8, 16}},
                                  {0.020, {1, 4, 8, 16}}};
  for (const Point& pt : points) {
    for (int n : pt.ns) {
      for (int method = 0; method < 2; ++method) {
        const bool broadcast = method == 1;
        double sum = 0;
        int64_t run_misses = 0;
        for (int k = 0; k < 2; ++k) {
          const bool one = k == 0;
          std::vector<int64_t> change(16, 0);
          const size_t start = cap.frames().size();
          const int64_t misses0 = d.status().deadline_misses;
          const size_t frames = broadcast ? 1 : static_cast<size_t>(n);
          d.publish(refresh(broadcast, n, one, pt.t, id++));
          ASSERT_TRUE(
              cap.wait([&](const std::vector<vcan::Cap>& v) { return v.size() >= start + frames; },
                       5 + pt.t * n * 4));
          mods.feed(cap.frames(), &change);
          int64_t first = INT64_MAX, last = 0;
          for (int m = 0; m < n; ++m) {
            ASSERT_NE(change[static_cast<size_t>(m)], 0) << "module " << m + 1 << " did not change";
            first = std::min(first, change[static_cast<size_t>(m)]);
            last = std::max(last, change[static_cast<size_t>(m)]);
            EXPECT_EQ(pa_core_target(&mods.cores[static_cast<size_t>(m)]),
                      32768 + (one ? kOne : 0));
          }
          sum += static_cast<double>(last - first) / 1e6;
          sent += static_cast<int64_t>(frames);
          ASSERT_TRUE(d.wait_frames_sent(sent, 5));
          run_misses += d.status().deadline_misses - misses0;
        }
        const double delay = sum / 2, expect = broadcast ? 0.0 : pt.t * 1e3 * (n - 1);
        std::printf("%-10s  %8.0f  %2d  %8.3f  %11.1f  %lld\n",
                    broadcast ? "broadcast" : "sequential", pt.t * 1e3, n, delay, expect,
                    static_cast<long long>(run_misses));
        if (broadcast) {
          EXPECT_EQ(delay, 0.0) << "one frame reaches every module at once";
        } else {
          const double tm = pt.t * 1e3;
          if (run_misses == 0) {
            // The paper's relation. With no counted miss every frame left within one period of
            // its absolute deadline, so the first-to-last span is within one T_msg of T_msg (N-1);
            // a tighter bound would measure the host's timer jitter (about 4 ms at p99 in the
            // TCG VM), not the daemon.
            EXPECT_NEAR(delay, expect, tm + 1.0) << "N " << n << " T " << pt.t;  // + send path
          } else {
            // A late first frame shortens the span by < T; a re-anchor after m counted misses
            // shifts the rest by < (m + 1) T: never faster than T_msg, slower only by misses.
            EXPECT_GE(delay, expect - tm) << "N " << n << " T " << pt.t;
            EXPECT_LE(delay, expect + tm * (1.0 + static_cast<double>(run_misses)) + 0.5)
                << "N " << n << " T " << pt.t;
          }
        }
      }
    }
  }
  EXPECT_EQ(d.stop(), 0);
}
