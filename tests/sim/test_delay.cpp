// The paper's delay experiments on the simulator: measured (NCC) vs predicted, as Fig. 4 and 6.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <cmath>  // std::abs

#include "pinarray/experiments/delay.hpp"  // run_delay_experiment, DelayOptions

using namespace pinarray::experiments;

namespace {
constexpr double kPidPeriod = 0.016;

const DelayPoint& find(const DelayResult& r, SendMethod m, int n, double t_msg) {
  for (const DelayPoint& p : r.points) {
    if (p.method == m && p.n == n && std::abs(p.t_msg_s - t_msg) < 1e-9) return p;
  }
  throw std::runtime_error("point missing");
}
}  // namespace

// Fig. 4(c): first-to-last delay of the computed input, refresh between 0 and 1.
TEST(DelayBinary, SequentialIsTmsgTimesNMinusOneBroadcastIsZero) {
  DelayOptions o;
  o.kind = DelayKind::Binary;
  o.n_list = {1, 2, 5, 9, 16};
  o.t_msg_s = {0.005, 0.010, 0.015, 0.020};
  o.cycles = 20;
  const DelayResult r = run_delay_experiment(o);
  ASSERT_EQ(r.points.size(), 2u * 5u * 4u);
  for (const DelayPoint& p : r.points) {
    ASSERT_TRUE(p.measured) << p.n << " " << p.note;
    EXPECT_EQ(p.windows, 20);
    // The NCC's sampling step is T_msg / 20.
    EXPECT_NEAR(p.tau_s, p.predicted_s, p.t_msg_s / 20) << method_name(p.method) << " N=" << p.n;
    EXPECT_GT(p.ncc_peak, 0.99);
  }
  EXPECT_DOUBLE_EQ(find(r, SendMethod::Sequential, 16, 0.020).predicted_s, 0.300);
}

// Fig. 6(c): traveling wave, shaft positions of the first and last module.
TEST(DelayWave, BroadcastIsQuarterPeriodSequentialAddsTmsgPerModule) {
  DelayOptions o;
  o.kind = DelayKind::Wave;
  o.n_list = {2, 4, 8, 16, 32, 64};
  const DelayResult r = run_delay_experiment(o);
  for (const DelayPoint& p : r.points) {
    ASSERT_TRUE(p.measured) << p.n;
    EXPECT_GE(p.windows, 6);
    if (p.method == SendMethod::Broadcast) {
      EXPECT_NEAR(p.tau_s, 0.750, kPidPeriod) << "N=" << p.n;
    } else {
      EXPECT_NEAR(p.tau_s, p.predicted_s, 0.05 * p.predicted_s) << "N=" << p.n;
    }
    EXPECT_NEAR(p.tau_phase_s, p.predicted_s, 0.05 * p.predicted_s) << "N=" << p.n;
  }
  for (const AlphaFit& a : r.alpha) {
    if (a.method == SendMethod::Broadcast) {
      EXPECT_LT(std::abs(a.alpha), 0.05);
    }
  }
}

// Coarse sequential refresh (N T_msg = 0.64 s of a 3 s wave, on two buses): the display is a
// staircase, NCC departs from the prediction, the fundamental's delay still follows it. (At
// N = 256 the refresh is 1.28 s, 2.3 values per period: the sampling image at 1/(N T_msg) - 1/T
// lies next to the wave's frequency and even the phase is off by ~1-6 %.)
TEST(DelayWave, SequentialFundamentalFollowsPredictionAcrossBuses) {
  DelayOptions o;
  o.kind = DelayKind::Wave;
  o.methods = {SendMethod::Sequential};
  o.n_list = {128};
  const DelayResult r = run_delay_experiment(o);
  for (const DelayPoint& p : r.points) {
    ASSERT_TRUE(p.measured);
    EXPECT_GE(p.buses, 2);
    EXPECT_NEAR(p.tau_phase_s, p.predicted_s, 0.05 * p.predicted_s) << "N=" << p.n;
  }
  // Beyond 0.8 T the delay of a periodic display is not defined: reported, not measured.
  o.n_list = {1024};
  const DelayResult far = run_delay_experiment(o);
  EXPECT_FALSE(far.points[0].measured);
  EXPECT_FALSE(far.points[0].note.empty());
}

TEST(DelayFit, AlphaOfPowerLaws) {
  EXPECT_NEAR(fit_alpha({1, 2, 4, 8}, {3, 6, 12, 24}), 1.0, 1e-12);
  EXPECT_NEAR(fit_alpha({2, 20, 200}, {0.75, 0.75, 0.75}), 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(fit_alpha({4}, {1.0})));
}
