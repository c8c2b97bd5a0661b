// The paper's actuator: N20 DC motor (1:10) on a 2.5 mm lead screw, 70 mm stroke, limit switches.
#pragma once

#include <cstdint>  // int32_t

#include <Eigen/Core>  // Eigen::Matrix3d

namespace pinarray::sim {

// Electrical + mechanical model of one module's drive train, motor side (SI units).
//   L di/dt = V - R i - Ke w          (armature; V = duty x supply, the DRV8871's average)
//   J dw/dt = Kt i - b w - Tc sgn(w) - Tg    (Coulomb friction Tc, stiction Ts, gravity Tg)
// Defaults: 6 V supply, no-load 500 rev/s at the motor = 50 rev/s at the screw = 125 mm/s with
// 50 mA no-load current; R = 10 ohm, L = 1 mH (electrical tau 0.1 ms), mechanical tau 20 ms.
struct MotorParams {
  double supply_v = 6.0;
  double r_ohm = 10.0;
  double l_h = 1.0e-3;
  double no_load_rev_s = 500.0;  // motor side; the output turns at no_load_rev_s / gear
  double no_load_a = 0.05;       // current at no-load speed: friction, split below
  double coulomb_share = 0.6;    // of the no-load friction torque that is Coulomb (rest viscous)
  double stiction_ratio = 1.3;   // Ts / Tc
  double tau_mech_s = 0.020;     // J R / (Kt Ke); sets J
  double gear = 10.0;
  double pitch_mm = 2.5;
  double moving_mass_kg = 0.03;  // slider + cover, lifted by the screw
  double screw_efficiency = 0.35;
  int cpr = 280;  // encoder counts per output revolution (7 PPR Hall x 4 edges x 1:10)
  // Geometry, mm from the lower switch's closing point.
  double stroke_mm = 70.0;    // the upper switch closes at stroke_mm, the lower one at 0
  double hard_stop_mm = 1.0;  // the slider stops this far beyond a switch

  // Derived constants.
  double ke() const;          // V s / rad (= Kt in N m / A)
  double coulomb_nm() const;  // Tc, motor side
  double viscous() const;     // b, N m s / rad
  double inertia() const;     // J, kg m^2
  double gravity_nm() const;  // Tg, motor side (positive = pulls down)
  double mm_per_rad() const;  // slider travel per motor radian
  double counts_per_mm() const;
};

enum class Drive { Pwm, Brake, Coast };

// One actuator, integrated exactly (zero-order hold on the applied voltage) over fixed sub-steps.
// Friction is applied per sub-step (Karnopp stick/slip), the stops clamp the slider.
class Actuator {
 public:
  explicit Actuator(const MotorParams& p = {}, double dt_s = 1e-3, double x0_mm = 35.0);
  // Advance one sub-step with the bridge in the given state (duty -255..255 for Pwm).
  void step(Drive d, int duty);
  double dt() const { return dt_; }
  double position_mm() const { return x_mm_; }
  double speed_mm_s() const { return w_ * p_.mm_per_rad(); }
  double current_a() const { return i_; }
  // Encoder count: free running, quantized (floor), zero where the lower switch closes.
  int32_t encoder() const { return encoder_at(x_mm_); }
  int32_t encoder_at(double x_mm) const;
  bool limit_lo() const { return x_mm_ <= 0.0; }
  bool limit_hi() const { return x_mm_ >= p_.stroke_mm; }
  const MotorParams& params() const { return p_; }
  void set_position_mm(double x) {
    x_mm_ = x;
    w_ = 0;
    i_ = 0;
  }

 private:
  MotorParams p_;
  double dt_;
  double x_mm_;   // slider position
  double w_ = 0;  // motor speed, rad/s
  double i_ = 0;  // armature current, A
  // Exact discretisation of [i, w, theta]' = A [i, w, theta] + B [V, T_load] over dt.
  Eigen::Matrix3d phi_;
  Eigen::Matrix<double, 3, 2> gam_;
  double stuck_a_, stuck_b_;  // i' = a i + b V with the rotor held (stiction)
  double tc_, ts_, tg_, kt_;
};

}  // namespace pinarray::sim
