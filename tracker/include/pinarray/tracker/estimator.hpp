// Ball position and velocity: a constant-velocity Kalman filter (cv::KalmanFilter) with gating.
#pragma once

#include <opencv2/core.hpp>   // cv::Point2d
#include <opencv2/video.hpp>  // cv::KalmanFilter

namespace pinarray::tracker {

struct EstimatorParams {
  // White-noise acceleration, modules/s^2: the term can give 80, but a ball on the path mostly
  // sees a few; larger makes the velocity follow the detection noise.
  double accel_sigma = 6.0;
  double meas_sigma = 0.02;   // detection + homography noise, modules (about 0.5 px)
  double gate = 0.8;          // a detection farther than this (modules) from the prediction
                              // after the innovation's own spread is taken out is rejected
  double init_vel_sigma = 5;  // modules/s, uncertainty of the velocity at (re)acquisition
};

class BallEstimator {
 public:
  explicit BallEstimator(EstimatorParams p = {});
  bool initialized() const { return init_; }
  void reset() { init_ = false; }
  // Advance to time t (seconds). Before the first measurement nothing happens.
  void predict(double t);
  // Measurement at time t (call predict(t) first). Returns false if it was gated out.
  bool update(const cv::Point2d& z, double t);
  cv::Point2d position() const;
  cv::Point2d velocity() const;
  double position_sigma() const;  // sqrt of the mean position variance, modules

 private:
  EstimatorParams p_;
  cv::KalmanFilter kf_;
  bool init_ = false;
  double t_ = 0;
};

}  // namespace pinarray::tracker
