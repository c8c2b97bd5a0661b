// Fault recovery on vcan0: the interface goes down and up in the middle of a plan (the daemon
// reopens and re-sends the shape from its first frame), and a shaped, tiny transmit queue makes
// sends fail with ENOBUFS/EAGAIN (the daemon waits and resends: no frame lost or reordered).
#include "vcan_rig.hpp"  // vcan::Capture, vcan::Daemon

using testing_pa::item;
using testing_pa::plan;

namespace {
pinarray::plan_t numbered(int n, int64_t id) {
  std::vector<pinarray::plan_item_t> items;
  for (int i = 0; i < n; ++i) items.push_back(item(PA_K_T_DCT1D, 0, {i, 1}));
  return plan(items, pinarray::plan_t::DISPLAY_RAW, false, id);
}
int index_of(const pa_frame& f) {
  return static_cast<int16_t>(f.data[0] | (f.data[1] << 8));
}
}  // namespace

TEST(VcanFaults, InterfaceDownUpResendsTheShapeFromItsStart) {
  const std::string why = vcan::unavailable();
  if (!why.empty()) GTEST_SKIP() << why;
  vcan::Capture cap;
  vcan::Daemon d({"--t-msg", "0.002", "--no-geometry"});
  ASSERT_TRUE(d.wait_status(10));
  const int n = 300;
  d.publish(numbered(n, 5));
  ASSERT_TRUE(cap.wait([](const std::vector<vcan::Cap>& v) { return v.size() >= 40; }, 5));
  ASSERT_EQ(vcan::sh("ip link set vcan0 down"), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_TRUE(d.alive());
  ASSERT_EQ(vcan::sh("ip link set vcan0 up"), 0);
  // After the interface is back: frame 0 again, then the whole plan in order.
  auto complete = [n](const std::vector<vcan::Cap>& v) {
    for (size_t i = 1; i < v.size(); ++i) {
      if (index_of(v[i].f) == 0 && v.size() - i >= static_cast<size_t>(n)) return true;
    }
    return false;
  };
  ASSERT_TRUE(cap.wait(complete, 10)) << "the plan was not re-sent from its start";
  const auto v = cap.frames();
  size_t restart = 0;
  for (size_t i = 1; i < v.size(); ++i) {
    if (index_of(v[i].f) == 0) restart = i;
  }
  for (size_t i = 0; i < restart; ++i)
    EXPECT_EQ(index_of(v[i].f), static_cast<int>(i)) << "before the fault, in order";
  for (int k = 0; k < n; ++k)
    EXPECT_EQ(index_of(v[restart + static_cast<size_t>(k)].f), k) << "after the restart";
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(d.status().bus_state, pinarray::status_t::BUS_OK);
  EXPECT_EQ(d.stop(), 0);
}

TEST(VcanFaults, EnobufsFloodLosesNothing) {
  const std::string why = vcan::unavailable();
  if (!why.empty()) GTEST_SKIP() << why;
  // A token bucket of ~600 frames/s with room for 4 frames: the daemon's bus-limited sender
  // overruns it at once. Needs tc and sch_tbf in the VM.
  vcan::sh("tc qdisc del dev vcan0 root 2>/dev/null");
  if (vcan::sh("ip link set vcan0 txqueuelen 4 && tc qdisc add dev vcan0 root tbf rate 80kbit "
               "burst 64 limit 64") != 0) {
    GTEST_SKIP() << "tc tbf qdisc unavailable (tc and sch_tbf.ko needed)";
  }
  {
    vcan::Capture cap;
    vcan::Daemon d({"--mode", "bus-limited", "--no-geometry"});
    ASSERT_TRUE(d.wait_status(10));
    const int n = 400;
    d.publish(numbered(n, 6));
    ASSERT_TRUE(cap.wait(
        [n](const std::vector<vcan::Cap>& v) { return v.size() >= static_cast<size_t>(n); }, 20));
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const auto v = cap.frames();
    ASSERT_EQ(v.size(), static_cast<size_t>(n)) << "lost or duplicated frames";
    for (int k = 0; k < n; ++k) EXPECT_EQ(index_of(v[static_cast<size_t>(k)].f), k) << "order";
    const auto st = d.status();
    std::printf("flood: %d frames through a 4-frame tbf queue, enobufs/eagain events %lld\n", n,
                static_cast<long long>(st.enobufs));
    EXPECT_GT(st.enobufs, 0) << "the flood never filled the queue";
    EXPECT_EQ(d.stop(), 0);
  }
  vcan::sh("tc qdisc del dev vcan0 root");
  vcan::sh("ip link set vcan0 txqueuelen 0");
}
