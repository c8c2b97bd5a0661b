// One tracker step per camera frame: detect -> array coordinates -> estimate -> place the
// Gaussian -> publish the plan (latest wins) and the status. Lost ball: hold the last shape.
#pragma once

#include <cstdint>   // int64_t
#include <optional>  // std::optional

#include "pinarray/tracker/calibration.hpp"     // Calibration
#include "pinarray/tracker/controller.hpp"      // RbfController, RbfTerm
#include "pinarray/tracker/detector.hpp"        // BallDetector
#include "pinarray/tracker/estimator.hpp"       // BallEstimator
#include "pinarray/tracker/frame_source.hpp"    // Frame
#include "pinarray/tracker/plan_publisher.hpp"  // PlanSink
#include "pinarray/tracker/trajectory.hpp"      // Trajectory
#include "pinarray/tracker_status_t.hpp"        // pinarray::tracker_status_t

namespace pinarray::tracker {

struct TrackerParams {
  ControllerParams control;
  EstimatorParams estimate;
  DetectorParams detect;
  bool open_loop = false;
  int coast_frames = 8;          // missed frames before the ball counts as lost
  double approach_tol = 0.5;     // closed loop: the path clock starts once the ball is this close
  double approach_hold_s = 0.3;  // to the start point (modules) for this long
};

class Tracker {
 public:
  Tracker(Calibration cal, ArrayGeometry g, BallSpec b, const Trajectory& path, TrackerParams p,
          PlanSink& sink);
  // Process one frame; returns the status it published.
  pinarray::tracker_status_t process(const Frame& f);
  const RbfTerm& term() const { return term_; }
  double path_time() const { return path_t_; }
  bool running() const { return started_; }  // the path clock runs (approach done)
  const BallEstimator& estimator() const { return est_; }

 private:
  Calibration cal_;
  ArrayGeometry g_;
  const Trajectory& path_;
  TrackerParams p_;
  PlanSink& sink_;
  BallDetector det_;
  BallEstimator est_;
  RbfController ctl_;
  RbfTerm term_;
  bool have_term_ = false;
  int8_t state_;
  int misses_ = 0;
  int64_t plan_id_ = 0, frames_lost_ = 0, publish_failures_ = 0;
  int32_t reacquired_ = 0;
  double last_t_ = -1, path_t_ = 0, near_since_ = -1;
  bool started_ = false;
};

}  // namespace pinarray::tracker
