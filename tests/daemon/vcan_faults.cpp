// Fault recovery on vcan0: the interface goes down and up in the middle of a plan; the daemon
// reopens and re-sends the shape from its first frame.
#include "vcan_rig.hpp"  // vcan::Capture, vcan::Daemon

TEST(VcanFaults, InterfaceDownUpResendsTheShapeFromItsStart) {
  const std::string why = vcan::unavailable();
  if (!why.empty()) GTEST_SKIP() << why;
  vcan::Capture cap;
  vcan::Daemon d({"--t-msg", "0.002", "--no-geometry"});
  ASSERT_TRUE(d.wait_status(10));
  const int n = 300;
  d.publish(vcan::numbered_plan(n, 5));
  ASSERT_TRUE(cap.wait([](const std::vector<vcan::Cap>& v) { return v.size() >= 40; }, 5));
  ASSERT_EQ(vcan::sh("ip link set vcan0 down"), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_TRUE(d.alive());
  ASSERT_EQ(vcan::sh("ip link set vcan0 up"), 0);
  // After the interface is back: frame 0 again, then the whole plan in order. The bus may go
  // down/up more than once around `ip link set up`; every reopen re-sends from frame 0, so the
  // capture is runs 0, 1, 2, ... each in order, at least two of them, the last complete.
  auto runs_of = [](const std::vector<vcan::Cap>& v) {
    std::vector<std::vector<int>> runs;
    for (const vcan::Cap& c : v) {
      const int i = vcan::frame_number(c.f);
      if (i == 0 || runs.empty()) runs.emplace_back();
      runs.back().push_back(i);
    }
    return runs;
  };
  auto complete = [&](const std::vector<vcan::Cap>& v) {
    const auto r = runs_of(v);
    return r.size() >= 2 && r.back().size() >= static_cast<size_t>(n);
  };
  ASSERT_TRUE(cap.wait(complete, 10)) << "the plan was not re-sent from its start";
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const auto runs = runs_of(cap.frames());
  std::printf("down/up: %zu runs from frame 0 (first %zu frames before the fault)\n", runs.size(),
              runs[0].size());
  for (size_t r = 0; r < runs.size(); ++r) {
    for (size_t k = 0; k < runs[r].size(); ++k)
      ASSERT_EQ(runs[r][k], static_cast<int>(k)) << "run " << r << " in order";
  }
  EXPECT_EQ(runs.back().size(), static_cast<size_t>(n)) << "the last run is the whole plan, once";
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(d.status().bus_state, pinarray::status_t::BUS_OK);
  EXPECT_EQ(d.stop(), 0);
}
