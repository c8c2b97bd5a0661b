// Shape characterization (paper Sec. IV-B, Fig. 5): relative error vs messages, measured on the
// simulated array next to the planners' float and quantized predictions.
#pragma once

#include <cstdint>  // uint64_t
#include <string>   // std::string
#include <vector>   // std::vector

#include <nlohmann/json.hpp>  // nlohmann::json

#include "pinarray/experiments/delay.hpp"  // Progress

namespace pinarray::experiments {

struct ShapeOptions {
  std::vector<std::string> shapes{"identity", "plane", "parabola", "checkers", "peak", "random"};
  // Paper: sequential, dct1d, mp; the planners' other methods work the same way.
  std::vector<std::string> methods{"sequential", "dct1d", "dct2d", "mp", "mp2d", "omp", "rbf"};
  int rows = 4, cols = 4;
  int max_terms = 0;      // planners' default (N messages)
  double settle_s = 2.0;  // after each message, before the "height scan"
  double t_msg_s = 0.005;
  uint64_t seed = 1;  // random shape, power-up positions
  int max_per_bus = 110;
  // "paper": stretched over the whole stroke around the level; "above": from the level up
  // (the paper's peak needing one sequential message reads like this); see planners/shape.hpp.
  std::string normalization = "paper";
};

struct ShapeRun {
  std::string shape, method;
  int messages = 0;
  // After K = 0 .. messages messages: the planners' float64 and quantized (bit exact)
  // predictions, and what the simulated array displays once settled (height change since the
  // level, like the paper's laser scan).
  std::vector<double> err_float, err_quantized, err_measured;
  // After the last message: the largest |measured - predicted| height of any module (strokes;
  // predicted = level + accumulator clamped to the stroke, as the module's target), and
  // |err_measured - err_quantized|.
  double final_max_dev = 0;
  double final_err_gap = 0;
  double sim_s = 0, wall_s = 0;
};

struct ShapeResult {
  ShapeOptions options;
  std::vector<ShapeRun> runs;
};

// One shape with one method on its own simulated array.
ShapeRun run_shape(const ShapeOptions& o, const std::string& shape, const std::string& method);
ShapeResult run_shape_characterization(const ShapeOptions& o, const Progress& progress = {});
nlohmann::json to_json(const ShapeResult& r);
std::string to_table(const ShapeResult& r);

}  // namespace pinarray::experiments
