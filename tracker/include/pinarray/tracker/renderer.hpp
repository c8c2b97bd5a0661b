// Renders camera frames of the pin array and the ball (the simulated camera's image formation).
#pragma once

#include <vector>  // std::vector

#include <opencv2/core.hpp>  // cv::Mat, cv::Vec3d, cv::RNG, cv::Point2d

#include "pinarray/tracker/camera_model.hpp"  // CameraModel
#include "pinarray/tracker/geometry.hpp"      // ArrayGeometry, BallSpec

namespace pinarray::tracker {

// Everything about the light and the sensor that a real setup varies.
struct Lighting {
  double gain = 1.0;                   // overall exposure
  cv::Vec3d light_dir{0.3, 0.4, 1.0};  // towards the light (world), normalised when used
  double ambient = 0.40;               // diffuse room light, fraction
  cv::Vec3d tint{1.0, 1.0, 1.0};       // white balance error per channel (B, G, R)
  double gradient = 0.0;               // brightness change from one image side to the other
  double gradient_angle = 0.0;         // rad, direction of that change
  double specular = 0.35;              // strength of the ball's highlight
  double noise_sigma = 2.0;            // sensor noise, grey levels (of 255)
  double blur_sigma = 0.6;             // optics, px
};

// Something in front of the ball in the image (a hand, a cable, a tall pin): an image polygon.
struct Occluder {
  std::vector<cv::Point2d> polygon;
  cv::Vec3d bgr{150, 150, 145};
};

struct SceneState {
  std::vector<double> heights;  // module heights, strokes, raster order (row y, then column x)
  bool ball = true;
  cv::Vec3d ball_centre_m{0, 0, 0};  // world metres
  std::vector<Occluder> occluders;
  // Blue things that are not the ball (stickers, a tool): drawn flat on the covers, image space.
  std::vector<std::vector<cv::Point2d>> distractors;
};

struct RenderTruth {
  bool ball_in_image = false;
  cv::Point2d centre_px;     // centre of the ball's full image ellipse (what detection estimates)
  cv::Point2d projected_px;  // projection of the sphere's centre
  double radius_px = 0;      // mean image radius
};

class Renderer {
 public:
  Renderer(ArrayGeometry g, BallSpec b, CameraModel cam);
  const CameraModel& camera() const { return cam_; }
  const ArrayGeometry& geometry() const { return g_; }
  // BGR 8-bit frame of the scene.
  cv::Mat render(const SceneState& s, const Lighting& l, cv::RNG& rng,
                 RenderTruth* truth = nullptr) const;

  cv::Vec3d ball_albedo{0.85, 0.38, 0.10};  // B, G, R: the paper's blue sphere
  cv::Vec3d cover_albedo{0.78, 0.78, 0.76};
  cv::Vec3d base_albedo{0.16, 0.16, 0.18};
  cv::Vec3d table_albedo{0.10, 0.10, 0.11};

 private:
  ArrayGeometry g_;
  BallSpec b_;
  CameraModel cam_;
  mutable cv::Mat noise_pool_;  // unit-normal sensor noise, cropped per frame
  mutable cv::Mat img_, g3_;    // frame buffer; white balance x gradient gain map
  mutable cv::Vec4d g3_key_;
};

}  // namespace pinarray::tracker
