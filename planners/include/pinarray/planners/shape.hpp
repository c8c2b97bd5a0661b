// Target shapes: the paper's Table I shapes, CSV height maps, images, and the normalizations.
#pragma once

#include <cstdint>  // uint64_t
#include <string>   // std::string

#include <Eigen/Core>  // Eigen::VectorXd

namespace pinarray::planners {

// Heights are relative to the array level (the start shape, half stroke), in strokes, raster
// order n = y * cols + x (row y, column x): what the accumulators must reach.
struct Shape {
  int rows = 0, cols = 0;
  Eigen::VectorXd f;
  std::string name;
  int size() const { return rows * cols; }
};

enum class Normalization {
  Paper,  // stretched to the full stroke: min -> -0.5, max -> +0.5 around the level (paper)
  Above,  // 0 ... 1 above the start level: min -> 0, max -> +0.5 stroke
  None    // heights are already strokes relative to the level
};
Normalization parse_normalization(const std::string& name);  // "paper", "above", "none"
const char* normalization_name(Normalization n);

// Raw heights z (any unit) of a named shape at rows x cols; throws std::invalid_argument.
// identity, plane (z = x + 2y), parabola (z = 2x^2 + 3y^2 - 3xy), checkers, peak (one raised
// module at x = 1, y = 2), random (uniform [0, 1), seeded).
Eigen::VectorXd named_heights(const std::string& name, int rows, int cols, uint64_t seed = 1);
// One row of the array per line, comma or white-space separated; rows/cols are set from the file.
Eigen::VectorXd load_csv(const std::string& path, int& rows, int& cols);
// A grayscale image resampled (area) to rows x cols; z = gray / 255, image top row = y 0.
Eigen::VectorXd load_image(const std::string& path, int rows, int cols);

// Map raw heights to strokes relative to the level; throws on NaN/inf or an empty shape. A flat
// shape normalizes to all zeros (nothing to display).
Shape normalize(const Eigen::VectorXd& z, int rows, int cols, Normalization n,
                const std::string& name = "");

}  // namespace pinarray::planners
