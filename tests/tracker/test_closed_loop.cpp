// The whole loop in simulation on a 16x16 array: rendered frames -> detection -> plan -> pa_core
// modules -> surface -> rolling ball. Closed loop must complete the rectangle; open loop (the
// paper's method) runs the same path for comparison. Writes the path plot PNG.
#include <cstdio>  // std::printf

#include <gtest/gtest.h>  // TEST, EXPECT_*

#include "pinarray/tracker/closed_loop_sim.hpp"  // run_sim, plot_paths

using namespace pinarray::tracker;

namespace {
void print(const char* name, const SimResult& r, const ArrayGeometry& g) {
  std::printf(
      "%s: frames %d detections %d rms error %.3f modules (%.1f mm) max %.3f; path deviation rms "
      "%.3f max %.3f; loops %.3f fell_off %d\n",
      name, r.frames, r.detections, r.rms_error, r.rms_error * g.pitch_m * 1e3, r.max_error,
      r.rms_path_dist, r.max_path_dist, r.loops_done, r.fell_off);
}
}  // namespace

TEST(TrackerLoop, RectangleClosedLoopVersusOpenLoop) {
  SimRunParams p;  // 16 x 16, rect 8 x 6 modules (170 x 128 mm) at the paper's 10 cm/s
  SimResult closed = run_sim(p);
  ASSERT_TRUE(closed.error.empty()) << closed.error;
  print("closed loop", closed, p.geometry);
  SimRunParams po = p;
  po.tracker.open_loop = true;
  SimResult open = run_sim(po);
  ASSERT_TRUE(open.error.empty()) << open.error;
  print("open loop", open, p.geometry);
  ASSERT_TRUE(plot_paths(TRACKER_TEST_OUT "/rectangle_paths.png", p.geometry, closed.path_outline,
                         {&closed, &open}, {"closed loop", "open loop"},
                         "16x16 array, rect 8x6 modules at 10 cm/s"));
  EXPECT_FALSE(closed.fell_off);
  EXPECT_GE(closed.loops_done, 0.97);           // went all the way round
  EXPECT_LT(closed.rms_error, 0.35);            // modules (7.4 mm) behind/beside the reference
  EXPECT_LT(closed.max_path_dist, 0.8);         // never strays far from the rectangle
  EXPECT_EQ(closed.detections, closed.frames);  // seen in every frame
  EXPECT_LT(closed.rms_error, open.rms_error);  // closing the loop is better than the paper's
}

// The ball disappears from the image for 0.4 s mid-loop: the tracker reports LOST, holds the
// last shape (the same term), and picks the ball up again when it reappears.
TEST(TrackerLoop, LostBallHoldsShapeAndReacquires) {
  SimRunParams p;
  p.max_time_s = 14;
  const double t0 = 3.0, t1 = 3.4;
  p.ball_visible = [=](double t) { return t < t0 || t >= t1; };
  SimResult r = run_sim(p);
  ASSERT_TRUE(r.error.empty()) << r.error;
  print("hidden 0.4 s", r, p.geometry);
  int lost = 0;
  bool held = true;
  cv::Point2d first_lost_centre(-1, -1);
  for (const SimSample& s : r.trace) {
    if (s.state != pinarray::tracker_status_t::LOST) continue;
    ++lost;
    EXPECT_GE(s.t, t0);
    EXPECT_LT(s.t, t1 + 0.05);
    if (first_lost_centre.x < 0) first_lost_centre = s.centre;
    held = held && cv::norm(s.centre - first_lost_centre) < 1e-9;
  }
  EXPECT_GT(lost, 10);  // 0.4 s at 60 Hz minus the coasting frames
  EXPECT_TRUE(held);
  EXPECT_EQ(r.reacquired, 1);
  EXPECT_FALSE(r.fell_off);
  EXPECT_GE(r.loops_done, 0.97);
}

TEST(TrackerLoop, CircleClosedLoop) {
  SimRunParams p;
  p.path = "circle:4";  // 8 modules across, 25 modules round, 5.3 s at 10 cm/s
  SimResult r = run_sim(p);
  ASSERT_TRUE(r.error.empty()) << r.error;
  print("circle", r, p.geometry);
  ASSERT_TRUE(plot_paths(TRACKER_TEST_OUT "/circle_paths.png", p.geometry, r.path_outline, {&r},
                         {"closed loop"}, "16x16 array, circle r=4 modules at 10 cm/s"));
  EXPECT_GE(r.loops_done, 0.97);
  EXPECT_LT(r.rms_error, 0.35);
  EXPECT_LT(r.max_path_dist, 0.8);
}

TEST(TrackerLoop, WaypointsClosedLoop) {
  SimRunParams p;
  p.path = "waypoints:3,3;12,4;8,12;3,9";  // open polyline, ends at rest
  p.loops = 1.3;                           // run on after the end: the ball must stay there
  SimResult r = run_sim(p);
  ASSERT_TRUE(r.error.empty()) << r.error;
  print("waypoints", r, p.geometry);
  EXPECT_LT(r.rms_error, 0.35);
  ASSERT_FALSE(r.trace.empty());
  EXPECT_LT(cv::norm(r.trace.back().ball - cv::Point2d(3, 9)), 0.3);
}
