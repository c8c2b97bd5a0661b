// The tracker's per-frame step and its state machine (TRACKING / COASTING / LOST / OPEN_LOOP).
#include "pinarray/tracker/tracker_loop.hpp"

#include <chrono>  // std::chrono::steady_clock
#include <cmath>   // std::max

namespace pinarray::tracker {

using Status = pinarray::tracker_status_t;

Tracker::Tracker(Calibration cal, ArrayGeometry g, BallSpec b, const Trajectory& path,
                 TrackerParams p, PlanSink& sink)
    : cal_(std::move(cal)),
      g_(g),
      path_(path),
      p_(p),
      sink_(sink),
      det_(p.detect),
      est_(p.estimate),
      ctl_(g, b, p.control),
      state_(p.open_loop ? Status::OPEN_LOOP : Status::LOST) {
  if (cal_.ball_radius_px > 0) {
    // The ball's image size is known from calibration: only blobs near it are candidates.
    det_.params().radius_min_px = 0.7 * cal_.ball_radius_px;
    det_.params().radius_max_px = 1.35 * cal_.ball_radius_px;
  }
}

Status Tracker::process(const Frame& f) {
  Status st{};
  st.version = Status::VERSION;
  st.frame = f.index;
  st.frame_utime = f.utime;
  const double t = static_cast<double>(f.utime) * 1e-6;
  const double dt = last_t_ < 0 ? 0 : std::max(0.0, t - last_t_);
  last_t_ = t;

  // Detection: in the window around the prediction while tracking, else the whole frame.
  auto t0 = std::chrono::steady_clock::now();
  Detection d;
  bool tracked = est_.initialized() && misses_ < p_.coast_frames;
  if (tracked) {
    est_.predict(t);
    cv::Point2d c = cal_.to_image(est_.position());
    double r = cal_.ball_radius_px > 0 ? cal_.ball_radius_px : det_.params().radius_max_px;
    int m = static_cast<int>(1.6 * r + 12 + 4 * misses_);
    d = det_.detect_in(
        f.bgr, cv::Rect(static_cast<int>(c.x) - m, static_cast<int>(c.y) - m, 2 * m, 2 * m));
  }
  if (!d.found) d = det_.detect(f.bgr);
  st.detect_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

  bool accepted = false;
  if (d.found) {
    st.ball_px[0] = d.centre.x;
    st.ball_px[1] = d.centre.y;
    cv::Point2d a = cal_.to_array(d.centre);
    bool was_lost = !est_.initialized() || misses_ >= p_.coast_frames;
    if (was_lost) {
      est_.reset();
      if (state_ == Status::LOST && have_term_) ++reacquired_;
    }
    accepted = est_.update(a, t);
    if (!accepted) st.reject = "detection gated out (too far from the prediction)";
  } else {
    st.reject = d.reject;
  }
  st.ball_seen = accepted;
  if (accepted)
    misses_ = 0;
  else {
    ++misses_;
    ++frames_lost_;
  }
  const bool lost = !est_.initialized() || misses_ >= p_.coast_frames;

  RefPoint ref;
  if (p_.open_loop) {
    // The paper: the term runs along the path on the clock, whatever the ball does.
    path_t_ += dt;
    started_ = true;
    RefPoint lead = path_.at(path_t_ + p_.control.open_loop_lead_s);
    ref = path_.at(path_t_);
    term_ = ctl_.open_loop(lead);
    have_term_ = true;
    state_ = Status::OPEN_LOOP;
  } else if (lost) {
    // Hold the last shape (re-sent, so a restarted daemon shows it too); the path clock waits.
    state_ = Status::LOST;
    ref = path_.at(path_t_);
  } else {
    state_ = misses_ > 0 ? Status::COASTING : Status::TRACKING;
    cv::Point2d pos = est_.position(), vel = est_.velocity();
    if (!started_) {
      // Bring the ball to the start of the path, then start the clock.
      ref = path_.at(0);
      ref.v = ref.a = {0, 0};
      if (cv::norm(pos - ref.p) < p_.approach_tol) {
        if (near_since_ < 0) near_since_ = t;
        if (t - near_since_ >= p_.approach_hold_s) started_ = true;
      } else {
        near_since_ = -1;
      }
    } else {
      path_t_ += dt;
      ref = path_.at(path_t_);
    }
    term_ = ctl_.closed_loop(ref, pos, vel);
    // Keep the centre over the array (a dip beyond the edge would roll the ball off).
    term_.centre.x = std::clamp(term_.centre.x, 0.0, g_.cols - 1.0);
    term_.centre.y = std::clamp(term_.centre.y, 0.0, g_.rows - 1.0);
    have_term_ = true;
  }
  st.state = state_;
  st.target[0] = ref.p.x;
  st.target[1] = ref.p.y;
  if (est_.initialized()) {
    cv::Point2d pos = est_.position(), vel = est_.velocity();
    st.ball[0] = pos.x;
    st.ball[1] = pos.y;
    st.ball_velocity[0] = vel.x;
    st.ball_velocity[1] = vel.y;
    st.error = cv::norm(pos - ref.p);
  }
  if (have_term_) {
    pinarray::plan_t plan = rbf_plan(term_, ++plan_id_, now_utime(), g_.rows, g_.cols);
    if (!sink_.publish(plan)) ++publish_failures_;
    st.term_centre[0] = term_.centre.x;
    st.term_centre[1] = term_.centre.y;
    st.term_amplitude = term_.amplitude;
    st.term_sigma = term_.sigma;
  }
  st.plan_id = plan_id_;
  st.frames_lost = frames_lost_;
  st.reacquired = reacquired_;
  st.utime = now_utime();
  st.latency_ms = static_cast<double>(st.utime - f.utime) *
                  1e-3;  // meaningful when frames carry the wall clock
  sink_.status(st);
  return st;
}

}  // namespace pinarray::tracker
