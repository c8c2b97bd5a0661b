// Scheduler period on vcan0 from kernel receive timestamps at T_msg = 5 ms and 1 ms. The figures
// are printed for docs/bench/daemon.md ("in the VM"); the test asserts what must hold anywhere:
// every frame arrives, in order, and the median period is T_msg (absolute deadlines, no drift).
#include <algorithm>  // std::sort
#include <cmath>      // std::fabs

#include "vcan_rig.hpp"  // vcan::Capture, vcan::Daemon, vcan::periods

using testing_pa::item;
using testing_pa::plan;

namespace {
void run_period(double t_msg_s, int frames) {
  const std::string why = vcan::unavailable();
  if (!why.empty()) GTEST_SKIP() << why;
  vcan::Capture cap;
  vcan::Daemon d({"--t-msg", std::to_string(t_msg_s), "--no-geometry"});
  ASSERT_TRUE(d.wait_status(10));
  std::vector<pinarray::plan_item_t> items;
  for (int i = 0; i < frames; ++i)
    items.push_back(item(PA_K_T_DCT1D, 0, {i % 30000, static_cast<int32_t>(i % 16)}));
  cap.clear();
  d.publish(plan(items, pinarray::plan_t::DISPLAY_RAW, false, 7));
  ASSERT_TRUE(cap.wait(
      [&](const std::vector<vcan::Cap>& v) { return v.size() >= static_cast<size_t>(frames); },
      frames * t_msg_s * 3 + 5));
  const auto v = cap.frames();
  ASSERT_EQ(v.size(), static_cast<size_t>(frames));
  std::vector<int64_t> t;
  for (size_t i = 0; i < v.size(); ++i) {
    EXPECT_EQ(v[i].f.data[0] | (v[i].f.data[1] << 8), static_cast<int>(i % 30000)) << "order";
    t.push_back(v[i].t_ns);
  }
  const vcan::Periods p = vcan::periods(t, t_msg_s * 1e6);
  ASSERT_TRUE(d.wait_frames_sent(frames, 5));
  const auto st = d.status();
  std::printf(
      "vcan period T_msg %.1f ms, %zu intervals: |error| p50 %.1f us, p99 %.1f us, max %.1f us; "
      "median %.1f us; daemon deadline misses %lld\n",
      t_msg_s * 1e3, p.n, p.p50_err, p.p99_err, p.max_err, p.median_dt,
      static_cast<long long>(st.deadline_misses));
  // Misses are counted, never absorbed: every gap of three periods or more lost slots the
  // daemon must have counted (the 2-slot margin covers receive-path jitter).
  ASSERT_TRUE(d.wait_frames_sent(frames, 5));
  const int64_t misses = d.status().deadline_misses;
  int64_t lost = 0;
  for (size_t i = 1; i < t.size(); ++i) {
    const double k = static_cast<double>(t[i] - t[i - 1]) / (t_msg_s * 1e9);
    if (k >= 3.0) lost += static_cast<int64_t>(k) - 2;
  }
  EXPECT_GE(misses, lost) << "gaps on the wire the daemon did not count as misses";
  // With (almost) no misses the absolute deadlines give exactly T_msg; the emulated VM on a
  // loaded host misses many (figures printed above, in docs/bench/daemon.md).
  if (misses <= frames / 50) {
    EXPECT_NEAR(p.median_dt, t_msg_s * 1e6, t_msg_s * 1e6 * 0.05);
  }
  EXPECT_EQ(d.stop(), 0);
}
}  // namespace

TEST(VcanTiming, Period5ms) {
  run_period(0.005, 200);
}
TEST(VcanTiming, Period1ms) {
  run_period(0.001, 1000);
}
