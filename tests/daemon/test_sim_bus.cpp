// The simulated bus: exact frame durations, arbitration by identifier, ENOBUFS without loss.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <thread>  // std::this_thread::sleep_for

#include "can_timing.hpp"     // can_frame_ns
#include "layout.hpp"         // Layout
#include "plan_validate.hpp"  // geometry_frames
#include "sim_bus.hpp"        // SimBus
#include "test_helpers.hpp"   // testing_pa::frame

using namespace pinarrayd;
using testing_pa::frame;

namespace {
SimConfig sim_cfg(int rows, int cols, int txq = 10) {
  SimConfig c;
  c.rows = rows;
  c.cols = cols;
  for (const ModulePlace& m : Layout::raster(rows, cols).modules)
    c.modules.push_back({m.node, m.x, m.y});
  c.txqueuelen = txq;
  c.heartbeat = false;
  c.bitrate = 500000;
  return c;
}
void send_all(Bus& b, const std::vector<pa_frame>& v) {
  for (const pa_frame& f : v)
    ASSERT_EQ(send_blocking(b, f, mono_ns() + 2000000000LL), SendResult::Ok);
}
}  // namespace

TEST(SimBus, WireTimeIsTheSumOfStuffedFrameDurations) {
  SimBus bus(sim_cfg(2, 2, 64));
  std::vector<pa_frame> v;
  int64_t expect = 0;
  for (int i = 0; i < 40; ++i) {
    v.push_back(frame(PA_K_T_RBF, 0, {i * 300 - 6000, 2000 + i, i * 64, -i * 32}));
    expect += can_frame_ns(v.back(), 500000);
  }
  send_all(bus, v);
  ASSERT_TRUE(bus.flush(2000));
  const SimBusStats s = bus.stats();
  EXPECT_EQ(s.host_frames, 40);
  EXPECT_EQ(s.busy_ns, expect);  // back to back: the wire was busy exactly that long
}

TEST(SimBus, ModulesGetGeometryAndFollowTerms) {
  SimBus bus(sim_cfg(2, 3));
  const Layout l = Layout::raster(2, 3);
  send_all(bus, geometry_frames(l, 32768));
  // A flat RBF (W = 0) adds its amplitude everywhere: 0.25 stroke = 4096 x 4 hu.
  send_all(bus, {frame(PA_K_T_RBF, 0, {4096, 0, 0, 0}, true)});
  ASSERT_TRUE(bus.flush(1000));
  std::this_thread::sleep_for(std::chrono::milliseconds(400));  // 8 time constants
  for (const SimModuleView& m : bus.snapshot()) {
    EXPECT_DOUBLE_EQ(m.target, 0.75);
    EXPECT_NEAR(m.position, 0.75, 0.001);
    EXPECT_EQ(m.rejects, 0u);
  }
}

TEST(SimBus, ArbitrationLowestIdentifierFirst) {
  SimBus bus(sim_cfg(4, 4, 32));
  // CTL_FEEDBACK makes all 16 modules queue FEEDBACK (0x281..0x290) at the same instant; the
  // host's terms (0x105) queued behind the request are pending then too and win every round.
  std::vector<pa_frame> v{frame(PA_K_CTL_FEEDBACK, 0, {0})};
  for (int i = 0; i < 6; ++i) v.push_back(frame(PA_K_T_RBF, 0, {100 * i, 0, 0, 0}));
  send_all(bus, v);
  ASSERT_TRUE(bus.flush(1000));
  std::vector<RxFrame> rx;
  RxFrame r{};
  while (rx.size() < 16 && bus.receive(&r, 500)) rx.push_back(r);
  ASSERT_EQ(rx.size(), 16u);
  const SimBusStats s = bus.stats();
  const int64_t offset = real_ns() - mono_ns();
  for (size_t i = 0; i < rx.size(); ++i) {
    EXPECT_EQ(rx[i].frame.id, PA_ID(PA_FC_FEEDBACK, i + 1)) << "feedback in node order";
    EXPECT_GT(rx[i].t_ns - offset, s.last_host_end_ns - 1000000) << "after the host frames";
    if (i > 0) {
      EXPECT_GT(rx[i].t_ns, rx[i - 1].t_ns);
    }
  }
  EXPECT_GT(s.arbitration_losses, 16);
}

TEST(SimBus, FullQueueBlocksAndLosesNothing) {
  SimBus bus(sim_cfg(1, 1, 2));
  const Layout l = Layout::raster(1, 1);
  send_all(bus, geometry_frames(l, 0));
  // 200 setpoints through a 2-frame queue: every one must arrive, in order (the module's
  // accumulator ends at the last value and its frame count matches).
  for (int i = 1; i <= 200; ++i) send_all(bus, {frame(PA_K_SETPOINT, 1, {i * 100})});
  ASSERT_TRUE(bus.flush(2000));
  const BusCounters c = bus.counters();
  EXPECT_GT(c.enobufs, 0);
  EXPECT_EQ(c.tx_frames, 201);
  EXPECT_EQ(bus.stats().host_frames, 201);
  const auto v = bus.snapshot();
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v[0].frames, 201u);
  EXPECT_DOUBLE_EQ(v[0].target, 20000.0 / 65536.0);
}
