// Homography from point correspondences (cv::findHomography), YAML storage with validation.
#include "pinarray/tracker/calibration.hpp"

#include <cmath>  // std::sqrt, std::isfinite

#include <opencv2/calib3d.hpp>  // cv::findHomography

namespace pinarray::tracker {

namespace {
cv::Point2d apply(const cv::Matx33d& H, const cv::Point2d& p) {
  cv::Vec3d q = H * cv::Vec3d(p.x, p.y, 1.0);
  return {q[0] / q[2], q[1] / q[2]};
}
double cross(cv::Point2d a, cv::Point2d b, cv::Point2d c) {
  return (b - a).x * (c - a).y - (b - a).y * (c - a).x;
}
}  // namespace

cv::Point2d Calibration::to_array(const cv::Point2d& px) const {
  return apply(H, px);
}
cv::Point2d Calibration::to_image(const cv::Point2d& a) const {
  return apply(H.inv(), a);
}

double Calibration::px_per_module(const cv::Point2d& a) const {
  cv::Point2d p0 = to_image(a), px = to_image(a + cv::Point2d(1, 0)),
              py = to_image(a + cv::Point2d(0, 1));
  return 0.5 * (cv::norm(px - p0) + cv::norm(py - p0));
}

double Calibration::residual_rms() const {
  if (image_pts.empty()) return 0;
  double s = 0;
  for (size_t i = 0; i < image_pts.size(); ++i) {
    cv::Point2d d = to_array(image_pts[i]) - array_pts[i];
    s += d.dot(d);
  }
  return std::sqrt(s / static_cast<double>(image_pts.size()));
}

std::optional<Calibration> Calibration::from_points(const std::vector<cv::Point2d>& image_pts,
                                                    const std::vector<cv::Point2d>& array_pts,
                                                    int rows, int cols, std::string* err) {
  if (image_pts.size() < 4 || image_pts.size() != array_pts.size()) {
    *err = "need at least 4 image/array point pairs (got " + std::to_string(image_pts.size()) +
           " and " + std::to_string(array_pts.size()) + ")";
    return std::nullopt;
  }
  for (const auto* v : {&image_pts, &array_pts}) {
    const auto& p = *v;
    for (int i = 0; i < 4; ++i) {
      if (!std::isfinite(p[i].x) || !std::isfinite(p[i].y)) {
        *err = "point is not a finite number";
        return std::nullopt;
      }
      // Any three of the four must span a triangle (a degenerate set has no homography).
      double a = cross(p[i], p[(i + 1) % 4], p[(i + 2) % 4]);
      if (std::abs(a) < 1e-6 * (1 + cv::norm(p[i]) * cv::norm(p[i]))) {
        *err = "three of the four points are collinear";
        return std::nullopt;
      }
    }
  }
  if (rows < 1 || cols < 1 || rows > 256 || cols > 256) {
    *err = "array size must be 1..256 x 1..256";
    return std::nullopt;
  }
  cv::Mat H = cv::findHomography(image_pts, array_pts, 0);
  if (H.empty()) {
    *err = "cv::findHomography found no homography";
    return std::nullopt;
  }
  Calibration c;
  H.convertTo(H, CV_64F);
  c.H = cv::Matx33d(H.ptr<double>());
  c.rows = rows;
  c.cols = cols;
  c.image_pts = image_pts;
  c.array_pts = array_pts;
  return c;
}

bool Calibration::save(const std::string& path, std::string* err) const {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::WRITE)) {
      *err = "cannot write " + path;
      return false;
    }
    fs << "pinarray_tracker_calibration" << 1;
    fs << "rows" << rows << "cols" << cols << "ball_radius_px" << ball_radius_px;
    fs << "H" << cv::Mat(H);
    fs << "image_points" << image_pts << "array_points" << array_pts;
  } catch (const cv::Exception& e) {
    *err = path + ": " + e.what();
    return false;
  }
  return true;
}

std::optional<Calibration> Calibration::load(const std::string& path, std::string* err) {
  try {
    cv::FileStorage fs(path, cv::FileStorage::READ);
    if (!fs.isOpened()) {
      *err = "cannot read " + path;
      return std::nullopt;
    }
    if (fs["pinarray_tracker_calibration"].empty() ||
        static_cast<int>(fs["pinarray_tracker_calibration"]) != 1) {
      *err = path + ": not a pinarray tracker calibration (version 1)";
      return std::nullopt;
    }
    std::vector<cv::Point2d> ip, ap;
    fs["image_points"] >> ip;
    fs["array_points"] >> ap;
    int rows = fs["rows"].empty() ? 0 : static_cast<int>(fs["rows"]);
    int cols = fs["cols"].empty() ? 0 : static_cast<int>(fs["cols"]);
    auto c = from_points(ip, ap, rows, cols, err);
    if (!c) {
      *err = path + ": " + *err;
      return std::nullopt;
    }
    c->ball_radius_px =
        fs["ball_radius_px"].empty() ? 0.0 : static_cast<double>(fs["ball_radius_px"]);
    // The stored matrix must agree with the points it says it came from.
    cv::Mat Hs;
    fs["H"] >> Hs;
    if (Hs.rows != 3 || Hs.cols != 3) {
      *err = path + ": H is not a 3x3 matrix";
      return std::nullopt;
    }
    Hs.convertTo(Hs, CV_64F);
    cv::Matx33d H(Hs.ptr<double>());
    for (size_t i = 0; i < ip.size(); ++i)
      if (cv::norm(apply(H, ip[i]) - ap[i]) > 0.05 + 2 * c->residual_rms()) {
        *err = path + ": H does not map image_points to array_points (edited by hand?)";
        return std::nullopt;
      }
    c->H = H;
    return c;
  } catch (const cv::Exception& e) {
    *err = path + ": " + e.what();
    return std::nullopt;
  }
}

}  // namespace pinarray::tracker
