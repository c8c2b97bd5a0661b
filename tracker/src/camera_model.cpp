// Pinhole projection, ray casting and the exact image ellipse of a sphere.
#include "pinarray/tracker/camera_model.hpp"

#include <algorithm>  // std::max
#include <cmath>      // std::sqrt, std::tan

namespace pinarray::tracker {

bool CameraModel::project(const cv::Vec3d& P, cv::Point2d* px) const {
  cv::Vec3d p = to_camera(P);
  if (p[2] <= 1e-9) return false;
  *px = {fx * p[0] / p[2] + cx, fy * p[1] / p[2] + cy};
  return true;
}

cv::Vec3d CameraModel::ray(double u, double v) const {
  cv::Vec3d d{(u - cx) / fx, (v - cy) / fy, 1.0};
  return cv::normalize(R.t() * d);
}

bool CameraModel::sphere_silhouette_centre(const cv::Vec3d& P, double r, cv::Point2d* centre,
                                           double* mean_radius_px) const {
  // Rays m (normalised camera coordinates) tangent to the sphere satisfy
  // (m.c)^2 = |m|^2 (|c|^2 - r^2): the conic Q' = c c^T - (|c|^2 - r^2) I; in pixels
  // Q = K^-T Q' K^-1. Its centre solves the upper 2x2 block against the linear terms.
  cv::Vec3d c = to_camera(P);
  double k = c.dot(c) - r * r;
  if (c[2] <= r || k <= 0) return false;
  cv::Matx33d Qn = c * c.t() - k * cv::Matx33d::eye();
  cv::Matx33d Ki = K().inv();
  cv::Matx33d Q = Ki.t() * Qn * Ki;
  double a = Q(0, 0), b = Q(0, 1), cc = Q(1, 1), d = Q(0, 2), e = Q(1, 2);
  double det = a * cc - b * b;
  if (std::abs(det) < 1e-30) return false;
  double u0 = (-d * cc + e * b) / det;
  double v0 = (-e * a + d * b) / det;
  *centre = {u0, v0};
  if (mean_radius_px) {
    double dist = std::sqrt(c.dot(c));
    *mean_radius_px = 0.5 * (fx + fy) * r / std::sqrt(std::max(1e-12, dist * dist - r * r));
  }
  return true;
}

CameraModel CameraModel::look_at(cv::Size size, double f_px, const cv::Vec3d& eye,
                                 const cv::Vec3d& target, const cv::Vec3d& up) {
  CameraModel m;
  m.size = size;
  m.fx = m.fy = f_px;
  m.cx = 0.5 * (size.width - 1);
  m.cy = 0.5 * (size.height - 1);
  m.C = eye;
  cv::Vec3d z = cv::normalize(target - eye);
  cv::Vec3d x = cv::normalize(z.cross(up));  // image x: right
  cv::Vec3d y = z.cross(x);                  // image y: down
  m.R = cv::Matx33d(x[0], x[1], x[2], y[0], y[1], y[2], z[0], z[1], z[2]);
  return m;
}

CameraModel CameraModel::top_view(const ArrayGeometry& g, cv::Size size) {
  // The array (plus half a pitch and a ball radius around it) fills 90 % of the image height.
  double span = std::max(g.width_m(), g.height_m()) + g.pitch_m + 0.08;
  double dist = 0.9;  // metres above the array centre
  double f = 0.92 * size.height * (dist - g.stroke_m) / span;
  cv::Vec3d target{g.cx() * g.pitch_m, g.cy() * g.pitch_m, 0.0};
  cv::Vec3d eye = target + cv::Vec3d{0, 0, dist};
  // Up in the image = +y of the array (higher rows at the top of the image).
  return look_at(size, f, eye, target, {0, 1, 0});
}

CameraModel CameraModel::oblique_view(const ArrayGeometry& g, double tilt_deg, cv::Size size) {
  double span = std::max(g.width_m(), g.height_m()) + g.pitch_m + 0.08;
  double dist = 1.0;
  double t = tilt_deg * CV_PI / 180.0;
  cv::Vec3d target{g.cx() * g.pitch_m, g.cy() * g.pitch_m, g.level * g.stroke_m};
  cv::Vec3d eye = target + cv::Vec3d{0, -dist * std::sin(t), dist * std::cos(t)};
  double f = 0.85 * size.height * dist / span;
  return look_at(size, f, eye, target, {0, 1, 0});
}

}  // namespace pinarray::tracker
