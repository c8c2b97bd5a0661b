// The controller: where to put the one Gaussian term so the surface slope pushes the ball along
// the path; and the plan_t that carries it (one T_RBF frame with replace = 1).
#pragma once

#include <cstdint>  // int64_t

#include <opencv2/core.hpp>  // cv::Point2d

#include "pinarray/plan_t.hpp"              // pinarray::plan_t
#include "pinarray/protocol.h"              // pa_msg
#include "pinarray/tracker/geometry.hpp"    // ArrayGeometry, BallSpec
#include "pinarray/tracker/trajectory.hpp"  // RefPoint

namespace pinarray::tracker {

struct RbfTerm {
  double amplitude = 0;  // strokes (negative: a dip)
  double sigma = 1;      // modules: exp(-d^2 / sigma^2), as the paper's eq. 4
  cv::Point2d centre;    // modules
};

// Parameters and why they are what they are:
//  amplitude -0.25 stroke (17.5 mm dip below the level): the ball sits in the dip; with sigma
//    2.5 modules (53 mm, about the ball's radius plus a pitch) the steepest wall is at
//    sigma/sqrt(2) = 1.8 modules from the centre with a slope of 0.28, which rolls the paper's
//    25 g shell with up to 1.7 m/s^2 -- 15x what the 10 cm/s rectangle's corners need.
//  kp, kd: desired acceleration = a_ref + kp (p_ref - p) + kd (v_ref - v) (1/s^2, 1/s):
//    6 rad/s with damping 0.8, well below what the ~0.1 s frame + bus + actuator lag allows.
//  latency_s: the shape is seen about this long after the frame (camera, 60 Hz plan period,
//    actuator time constant); the term is placed for where the ball will be then.
//  The lead distance (centre - predicted ball) follows from the desired acceleration by
//    inverting the Gaussian's slope; it is at most sigma/sqrt(2) (the steepest point).
struct ControllerParams {
  double amplitude = -0.25;
  double sigma = 2.5;
  double kp = 36;
  double kd = 9.6;
  double latency_s = 0.07;
  double open_loop_lead_s = 0.0;  // open loop: the centre runs this far ahead along the path
};

class RbfController {
 public:
  RbfController(ArrayGeometry g, BallSpec b, ControllerParams p = {});
  const ControllerParams& params() const { return p_; }
  // Closed loop: ball estimate (modules, modules/s) and the reference now.
  RbfTerm closed_loop(const RefPoint& ref, cv::Point2d ball, cv::Point2d vel) const;
  // The paper's open loop: the dip's centre is the path point (plus the lead), ball ignored.
  RbfTerm open_loop(const RefPoint& ref_lead) const;
  // Horizontal acceleration (modules/s^2) the term gives a ball at offset r (modules) from its
  // centre, towards the centre; and the offset that gives acceleration a (<= max).
  double accel_at(double r) const;
  double max_accel() const { return accel_at(p_.sigma / std::sqrt(2.0)); }
  double offset_for(double a) const;

 private:
  ArrayGeometry g_;
  BallSpec b_;
  ControllerParams p_;
};

// Raw T_RBF fields (A in 2^-14 stroke, W = 16384 / sigma, DX/DY in 1/64 module), clamped to the
// frame's ranges; *clamped says whether anything was.
pa_msg rbf_msg(const RbfTerm& t, bool* clamped = nullptr);
// One plan: the single replace-term, DISPLAY_RAW (one frame is the whole new shape).
pinarray::plan_t rbf_plan(const RbfTerm& t, int64_t plan_id, int64_t utime, int rows, int cols);

}  // namespace pinarray::tracker
