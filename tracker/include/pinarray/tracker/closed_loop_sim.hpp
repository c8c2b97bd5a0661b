// The whole loop in simulation, in lock step: rendered frame -> tracker -> plan -> modules ->
// surface -> ball -> next frame. Used by the tests and by `pinarray-tracker sim`.
#pragma once

#include <cstdint>     // uint64_t
#include <functional>  // std::function
#include <optional>    // std::optional
#include <string>      // std::string
#include <vector>      // std::vector

#include <opencv2/core.hpp>  // cv::Point2d

#include "pinarray/tracker/calibration.hpp"   // Calibration
#include "pinarray/tracker/renderer.hpp"      // Lighting
#include "pinarray/tracker/tracker_loop.hpp"  // TrackerParams

namespace pinarray::tracker {

struct SimRunParams {
  ArrayGeometry geometry;
  BallSpec ball;
  TrackerParams tracker;
  std::string path = "rect:8,6";  // modules, around the array centre
  double speed_mps = 0.10;        // the paper's 10 cm/s
  double loops = 1.0;             // how long to run the path clock (in loops), after approach
  double max_time_s = 30;
  double fps = 60;
  bool oblique = false;  // camera view
  Lighting lighting;
  double flicker = 0.15;
  uint64_t seed = 1;
  double tau_s = 0.05, bus_delay_s = 0.004;
  cv::Point2d start_offset{0, 0};            // ball start relative to the path start, modules
  std::function<bool(double)> ball_visible;  // e.g. hide the ball for a while
};

struct SimSample {
  double t;
  cv::Point2d ball, target, centre, estimate;
  int state;
  bool seen;
  double path_t;
};

struct SimResult {
  std::vector<SimSample> trace;
  std::vector<cv::Point2d> path_outline;
  Calibration calibration;
  double rms_error = 0, max_error = 0;          // |ball - reference(t)| while the clock runs
  double rms_path_dist = 0, max_path_dist = 0;  // distance of the ball from the path
  double loops_done = 0;                        // net progress of the ball along the path, in loops
  bool fell_off = false;
  int frames = 0, detections = 0, reacquired = 0;
  std::string error;  // setup failure (empty when it ran)
};

SimResult run_sim(const SimRunParams& p);

// Place the ball at four known modules on a flat surface, detect it, fit the homography:
// the calibration procedure for a real setup too (ball in the four corners).
std::optional<Calibration> calibrate_with_ball(const Renderer& ren, std::string* err);

// Ball path vs target path (and the Gaussian's centre) over the array, written as PNG.
bool plot_paths(const std::string& png, const ArrayGeometry& g,
                const std::vector<cv::Point2d>& path, const std::vector<SimResult*>& runs,
                const std::vector<std::string>& labels, const std::string& title);

}  // namespace pinarray::tracker
