// A pinhole camera (intrinsics + pose) used to render simulated frames and to know ground truth.
#pragma once

#include <opencv2/core.hpp>  // cv::Matx33d, cv::Vec3d, cv::Point2d, cv::Size

#include "pinarray/tracker/geometry.hpp"  // ArrayGeometry, BallSpec

namespace pinarray::tracker {

struct CameraModel {
  cv::Size size{640, 480};
  double fx = 700, fy = 700, cx = 319.5, cy = 239.5;
  cv::Matx33d R = cv::Matx33d::eye();  // world -> camera rotation
  cv::Vec3d C{0, 0, 1};                // camera centre in world metres

  cv::Matx33d K() const { return {fx, 0, cx, 0, fy, cy, 0, 0, 1}; }
  // World point -> camera coordinates; pixel (false if behind the camera).
  cv::Vec3d to_camera(const cv::Vec3d& P) const { return R * (P - C); }
  bool project(const cv::Vec3d& P, cv::Point2d* px) const;
  // Ray direction (world, unit) through pixel (u, v).
  cv::Vec3d ray(double u, double v) const;
  // Centre of the image ellipse of a sphere (centre P, radius r): the true silhouette centre,
  // which differs from the projection of P off the optical axis. False if not in front.
  bool sphere_silhouette_centre(const cv::Vec3d& P, double r, cv::Point2d* centre,
                                double* mean_radius_px) const;

  // Looking from `eye` at `target`; image "up" is towards world `up`.
  static CameraModel look_at(cv::Size size, double f_px, const cv::Vec3d& eye,
                             const cv::Vec3d& target, const cv::Vec3d& up);
  // Straight down over the array centre, the whole array plus a margin in view.
  static CameraModel top_view(const ArrayGeometry& g, cv::Size size = {640, 480});
  // From the front (low y side), tilted `tilt_deg` from vertical.
  static CameraModel oblique_view(const ArrayGeometry& g, double tilt_deg = 35.0,
                                  cv::Size size = {640, 480});
};

}  // namespace pinarray::tracker
