// The paper's Table I shapes at any size, CSV and image height maps, and the normalizations.
#include "pinarray/planners/shape.hpp"

#include <cmath>      // std::isfinite
#include <cstdlib>    // std::strtod
#include <fstream>    // std::ifstream
#include <random>     // std::mt19937_64
#include <sstream>    // std::ostringstream
#include <stdexcept>  // std::invalid_argument
#include <vector>     // std::vector

#include <opencv2/imgcodecs.hpp>  // cv::imread
#include <opencv2/imgproc.hpp>    // cv::resize

namespace pinarray::planners {

Normalization parse_normalization(const std::string& name) {
  if (name == "paper") return Normalization::Paper;
  if (name == "above") return Normalization::Above;
  if (name == "none") return Normalization::None;
  throw std::invalid_argument("unknown normalization '" + name + "' (paper, above, none)");
}

const char* normalization_name(Normalization n) {
  switch (n) {
    case Normalization::Paper:
      return "paper";
    case Normalization::Above:
      return "above";
    case Normalization::None:
      return "none";
  }
  return "?";
}

Eigen::VectorXd named_heights(const std::string& name, int rows, int cols, uint64_t seed) {
  if (rows < 1 || cols < 1 || rows > 256 || cols > 256)
    throw std::invalid_argument("array size must be 1..256 x 1..256");
  Eigen::VectorXd z(rows * cols);
  if (name == "random") {
    // Our own mapping of the 64-bit generator to [0, 1): the same numbers on every platform,
    // unlike std::uniform_real_distribution.
    std::mt19937_64 gen(seed);
    for (int n = 0; n < rows * cols; ++n) z(n) = static_cast<double>(gen() >> 11) * 0x1p-53;
    return z;
  }
  if (name == "peak" && (cols < 2 || rows < 3))
    throw std::invalid_argument("peak needs at least 3 rows x 2 columns (module x=1, y=2)");
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      double v;
      if (name == "identity") {
        v = x == y ? 1.0 : 0.0;
      } else if (name == "plane") {
        v = x + 2.0 * y;
      } else if (name == "parabola") {
        v = 2.0 * x * x + 3.0 * y * y - 3.0 * x * y;
      } else if (name == "checkers") {
        v = static_cast<double>((x + y) % 2);
      } else if (name == "peak") {
        v = (x == 1 && y == 2) ? 1.0 : 0.0;
      } else {
        throw std::invalid_argument("unknown shape '" + name +
                                    "' (identity, plane, parabola, checkers, peak, random)");
      }
      z(y * cols + x) = v;
    }
  }
  return z;
}

Eigen::VectorXd load_csv(const std::string& path, int& rows, int& cols) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("cannot open CSV height map '" + path + "'");
  std::vector<double> values;
  std::string line;
  int r = 0, c = -1, lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    for (char& ch : line)
      if (ch == ',' || ch == ';' || ch == '\t' || ch == '\r') ch = ' ';
    std::istringstream ls(line);
    std::string tok;
    int count = 0;
    while (ls >> tok) {
      char* end = nullptr;
      double v = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0')
        throw std::invalid_argument(path + ":" + std::to_string(lineno) + ": not a number '" + tok +
                                    "'");
      if (!std::isfinite(v))
        throw std::invalid_argument(path + ":" + std::to_string(lineno) + ": NaN or infinite");
      values.push_back(v);
      ++count;
    }
    if (count == 0) continue;  // blank line
    if (c >= 0 && count != c)
      throw std::invalid_argument(path + ":" + std::to_string(lineno) + ": " +
                                  std::to_string(count) + " values, earlier rows have " +
                                  std::to_string(c));
    c = count;
    ++r;
  }
  if (r == 0) throw std::invalid_argument("CSV height map '" + path + "' is empty");
  if (r > 256 || c > 256) throw std::invalid_argument("CSV height map larger than 256 x 256");
  rows = r;
  cols = c;
  return Eigen::Map<Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
}

Eigen::VectorXd load_image(const std::string& path, int rows, int cols) {
  if (rows < 1 || cols < 1 || rows > 256 || cols > 256)
    throw std::invalid_argument("array size must be 1..256 x 1..256");
  cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (img.empty()) throw std::invalid_argument("cannot load image '" + path + "'");
  cv::Mat small, f;
  cv::resize(img, small, cv::Size(cols, rows), 0, 0, cv::INTER_AREA);
  small.convertTo(f, CV_64F, 1.0 / 255.0);
  Eigen::VectorXd z(rows * cols);
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x) z(y * cols + x) = f.at<double>(y, x);
  return z;
}

Shape normalize(const Eigen::VectorXd& z, int rows, int cols, Normalization n,
                const std::string& name) {
  if (rows < 1 || cols < 1 || z.size() == 0) throw std::invalid_argument("empty shape");
  if (rows > 256 || cols > 256) throw std::invalid_argument("array larger than 256 x 256");
  if (z.size() != static_cast<Eigen::Index>(rows) * cols)
    throw std::invalid_argument("shape has " + std::to_string(z.size()) + " heights, " +
                                std::to_string(rows) + " x " + std::to_string(cols) + " needs " +
                                std::to_string(rows * cols));
  if (!z.allFinite()) throw std::invalid_argument("shape contains NaN or infinite heights");
  Shape s;
  s.rows = rows;
  s.cols = cols;
  s.name = name;
  if (n == Normalization::None) {
    if (z.cwiseAbs().maxCoeff() > 2.0)
      throw std::invalid_argument("heights beyond +-2 strokes (normalization none)");
    s.f = z;
    return s;
  }
  const double lo = z.minCoeff(), hi = z.maxCoeff();
  if (hi - lo <= 0.0) {
    s.f = Eigen::VectorXd::Zero(z.size());
    return s;
  }
  Eigen::VectorXd u = (z.array() - lo) / (hi - lo);  // 0 .. 1
  s.f = n == Normalization::Paper ? Eigen::VectorXd(u.array() - 0.5) : Eigen::VectorXd(0.5 * u);
  return s;
}

}  // namespace pinarray::planners
