// plan_t on the simulated buses: validation, addressing across buses, a latch on every bus at once.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <algorithm>  // std::minmax_element
#include <vector>     // std::vector

#include "pinarray/sim/array.hpp"        // SimArray
#include "pinarray/sim/lcm_state.hpp"    // make_array_state
#include "pinarray/sim/plan_runner.hpp"  // schedule_plan
#include "pinarray/protocol.h"           // PA_LAYOUT_HASH

using namespace pinarray::sim;

namespace {
pinarray::plan_item_t item(int16_t kind, int16_t node, bool replace, std::vector<int32_t> f) {
  pinarray::plan_item_t it{};
  it.kind = kind;
  it.node = node;
  it.replace = replace;
  for (size_t i = 0; i < 7; ++i) it.field[i] = i < f.size() ? f[i] : 0;
  return it;
}
pinarray::plan_t plan(int8_t display, std::vector<pinarray::plan_item_t> items) {
  pinarray::plan_t p{};
  p.version = pinarray::plan_t::VERSION;
  p.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
  p.first_item = 0;  // a whole plan, not a streamed part
  p.more = false;
  p.display = display;
  p.items = std::move(items);
  p.num_items = static_cast<int32_t>(p.items.size());
  return p;
}
ArrayConfig four_buses() {
  ArrayConfig c;
  c.rows = 4;
  c.cols = 110;  // 440 modules on 4 buses of 110
  c.dynamics = false;
  return c;
}
}  // namespace

TEST(PlanRunner, LatchedShapeSwitchesOnEveryBusTogether) {
  SimArray a(four_buses());
  ASSERT_EQ(a.buses(), 4);
  std::vector<int64_t> t_change(static_cast<size_t>(a.size()), -1);
  for (int n = 0; n < a.size(); ++n) a.watch.push_back(n);
  a.on_target = [&](int n, int64_t t, uint16_t) {
    if (t_change[static_cast<size_t>(n)] < 0) t_change[static_cast<size_t>(n)] = t;
  };
  // Three DCT terms, latched: nothing moves until the LATCH, then everything within a frame.
  const pinarray::plan_t p =
      plan(pinarray::plan_t::DISPLAY_LATCHED,
           {item(PA_K_T_DCT1D, 0, true, {4096, 0}), item(PA_K_T_DCT1D, 0, false, {2000, 3}),
            item(PA_K_T_DCT1D, 0, false, {-1500, 17})});
  const PlanSchedule s = schedule_plan(a, p, 0, 0.005);
  EXPECT_EQ(s.frames, 5);  // CLEAR(hold), 3 terms, LATCH
  a.run_until(s.t_end_ns + 10 * kMs);
  const auto [lo, hi] = std::minmax_element(t_change.begin(), t_change.end());
  ASSERT_GE(*lo, 0) << "a module never changed";
  EXPECT_GE(*lo, 4 * 5 * kMs);   // not before the LATCH slot
  EXPECT_LT(*hi - *lo, 200000);  // one frame time at 1 Mbit/s (< 135 us)
}

TEST(PlanRunner, ProgressiveSetpointsReachTheirModuleAcrossBuses) {
  SimArray a(four_buses());
  // Planner convention: node = raster module + 1; module 300 sits on bus 2 as node 81.
  const pinarray::plan_t p =
      plan(pinarray::plan_t::DISPLAY_PROGRESSIVE,
           {item(PA_K_SETPOINT, 301, false, {8192}), item(PA_K_SETPOINT, 1, false, {-8192})});
  schedule_plan(a, p, 0, 0.005);
  a.run_until(20 * kMs);
  EXPECT_EQ(a.placement(300).bus, 2);
  EXPECT_EQ(a.module(300).target_hu(), 32768 + 8192);
  EXPECT_EQ(a.module(0).target_hu(), 32768 - 8192);
  EXPECT_EQ(a.module(299).target_hu(), 32768);
  const pinarray::array_state_t st = make_array_state(a, 1);
  EXPECT_EQ(st.n, 440);
  EXPECT_FLOAT_EQ(st.target[300], 0.625f);
}

TEST(PlanRunner, BadPlansAreRejectedWholeWithAReason) {
  SimArray a(four_buses());
  auto expect_reject = [&](const pinarray::plan_t& p, const char* why) {
    try {
      schedule_plan(a, p, 0, 0.005);
      ADD_FAILURE() << "accepted: " << why;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  };
  // The first item is fine, the second out of range: nothing at all may be queued.
  expect_reject(
      plan(0, {item(PA_K_SETPOINT, 1, false, {100}), item(PA_K_SETPOINT, 2, false, {200000})}),
      "item 1");
  expect_reject(plan(0, {item(99, 0, false, {})}), "bad kind");
  expect_reject(plan(0, {item(PA_K_SETPOINT, 441, false, {1})}), "no module");
  pinarray::plan_t v = plan(0, {});
  v.version = 99;
  expect_reject(v, "version");
  pinarray::plan_t sz = plan(0, {});
  sz.rows = 4;
  sz.cols = 4;
  expect_reject(sz, "array is 4x110");
  a.run_until(50 * kMs);
  for (int b = 0; b < a.buses(); ++b) EXPECT_EQ(a.bus(b).stats().host_frames, 0);
}
