// N20 motor + lead screw model: exact ZOH discretisation of the linear part, Karnopp friction.
#include "pinarray/sim/motor.hpp"

#include <algorithm>  // std::clamp
#include <cmath>      // std::exp, std::floor, std::abs

#include <unsupported/Eigen/MatrixFunctions>  // Eigen::MatrixBase::exp

namespace pinarray::sim {

namespace {
constexpr double kTwoPi = 6.283185307179586;
constexpr double kG = 9.81;
}  // namespace

double MotorParams::ke() const {
  const double w0 = kTwoPi * no_load_rev_s;
  return (supply_v - r_ohm * no_load_a) / w0;
}
double MotorParams::coulomb_nm() const {
  return coulomb_share * ke() * no_load_a;
}
double MotorParams::viscous() const {
  return (1.0 - coulomb_share) * ke() * no_load_a / (kTwoPi * no_load_rev_s);
}
double MotorParams::inertia() const {
  return tau_mech_s * ke() * ke() / r_ohm;
}
double MotorParams::gravity_nm() const {
  // Lifting force m g through a screw of pitch p at efficiency eta needs m g p / (2 pi eta)
  // at the screw, divided by the gear at the motor.
  return moving_mass_kg * kG * (pitch_mm * 1e-3) / (kTwoPi * screw_efficiency) / gear;
}
double MotorParams::mm_per_rad() const {
  return pitch_mm / (kTwoPi * gear);
}
double MotorParams::counts_per_mm() const {
  return cpr / pitch_mm;
}

Actuator::Actuator(const MotorParams& p, double dt_s, double x0_mm)
    : p_(p), dt_(dt_s), x_mm_(x0_mm) {
  kt_ = p_.ke();
  tc_ = p_.coulomb_nm();
  ts_ = tc_ * p_.stiction_ratio;
  tg_ = p_.gravity_nm();
  const double J = p_.inertia();
  // State [i, w, theta], input [V, T_load]; the augmented exponential gives Phi and Gamma.
  Eigen::Matrix<double, 5, 5> m = Eigen::Matrix<double, 5, 5>::Zero();
  m(0, 0) = -p_.r_ohm / p_.l_h;
  m(0, 1) = -kt_ / p_.l_h;
  m(1, 0) = kt_ / J;
  m(1, 1) = -p_.viscous() / J;
  m(2, 1) = 1.0;
  m(0, 3) = 1.0 / p_.l_h;  // V
  m(1, 4) = -1.0 / J;      // load torque
  const Eigen::Matrix<double, 5, 5> e = (m * dt_).exp();
  phi_ = e.block<3, 3>(0, 0);
  gam_ = e.block<3, 2>(0, 3);
  stuck_a_ = std::exp(-p_.r_ohm / p_.l_h * dt_);
  stuck_b_ = (1.0 - stuck_a_) / p_.r_ohm;
}

void Actuator::step(Drive d, int duty) {
  if (d == Drive::Coast) {
    // Bridge off: no current can flow below the supply (flyback through the body diodes is
    // over in microseconds); the rotor coasts against friction and gravity.
    i_ = 0.0;
  }
  const double v = d == Drive::Pwm ? std::clamp(duty, -255, 255) / 255.0 * p_.supply_v : 0.0;
  const double drive_t = kt_ * i_ - tg_;
  const double w_eps = 1e-3;
  if (std::abs(w_) < w_eps && std::abs(drive_t) <= ts_) {
    // Stuck (stiction holds): only the current evolves, with the rotor at rest.
    w_ = 0.0;
    if (d != Drive::Coast) i_ = stuck_a_ * i_ + stuck_b_ * v;
    // Break away next step if the new current overcomes stiction.
    if (std::abs(kt_ * i_ - tg_) > ts_) w_ = (kt_ * i_ - tg_ > 0 ? 1 : -1) * 2 * w_eps;
    return;
  }
  const double dir = std::abs(w_) >= w_eps ? (w_ > 0 ? 1.0 : -1.0) : (drive_t > 0 ? 1.0 : -1.0);
  const double load = tc_ * dir + tg_;
  Eigen::Vector3d x(i_, w_, 0.0);
  Eigen::Vector3d nx = phi_ * x + gam_ * Eigen::Vector2d(v, load);
  if (d == Drive::Coast) nx(0) = 0.0;
  double w1 = nx(1), th = nx(2);
  if (w1 * dir < 0.0) {
    // Friction reversed the rotor within the step: it stopped (Coulomb friction never
    // accelerates); take the travel up to the stop as half the step's mean.
    w1 = 0.0;
    th = 0.5 * w_ * dt_ * 0.5;
  }
  i_ = nx(0);
  w_ = w1;
  x_mm_ += th * p_.mm_per_rad();
  const double lo = -p_.hard_stop_mm, hi = p_.stroke_mm + p_.hard_stop_mm;
  if (x_mm_ < lo || x_mm_ > hi) {
    x_mm_ = std::clamp(x_mm_, lo, hi);
    w_ = 0.0;
  }
}

int32_t Actuator::encoder_at(double x_mm) const {
  return static_cast<int32_t>(std::floor(x_mm * p_.counts_per_mm()));
}

}  // namespace pinarray::sim
