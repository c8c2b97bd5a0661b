// The ball rolling on the displayed height field: gravity along the slope, rolling resistance,
// a little viscous damping; falls off beyond the array's edge.
#pragma once

#include <vector>  // std::vector

#include <opencv2/core.hpp>  // cv::Point2d, cv::Vec3d

#include "pinarray/tracker/geometry.hpp"  // ArrayGeometry, BallSpec

namespace pinarray::tracker {

class BallSim {
 public:
  BallSim(ArrayGeometry g, BallSpec b) : g_(g), b_(b) {}
  void place(cv::Point2d pos_modules, cv::Point2d vel_modules = {0, 0});
  // Advance by dt on the given module heights (strokes), in 1 ms sub-steps.
  void step(double dt, const std::vector<double>& heights);
  cv::Point2d position() const { return pos_; }  // modules
  cv::Point2d velocity() const { return vel_; }  // modules/s
  // World centre of the ball (metres), on top of the surface.
  cv::Vec3d centre_m(const std::vector<double>& heights) const;
  bool off_array() const { return off_; }

 private:
  ArrayGeometry g_;
  BallSpec b_;
  cv::Point2d pos_, vel_;
  bool off_ = false;
};

}  // namespace pinarray::tracker
