// Scale: the traveling wave by broadcast on up to 4,096 modules over 38 buses (<= 110 each).
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <cmath>   // std::abs
#include <cstdio>  // std::printf

#include "pinarray/experiments/delay.hpp"  // run_delay_experiment, DelayOptions

using namespace pinarray::experiments;

TEST(DelayScale, BroadcastFlatTo4096ModulesOverManyBuses) {
  DelayOptions o;
  o.kind = DelayKind::Wave;
  o.methods = {SendMethod::Broadcast};
  o.n_list = {16, 128, 512, 1024, 2048, 4096};
  o.windows = 4;
  const DelayResult r = run_delay_experiment(o, [](const std::string& what, int d, int t) {
    std::printf("[%d/%d] %s\n", d, t, what.c_str());
  });
  for (const DelayPoint& p : r.points) {
    ASSERT_TRUE(p.measured);
    EXPECT_LE((p.n + p.buses - 1) / p.buses, 110);
    EXPECT_NEAR(p.tau_s, 0.750, 0.016) << "N=" << p.n;
    std::printf("N=%d buses=%d tau=%.2f ms sim/wall=%.1f\n", p.n, p.buses, p.tau_s * 1e3,
                p.sim_s / p.wall_s);
  }
  EXPECT_GE(r.points.back().buses, 4);
  ASSERT_EQ(r.alpha.size(), 1u);
  std::printf("alpha = %.5f\n", r.alpha[0].alpha);
  EXPECT_LT(std::abs(r.alpha[0].alpha), 0.05);
}
