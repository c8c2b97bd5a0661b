// The simulated camera: renders the simulated surface and ball as a FrameSource, with lighting
// that drifts, sensor noise, and optional occluders or hidden-ball periods for tests.
#pragma once

#include <functional>  // std::function
#include <vector>      // std::vector

#include <opencv2/core.hpp>  // cv::RNG

#include "pinarray/tracker/ball_physics.hpp"  // BallSim
#include "pinarray/tracker/frame_source.hpp"  // FrameSource, Frame
#include "pinarray/tracker/renderer.hpp"      // Renderer, Lighting
#include "pinarray/tracker/surface.hpp"       // Surface

namespace pinarray::tracker {

class SimCamera : public FrameSource {
 public:
  SimCamera(Renderer r, const Surface& s, const BallSim& b, uint64_t seed = 1);
  void set_time(double t_s) { t_ = t_s; }
  bool read(Frame* f) override;
  std::string describe() const override { return "sim"; }
  const RenderTruth& truth() const { return truth_; }
  const Renderer& renderer() const { return ren_; }

  Lighting lighting;
  double flicker = 0.15;  // exposure drifts by this fraction (slow sine + per-frame jitter)
  std::function<bool(double)> ball_visible;                                    // default: always
  std::function<std::vector<Occluder>(double, const RenderTruth&)> occluders;  // default: none
  bool wall_clock = false;  // stamp frames with the wall clock instead of simulated time

 private:
  Renderer ren_;
  const Surface& surf_;
  const BallSim& ball_;
  cv::RNG rng_;
  double t_ = 0;
  int64_t n_ = 0;
  RenderTruth truth_;
};

}  // namespace pinarray::tracker
