// The displayed shape from the modules' own term evaluation, module by module.
#include "pinarray/planners/predict.hpp"

#include <cstddef>    // std::ptrdiff_t
#include <memory>     // std::shared_ptr, std::make_shared
#include <mutex>      // std::mutex, std::lock_guard
#include <stdexcept>  // std::invalid_argument
#include <utility>    // std::pair, std::make_pair

#include "pinarray/term_eval.h"  // pa_eval, pa_eval_data, pa_term_data, pa_eval_gabor2d_rect

namespace pinarray::planners {

namespace {

// Every module's pa_geom for a rows x cols array. The same for every plan of that size, and its
// 4,096 pa_geom_init calls at 64x64 were about half of a greedy plan's time to its first frame
// (~0.5 ms), so each size is made once and shared read-only; the last few sizes are kept.
std::shared_ptr<const std::vector<pa_geom>> geometry(int rows, int cols) {
  using Geom = std::shared_ptr<const std::vector<pa_geom>>;
  static std::mutex mu;
  static std::vector<std::pair<std::pair<int, int>, Geom>> cache;  // most recent last
  constexpr size_t kSizesKept = 8;
  std::lock_guard<std::mutex> lk(mu);
  for (size_t i = 0; i < cache.size(); ++i) {
    if (cache[i].first == std::make_pair(rows, cols)) {
      Geom g = cache[i].second;
      cache.erase(cache.begin() + static_cast<std::ptrdiff_t>(i));
      cache.emplace_back(std::make_pair(rows, cols), g);
      return g;
    }
  }
  auto v = std::make_shared<std::vector<pa_geom>>(static_cast<size_t>(rows * cols));
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x)
      pa_geom_init(&(*v)[static_cast<size_t>(y * cols + x)], static_cast<uint8_t>(x),
                   static_cast<uint8_t>(y), static_cast<uint16_t>(cols),
                   static_cast<uint16_t>(rows));
  if (cache.size() >= kSizesKept) cache.erase(cache.begin());
  cache.emplace_back(std::make_pair(rows, cols), v);
  return v;
}

}  // namespace

Predictor::Predictor(int rows, int cols) : rows_(rows), cols_(cols) {
  if (rows < 1 || cols < 1 || rows > 256 || cols > 256)
    throw std::invalid_argument("array size must be 1..256 x 1..256");
  geom_ = geometry(rows, cols);
  acc_.assign(static_cast<size_t>(rows * cols), 0);
}

void Predictor::apply(const pa_msg& m) {
  if (m.kind == PA_K_SETPOINT) {
    // pa_core: node n + 1 is raster module n (the planner's addressing convention).
    const int n = static_cast<int>(m.node) - 1;
    if (n >= 0 && n < size()) acc_[static_cast<size_t>(n)] = m.f[PA_SETPOINT_VALUE];
    return;
  }
  if (m.kind == PA_K_CTL_CLEAR) {
    acc_.assign(acc_.size(), 0);
    return;
  }
  if (!pa_kind_is_term(m.kind)) return;
  for (int n = 0; n < size(); ++n) {
    auto& a = acc_[static_cast<size_t>(n)];
    if (m.replace) a = 0;
    a += pa_eval(&(*geom_)[static_cast<size_t>(n)], &m);
  }
}

void Predictor::eval_range(const pa_msg& m, int n0, int len, std::vector<int32_t>& out) const {
  const int N = size();
  out.resize(static_cast<size_t>(len));
  // Packed once for all the modules: pa_eval(g, m) is pa_eval_data of these bytes.
  uint8_t d[8];
  const uint8_t form = pa_term_data(&m, d);
  int n = ((n0 % N) + N) % N;
  for (int i = 0; i < len; ++i) {
    out[static_cast<size_t>(i)] =
        form ? pa_eval_data(&(*geom_)[static_cast<size_t>(n)], form, d) : 0;
    if (++n == N) n = 0;
  }
}

void Predictor::add_range(int n0, const std::vector<int32_t>& c) {
  const int N = size();
  int n = ((n0 % N) + N) % N;
  for (int32_t v : c) {
    acc_[static_cast<size_t>(n)] += v;
    if (++n == N) n = 0;
  }
}

void Predictor::eval_rect(const pa_msg& m, int x0, int y0, int w, int h,
                          std::vector<int32_t>& out) const {
  out.assign(static_cast<size_t>(w * h), 0);
  uint8_t d[8];
  const uint8_t form = pa_term_data(&m, d);
  if (!form) return;
  if (m.kind == PA_K_T_GABOR2D && x0 >= 0 && y0 >= 0 && x0 + w <= cols_ && y0 + h <= rows_) {
    // Inside the array (mp2d's supports always are): the envelope per row and per column.
    if (w > 0 && h > 0)
      pa_eval_gabor2d_rect(d, geom_->data(), static_cast<uint16_t>(x0), static_cast<uint16_t>(y0),
                           static_cast<uint16_t>(w), static_cast<uint16_t>(h), out.data());
    return;
  }
  for (int j = 0; j < h; ++j) {
    const int y = y0 + j;
    if (y < 0 || y >= rows_) continue;
    for (int i = 0; i < w; ++i) {
      const int x = x0 + i;
      if (x < 0 || x >= cols_) continue;
      out[static_cast<size_t>(j * w + i)] =
          pa_eval_data(&(*geom_)[static_cast<size_t>(y * cols_ + x)], form, d);
    }
  }
}

void Predictor::add_rect(int x0, int y0, int w, int h, const std::vector<int32_t>& c) {
  for (int j = 0; j < h; ++j) {
    const int y = y0 + j;
    if (y < 0 || y >= rows_) continue;
    for (int i = 0; i < w; ++i) {
      const int x = x0 + i;
      if (x < 0 || x >= cols_) continue;
      acc_[static_cast<size_t>(y * cols_ + x)] += c[static_cast<size_t>(j * w + i)];
    }
  }
}

Eigen::VectorXd Predictor::shape() const {
  Eigen::VectorXd s(size());
  for (int n = 0; n < size(); ++n) s(n) = acc_[static_cast<size_t>(n)] / double(PA_HU_PER_STROKE);
  return s;
}

double Predictor::rel_error(const Eigen::VectorXd& f) const {
  const double nf = f.norm();
  if (nf == 0.0) return 0.0;
  return (f - shape()).norm() / nf;
}

}  // namespace pinarray::planners
