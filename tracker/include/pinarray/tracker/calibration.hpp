// Pixel <-> array homography, calibrated once from four (or more) marked points, kept in a file.
#pragma once

#include <optional>  // std::optional
#include <string>    // std::string
#include <vector>    // std::vector

#include <opencv2/core.hpp>  // cv::Matx33d, cv::Point2d

namespace pinarray::tracker {

// The homography holds for one plane. The tracker measures the ball's centre, so the plane is
// the one the ball's centre moves in (covers at the level + one ball radius); calibrating with
// the ball itself placed at four known modules gives exactly that plane (see calibrate_ball).
struct Calibration {
  cv::Matx33d H = cv::Matx33d::eye();  // pixel -> array (modules: x = column, y = row)
  int rows = 16, cols = 16;
  double ball_radius_px = 0;  // mean image radius of the ball seen while calibrating (0: unknown)
  std::vector<cv::Point2d> image_pts, array_pts;  // the correspondences it was made from

  cv::Point2d to_array(const cv::Point2d& px) const;
  cv::Point2d to_image(const cv::Point2d& a) const;
  // Mean pixel per module around an array point (for search windows and noise in modules).
  double px_per_module(const cv::Point2d& a) const;
  // RMS of |H * image_pts - array_pts|, modules.
  double residual_rms() const;

  // >= 4 correspondences, no 3 of the first 4 collinear. Empty with *err on failure.
  static std::optional<Calibration> from_points(const std::vector<cv::Point2d>& image_pts,
                                                const std::vector<cv::Point2d>& array_pts, int rows,
                                                int cols, std::string* err);
  // YAML (cv::FileStorage). load() checks every field and says what is wrong.
  bool save(const std::string& path, std::string* err) const;
  static std::optional<Calibration> load(const std::string& path, std::string* err);
};

}  // namespace pinarray::tracker
