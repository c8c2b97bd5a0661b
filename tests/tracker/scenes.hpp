// Random test scenes for the tracker tests: surface, ball, lighting, occluders, distractors.
#pragma once

#include <cmath>   // std::exp, std::cos, std::sin
#include <vector>  // std::vector

#include <opencv2/core.hpp>  // cv::RNG, cv::Point2d

#include "pinarray/tracker/renderer.hpp"  // Renderer, SceneState, Lighting, Occluder

namespace pinarray::tracker::test {

// A surface like the tracker makes: the level with one Gaussian dip, plus small pin errors.
inline std::vector<double> random_surface(const ArrayGeometry& g, cv::RNG& rng, double cx,
                                          double cy) {
  std::vector<double> h(static_cast<size_t>(g.rows * g.cols));
  double a = rng.uniform(-0.3, 0.0), s = rng.uniform(1.5, 3.5);
  for (int r = 0; r < g.rows; ++r)
    for (int c = 0; c < g.cols; ++c) {
      double d2 = (c - cx) * (c - cx) + (r - cy) * (r - cy);
      h[static_cast<size_t>(r * g.cols + c)] =
          g.level + a * std::exp(-d2 / (s * s)) + rng.gaussian(0.005);
    }
  return h;
}

inline Lighting random_lighting(cv::RNG& rng) {
  Lighting l;
  l.gain = rng.uniform(0.55, 1.45);
  double el = rng.uniform(40.0, 90.0) * CV_PI / 180, az = rng.uniform(0.0, 2 * CV_PI);
  l.light_dir = {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
  l.ambient = rng.uniform(0.3, 0.5);
  l.tint = {rng.uniform(0.9, 1.1), rng.uniform(0.9, 1.1), rng.uniform(0.9, 1.1)};
  l.gradient = rng.uniform(0.0, 0.4);
  l.gradient_angle = rng.uniform(0.0, 2 * CV_PI);
  l.specular = rng.uniform(0.0, 0.5);
  l.noise_sigma = rng.uniform(1.0, 8.0);
  l.blur_sigma = rng.uniform(0.4, 1.0);
  return l;
}

// A grey bar across the ball's image covering roughly `frac` of its disc.
inline Occluder bar_over(cv::Point2d c, double r, double frac, double angle) {
  // A chord at distance d from the centre cuts off a segment of area fraction f; solve roughly.
  double lo = -r, hi = r;
  for (int i = 0; i < 40; ++i) {
    double d = 0.5 * (lo + hi), t = std::acos(d / r);
    double f = (t - std::sin(t) * std::cos(t)) / CV_PI;  // segment beyond the chord
    (f > frac ? lo : hi) = d;
  }
  double d = 0.5 * (lo + hi);
  cv::Point2d n(std::cos(angle), std::sin(angle)), t(-n.y, n.x);
  cv::Point2d a = c + n * d, b = c + n * (r * 3);
  Occluder o;
  o.polygon = {a - t * (r * 3), a + t * (r * 3), b + t * (r * 3), b - t * (r * 3)};
  return o;
}

}  // namespace pinarray::tracker::test
