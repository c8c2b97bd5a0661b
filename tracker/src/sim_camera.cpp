// Simulated camera frames from the simulated state.
#include "pinarray/tracker/sim_camera.hpp"

#include <cmath>    // std::sin
#include <utility>  // std::move

namespace pinarray::tracker {

SimCamera::SimCamera(Renderer r, const Surface& s, const BallSim& b, uint64_t seed)
    : ren_(std::move(r)), surf_(s), ball_(b), rng_(seed) {}

bool SimCamera::read(Frame* f) {
  SceneState s;
  s.heights = surf_.heights();
  s.ball = !ball_.off_array() && (!ball_visible || ball_visible(t_));
  s.ball_centre_m = ball_.centre_m(s.heights);
  Lighting l = lighting;
  l.gain *= 1.0 + flicker * (0.7 * std::sin(2 * CV_PI * 0.3 * t_) + 0.3 * rng_.uniform(-1.0, 1.0));
  if (occluders) {
    RenderTruth probe;
    cv::Point2d c;
    double rad = 0;
    if (ren_.camera().sphere_silhouette_centre(s.ball_centre_m, 0.04, &c, &rad)) {
      probe.centre_px = c;
      probe.radius_px = rad;
    }
    s.occluders = occluders(t_, probe);
  }
  f->bgr = ren_.render(s, l, rng_, &truth_);
  if (!s.ball) truth_.ball_in_image = false;
  f->index = n_++;
  f->utime = wall_clock ? now_utime() : static_cast<int64_t>(t_ * 1e6 + 0.5);
  return true;
}

}  // namespace pinarray::tracker
