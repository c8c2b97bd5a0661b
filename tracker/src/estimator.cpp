// Constant-velocity Kalman filter, state (x, y, vx, vy) in modules, variable frame interval.
#include "pinarray/tracker/estimator.hpp"

#include <cmath>  // std::sqrt

namespace pinarray::tracker {

BallEstimator::BallEstimator(EstimatorParams p) : p_(p), kf_(4, 2, 0, CV_64F) {
  kf_.measurementMatrix = (cv::Mat_<double>(2, 4) << 1, 0, 0, 0, 0, 1, 0, 0);
  kf_.measurementNoiseCov = cv::Mat::eye(2, 2, CV_64F) * (p_.meas_sigma * p_.meas_sigma);
}

void BallEstimator::predict(double t) {
  if (!init_) return;
  double dt = t - t_;
  if (dt <= 0) return;
  t_ = t;
  kf_.transitionMatrix =
      (cv::Mat_<double>(4, 4) << 1, 0, dt, 0, 0, 1, 0, dt, 0, 0, 1, 0, 0, 0, 0, 1);
  // Piecewise white acceleration: Q = q [dt^3/3 dt^2/2; dt^2/2 dt] per axis.
  double q = p_.accel_sigma * p_.accel_sigma;
  double a = q * dt * dt * dt / 3, b = q * dt * dt / 2, c = q * dt;
  kf_.processNoiseCov = (cv::Mat_<double>(4, 4) << a, 0, b, 0, 0, a, 0, b, b, 0, c, 0, 0, b, 0, c);
  kf_.predict();
}

bool BallEstimator::update(const cv::Point2d& z, double t) {
  if (!init_) {
    kf_.statePost = (cv::Mat_<double>(4, 1) << z.x, z.y, 0, 0);
    double pv = p_.meas_sigma * p_.meas_sigma, vv = p_.init_vel_sigma * p_.init_vel_sigma;
    kf_.errorCovPost =
        (cv::Mat_<double>(4, 4) << pv, 0, 0, 0, 0, pv, 0, 0, 0, 0, vv, 0, 0, 0, 0, vv);
    kf_.statePre = kf_.statePost.clone();
    kf_.errorCovPre = kf_.errorCovPost.clone();
    t_ = t;
    init_ = true;
    return true;
  }
  // Gate: the innovation beyond what the predicted covariance explains (3 sigma) must be small.
  cv::Point2d pred(kf_.statePre.at<double>(0), kf_.statePre.at<double>(1));
  double spread =
      3.0 * std::sqrt(0.5 * (kf_.errorCovPre.at<double>(0, 0) + kf_.errorCovPre.at<double>(1, 1)) +
                      p_.meas_sigma * p_.meas_sigma);
  if (cv::norm(z - pred) > p_.gate + spread) return false;
  kf_.correct((cv::Mat_<double>(2, 1) << z.x, z.y));
  return true;
}

cv::Point2d BallEstimator::position() const {
  const cv::Mat& s = kf_.statePost;
  return {s.at<double>(0), s.at<double>(1)};
}
cv::Point2d BallEstimator::velocity() const {
  const cv::Mat& s = kf_.statePost;
  return {s.at<double>(2), s.at<double>(3)};
}
double BallEstimator::position_sigma() const {
  const cv::Mat& P = kf_.errorCovPost;
  return std::sqrt(0.5 * (P.at<double>(0, 0) + P.at<double>(1, 1)));
}

}  // namespace pinarray::tracker
