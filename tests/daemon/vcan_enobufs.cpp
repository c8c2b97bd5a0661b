// ENOBUFS flood on vcan0: a token-bucket qdisc with room for four frames makes the daemon's
// bus-limited sends fail with ENOBUFS/EAGAIN; it waits and resends, losing or reordering nothing.
// Needs tc and sch_tbf.ko (vcan itself never fills a queue).
#include "vcan_rig.hpp"  // vcan::Capture, vcan::Daemon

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
    d.publish(vcan::numbered_plan(n, 6));
    ASSERT_TRUE(cap.wait(
        [n](const std::vector<vcan::Cap>& v) { return v.size() >= static_cast<size_t>(n); }, 20));
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const auto v = cap.frames();
    ASSERT_EQ(v.size(), static_cast<size_t>(n)) << "lost or duplicated frames";
    for (int k = 0; k < n; ++k)
      EXPECT_EQ(vcan::frame_number(v[static_cast<size_t>(k)].f), k) << "order";
    const auto st = d.status();
    std::printf("flood: %d frames through a 4-frame tbf queue, enobufs/eagain events %lld\n", n,
                static_cast<long long>(st.enobufs));
    EXPECT_GT(st.enobufs, 0) << "the flood never filled the queue";
    EXPECT_EQ(d.stop(), 0);
  }
  vcan::sh("tc qdisc del dev vcan0 root");
}
