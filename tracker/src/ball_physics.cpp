// Rolling ball on a smooth height field: a = -g/(1+k) grad h / (1 + |grad h|^2) - friction.
#include "pinarray/tracker/ball_physics.hpp"

#include <algorithm>  // std::min
#include <cmath>      // std::ceil

#include "pinarray/tracker/surface.hpp"  // sample_heights

namespace pinarray::tracker {

void BallSim::place(cv::Point2d p, cv::Point2d v) {
  pos_ = p;
  vel_ = v;
  off_ = false;
}

cv::Vec3d BallSim::centre_m(const std::vector<double>& h) const {
  HeightSample s = sample_heights(h, g_.rows, g_.cols, pos_);
  double z = off_ ? -0.2 : s.h * g_.stroke_m + b_.radius_m;
  return {pos_.x * g_.pitch_m, pos_.y * g_.pitch_m, z};
}

void BallSim::step(double dt, const std::vector<double>& h) {
  if (off_) return;
  const double g = 9.81, k = b_.inertia_k, p = g_.pitch_m;
  int n = std::max(1, static_cast<int>(std::ceil(dt / 0.001)));
  double h_dt = dt / n;
  for (int i = 0; i < n; ++i) {
    HeightSample s = sample_heights(h, g_.rows, g_.cols, pos_);
    // Slope in m/m (heights in strokes, distances in modules).
    cv::Point2d slope = s.grad * (g_.stroke_m / p);
    cv::Point2d a = -slope * (g / (1 + k) / (1 + slope.dot(slope)));  // m/s^2
    cv::Point2d v = vel_ * p;                                         // m/s
    double speed = cv::norm(v);
    double fr = b_.rolling_mu * g / (1 + k);  // rolling resistance deceleration
    if (speed > 1e-4) {
      a -= v * (fr / speed) + v * b_.viscous_per_s;
    } else if (cv::norm(a) <= fr) {
      vel_ = {0, 0};  // static: the slope cannot overcome the rolling resistance
      continue;
    }
    v += a * h_dt;
    // Rolling resistance stops, it never reverses the ball within a step.
    if (speed > 1e-4 && v.dot(vel_ * p) < 0) v = {0, 0};
    vel_ = v / p;
    pos_ += vel_ * h_dt;
  }
  // Past half a pitch beyond the outer modules there is nothing under the ball's centre.
  if (pos_.x < -0.5 || pos_.y < -0.5 || pos_.x > g_.cols - 0.5 || pos_.y > g_.rows - 0.5)
    off_ = true;
}

}  // namespace pinarray::tracker
