// Motor model and closed loop (firmware PID) sanity: no-load speed, stall, 35 mm step response.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <cmath>   // std::abs
#include <cstdio>  // std::printf

#include "pinarray/sim/array.hpp"  // SimArray, ArrayConfig, kMs
#include "pinarray/sim/motor.hpp"  // Actuator, MotorParams

using namespace pinarray::sim;

TEST(Motor, NoLoadSpeedIsThePapers125MmPerSecond) {
  MotorParams p;
  p.moving_mass_kg = 0.0;  // the nominal speed is the unloaded motor's
  Actuator a(p, 1e-3, 5.0);
  for (int i = 0; i < 300; ++i) a.step(Drive::Pwm, 255);
  EXPECT_NEAR(a.speed_mm_s(), 125.0, 1.0);
  // Mechanical time constant ~20 ms: after 20 ms from rest about 63 % of the final speed.
  Actuator b(p, 1e-3, 5.0);
  for (int i = 0; i < 20; ++i) b.step(Drive::Pwm, 255);
  EXPECT_NEAR(b.speed_mm_s() / 125.0, 0.63, 0.06);
}

TEST(Motor, StictionHoldsBelowBreakaway) {
  Actuator a({}, 1e-3, 30.0);
  for (int i = 0; i < 200; ++i) a.step(Drive::Pwm, 3);  // 70 mV: far below breakaway
  EXPECT_DOUBLE_EQ(a.position_mm(), 30.0);
  EXPECT_EQ(a.speed_mm_s(), 0.0);
  for (int i = 0; i < 100; ++i) a.step(Drive::Pwm, -255);
  EXPECT_LT(a.speed_mm_s(), -120.0);  // gravity helps downwards
}

TEST(Motor, HardStopsAndSwitches) {
  Actuator a({}, 1e-3, 2.0);
  for (int i = 0; i < 500; ++i) a.step(Drive::Pwm, -255);
  EXPECT_TRUE(a.limit_lo());
  EXPECT_NEAR(a.position_mm(), -1.0, 1e-9);  // held by the stop beyond the switch
  EXPECT_FALSE(a.limit_hi());
  for (int i = 0; i < 1000; ++i) a.step(Drive::Pwm, 255);
  EXPECT_TRUE(a.limit_hi());
  EXPECT_NEAR(a.position_mm(), 71.0, 1e-9);
}

TEST(Motor, SubStepSizeDoesNotChangeTheTrajectory) {
  // The linear part is integrated exactly; only friction is per step: 0.25 ms vs 1 ms agree.
  Actuator f({}, 0.25e-3, 10.0), c({}, 1e-3, 10.0);
  for (int i = 0; i < 400; ++i) {
    const int duty = i < 200 ? 200 : -120;
    for (int k = 0; k < 4; ++k) f.step(Drive::Pwm, duty);
    c.step(Drive::Pwm, duty);
  }
  EXPECT_NEAR(f.position_mm(), c.position_mm(), 0.1);
}

// The firmware's PID (firmware/nano/logic) with its default gains on this model, through the real
// frames: home, then a 35 mm step (from 17.5 mm to 52.5 mm: level 0.25 -> 0.75 stroke).
TEST(ClosedLoop, StepResponse35mm) {
  ArrayConfig cfg;
  cfg.rows = cfg.cols = 1;
  SimArray a(cfg);
  pa_msg m{};
  m.kind = PA_K_SETPOINT;
  m.node = 1;
  m.f[PA_SETPOINT_VALUE] = -16384;  // level - 0.25 stroke = 17.5 mm
  a.boot(0.1);
  a.send(0, m, a.now_ns());
  a.run_until(a.now_ns() + 2000 * kMs);
  const double x0 = a.module(0).actuator().position_mm();
  EXPECT_NEAR(x0, 17.5, 0.35);
  m.f[PA_SETPOINT_VALUE] = 16384;  // 52.5 mm
  const int64_t t0 = a.now_ns();
  a.send(0, m, t0);
  double t90 = -1, peak = 0;
  a.on_step = [&](int64_t t) {
    const double x = a.module(0).actuator().position_mm();
    if (t90 < 0 && x >= x0 + 0.9 * 35.0) t90 = static_cast<double>(t - t0) / 1e9;
    peak = std::max(peak, x);
  };
  a.run_until(t0 + 2000 * kMs);
  const double x_end = a.module(0).actuator().position_mm();
  std::printf("35 mm step: t90 = %.3f s, overshoot = %.3f mm, error after 2 s = %.3f mm\n", t90,
              peak - 52.5, x_end - 52.5);
  // 35 mm at 125 mm/s nominal is 0.28 s of travel: 90 % within 0.45 s, settled to 1 % of stroke.
  EXPECT_GT(t90, 0.2);
  EXPECT_LT(t90, 0.45);
  EXPECT_LT(peak - 52.5, 2.0);
  EXPECT_NEAR(x_end, 52.5, 0.7);
}
