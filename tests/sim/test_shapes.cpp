// Shape characterization on the simulator: displayed heights match the quantized prediction.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <cstdio>  // std::printf

#include "pinarray/experiments/shape_char.hpp"  // run_shape_characterization

using namespace pinarray::experiments;

// All six Table I shapes with every planner method: after the last message (and the actuators
// settling) each module's height is within 1 % of stroke of what the planners predict the
// modules display, and so is the relative error.
TEST(ShapeCharacterization, MeasuredWithinOnePercentOfStrokeOfQuantizedPrediction) {
  ShapeOptions o;
  const ShapeResult r = run_shape_characterization(o);
  ASSERT_EQ(r.runs.size(), 6u * o.methods.size());
  for (const ShapeRun& s : r.runs) {
    ASSERT_EQ(s.err_measured.size(), static_cast<size_t>(s.messages) + 1) << s.shape;
    ASSERT_EQ(s.err_quantized.size(), s.err_measured.size()) << s.shape << " " << s.method;
    EXPECT_NEAR(s.err_measured.front(), 1.0, 0.01);  // the level, before any message
    EXPECT_LT(s.final_max_dev, 0.01) << s.shape << " " << s.method;
    EXPECT_LT(s.final_err_gap, 0.01) << s.shape << " " << s.method;
  }
}

TEST(ShapeCharacterization, AboveNormalizationPeakTakesOneSequentialMessage) {
  ShapeOptions o;
  o.shapes = {"peak"};
  o.methods = {"sequential", "mp"};
  o.normalization = "above";
  const ShapeResult r = run_shape_characterization(o);
  for (const ShapeRun& s : r.runs) {
    ASSERT_GE(s.err_measured.size(), 2u);
    std::printf("%s: error after 1 message %.4f (predicted %.4f)\n", s.method.c_str(),
                s.err_measured[1], s.err_quantized[1]);
    EXPECT_LT(s.err_measured[1], 0.01) << s.method;
  }
}
