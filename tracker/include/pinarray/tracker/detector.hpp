// Ball detection in one BGR frame: HSV colour mask, contour moments, robust circle fit as check.
#pragma once

#include <string>  // std::string

#include <opencv2/core.hpp>  // cv::Mat, cv::Rect, cv::Point2d

namespace pinarray::tracker {

struct DetectorParams {
  // HSV window of the ball's colour (OpenCV hue 0..180). Hue and saturation do not change with
  // exposure; value only has a floor because the hue of near-black pixels is noise.
  int hue_lo = 95, hue_hi = 130;
  int sat_min = 80;
  int val_min = 28;
  // Expected image radius; the tracker sets it from the calibration (ball size / pixel scale).
  double radius_min_px = 12, radius_max_px = 120;
  // Acceptance: at least this much of the circle's area and of its rim must be seen.
  double min_fill = 0.45;
  double min_rim = 0.40;
  double max_rms_px = 1.8;    // RMS distance of the rim points from the fitted circle
  double max_outside = 0.03;  // fraction of the outline allowed outside the circle
  // Whole-frame search runs on a 2x decimated image; the hit is then refined at full resolution.
  bool coarse_search = true;
};

struct Detection {
  bool found = false;
  cv::Point2d centre;     // px, full-image coordinates
  double radius = 0;      // px
  double fill = 0;        // contour area / fitted circle area
  double rim = 0;         // fraction of the circumference supported by inlier contour points
  double rms = 0;         // px
  bool occluded = false;  // the circle fit, not the moments, gave the centre
  int candidates = 0;     // colour blobs looked at
  std::string reject;     // why the best candidate was rejected (when !found)
};

class BallDetector {
 public:
  explicit BallDetector(DetectorParams p = {}) : p_(p) {}
  DetectorParams& params() { return p_; }
  const DetectorParams& params() const { return p_; }
  // Whole frame (coarse then fine), or only `roi` when given (the tracker's predicted window).
  Detection detect(const cv::Mat& bgr) const;
  Detection detect_in(const cv::Mat& bgr, cv::Rect roi) const;

 private:
  Detection detect_region(const cv::Mat& bgr, cv::Rect roi, int decimate) const;
  DetectorParams p_;
  mutable cv::Mat hsv_, mask_, small_;  // reused buffers (a detector is used by one thread)
};

// Robust circle fit to 2-D points: RANSAC start, then geometric Gauss-Newton on the inliers. Points
// far inside the circle (the edge of an occluder) are rejected as outliers.
struct CircleFit {
  bool ok = false;
  cv::Point2d c;
  double r = 0, rms = 0;
  int inliers = 0;
};
CircleFit fit_circle_robust(const std::vector<cv::Point>& pts, cv::Point2d offset = {0, 0},
                            double scale = 1.0);

}  // namespace pinarray::tracker
