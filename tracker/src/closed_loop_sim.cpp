// Lock-step simulation of the whole loop, the ball calibration, and the tracking metrics.
#include "pinarray/tracker/closed_loop_sim.hpp"

#include <cmath>  // std::sqrt, std::ceil

#include "pinarray/tracker/ball_physics.hpp"  // BallSim
#include "pinarray/tracker/sim_camera.hpp"    // SimCamera
#include "pinarray/tracker/surface.hpp"       // LocalSurface

namespace pinarray::tracker {

std::optional<Calibration> calibrate_with_ball(const Renderer& ren, std::string* err) {
  const ArrayGeometry& g = ren.geometry();
  BallDetector det;
  std::vector<cv::Point2d> img, arr;
  double rsum = 0;
  SceneState s;
  s.heights.assign(static_cast<size_t>(g.rows * g.cols), g.level);
  cv::RNG rng(7);
  const double m = 2.0;  // two modules in from the edges: the ball stays on the array
  for (cv::Point2d a :
       {cv::Point2d(m, m), cv::Point2d(g.cols - 1 - m, m),
        cv::Point2d(g.cols - 1 - m, g.rows - 1 - m), cv::Point2d(m, g.rows - 1 - m)}) {
    s.ball_centre_m = {a.x * g.pitch_m, a.y * g.pitch_m, g.level * g.stroke_m + 0.04};
    cv::Mat f = ren.render(s, Lighting{}, rng);
    Detection d = det.detect(f);
    if (!d.found) {
      *err = "calibration: ball not found at module (" + std::to_string(a.x) + ", " +
             std::to_string(a.y) + "): " + d.reject;
      return std::nullopt;
    }
    img.push_back(d.centre);
    arr.push_back(a);
    rsum += d.radius;
  }
  auto c = Calibration::from_points(img, arr, g.rows, g.cols, err);
  if (c) c->ball_radius_px = rsum / 4;
  return c;
}

SimResult run_sim(const SimRunParams& p) {
  SimResult res;
  const ArrayGeometry& g = p.geometry;
  CameraModel cam = p.oblique ? CameraModel::oblique_view(g) : CameraModel::top_view(g);
  Renderer ren(g, p.ball, cam);
  auto cal = calibrate_with_ball(ren, &res.error);
  if (!cal) return res;
  res.calibration = *cal;
  auto path = parse_trajectory(p.path, g, p.speed_mps, &res.error);
  if (!path) return res;
  res.path_outline = path->outline();

  LocalSurface surf(g, p.tau_s, 0.125, p.bus_delay_s);
  BallSim ball(g, p.ball);
  ball.place(path->at(0).p + p.start_offset);
  SimCamera camera(ren, surf, ball, p.seed);
  camera.lighting = p.lighting;
  camera.flicker = p.flicker;
  camera.ball_visible = p.ball_visible;
  LocalPlanSink sink(surf);
  Tracker tracker(*cal, g, p.ball, *path, p.tracker, sink);

  // The dip starts under the ball (as if it had been placed in it), settled.
  {
    RbfTerm t0{p.tracker.control.amplitude, p.tracker.control.sigma, ball.position()};
    surf.submit(rbf_plan(t0, 0, 0, g.rows, g.cols));
    for (int i = 0; i < 200; ++i) surf.step(0.005);
  }

  const double dt = 1.0 / p.fps;
  const int sub = 4;
  double t = 0, ss_e = 0, ss_d = 0, last_s = -1, progress = 0;
  int n_err = 0;
  const double L = path->length(), T = path->duration() * p.loops;
  while (t < p.max_time_s) {
    camera.set_time(t);
    Frame f;
    camera.read(&f);
    auto st = tracker.process(f);
    ++res.frames;
    res.detections += st.ball_seen;
    res.reacquired = st.reacquired;
    SimSample s{t,
                ball.position(),
                {st.target[0], st.target[1]},
                {st.term_centre[0], st.term_centre[1]},
                {st.ball[0], st.ball[1]},
                st.state,
                st.ball_seen != 0,
                tracker.path_time()};
    if (tracker.running()) {
      // Tracking error against the reference on the clock, and the distance from the path.
      double e = cv::norm(s.ball - s.target), d = path->distance_to(s.ball);
      ss_e += e * e;
      ss_d += d * d;
      ++n_err;
      res.max_error = std::max(res.max_error, e);
      res.max_path_dist = std::max(res.max_path_dist, d);
      double sp = path->progress_of(s.ball);
      if (last_s >= 0) {
        double ds = sp - last_s;
        if (path->closed()) {
          if (ds > L / 2) ds -= L;
          if (ds < -L / 2) ds += L;
        }
        progress += ds;
      }
      last_s = sp;
      res.trace.push_back(s);
      if (tracker.path_time() >= T) break;
    } else {
      res.trace.push_back(s);
    }
    for (int i = 0; i < sub; ++i) {
      surf.step(dt / sub);
      ball.step(dt / sub, surf.heights());
    }
    if (ball.off_array()) {
      res.fell_off = true;
      break;
    }
    t += dt;
  }
  if (n_err > 0) {
    res.rms_error = std::sqrt(ss_e / n_err);
    res.rms_path_dist = std::sqrt(ss_d / n_err);
  }
  res.loops_done = L > 0 ? progress / L : 0;
  return res;
}

}  // namespace pinarray::tracker
