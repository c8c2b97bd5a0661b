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
