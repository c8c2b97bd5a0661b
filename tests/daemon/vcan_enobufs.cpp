// ENOBUFS flood on vcan0: a token-bucket qdisc with room for four frames makes the daemon's
// bus-limited sends fail with ENOBUFS/EAGAIN; it waits and resends, losing or reordering nothing.
// Needs tc and sch_tbf.ko (vcan itself never fills a queue).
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

TEST(VcanFaults, EnobufsFloodLosesNothing) {
  const std::string why = vcan::unavailable();
  if (!why.empty()) GTEST_SKIP() << why;
  // A token bucket of ~600 frames/s with room for 4 frames: the daemon's bus-limited sender
  // overruns it at once. Needs tc and sch_tbf in the VM.
  vcan::sh("tc qdisc del dev vcan0 root 2>/dev/null");
  if (vcan::sh("tc qdisc add dev vcan0 root tbf rate 80kbit burst 64 limit 64") != 0) {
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
}
