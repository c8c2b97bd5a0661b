// Internal to the planners library: one entry point per method and shared loop helpers.
#pragma once

#include <cmath>       // std::sqrt
#include <functional>  // std::function
#include <vector>      // std::vector

#include "pinarray/planners/planner.hpp"   // Plan, Shape, Options
#include "pinarray/planners/predict.hpp"   // Predictor
#include "pinarray/planners/quantize.hpp"  // check_frame

namespace pinarray::planners::detail {

Plan plan_sequential(const Shape& s, const Options& o);
Plan plan_dct(const Shape& s, const Options& o, bool two_d);
Plan plan_mp(const Shape& s, const Options& o);
Plan plan_mp2d(const Shape& s, const Options& o);
Plan plan_omp(const Shape& s, const Options& o);
Plan plan_rbf(const Shape& s, const Options& o);
Plan plan_wave(const Shape& s, const Options& o);

inline int term_budget(const Shape& s, const Options& o) {
  return o.max_terms > 0 ? o.max_terms : s.size();
}

// Relative error kept incrementally: ||r||^2 changes only where a term touched the residual.
struct ErrorTrack {
  double f2 = 0.0, r2 = 0.0;
  explicit ErrorTrack(const Eigen::VectorXd& f) : f2(f.squaredNorm()), r2(f2) {}
  void change(double old_r, double new_r) { r2 += new_r * new_r - old_r * old_r; }
  double rel() const { return f2 > 0.0 ? std::sqrt(std::max(r2, 0.0) / f2) : 0.0; }
};

// Quantized side of a plan: the frames, the modules' accumulators and the displayed error.
struct QuantRun {
  const Shape& s;
  Predictor pred;
  Plan& plan;
  // Options::on_frame, called after each frame is final: only the greedy loop (mp, mp2d, rbf,
  // streams_frames) passes the Options; the other methods fix their frames at the end.
  const std::function<void(const pa_msg&)>* hook = nullptr;
  QuantRun(const Shape& shape, Plan& p) : s(shape), pred(shape.rows, shape.cols), plan(p) {
    plan.errors_quantized.assign(1, shape.f.norm() > 0.0 ? 1.0 : 0.0);
  }
  QuantRun(const Shape& shape, Plan& p, const Options& o)
      : s(shape), pred(shape.rows, shape.cols), plan(p), hook(o.on_frame ? &o.on_frame : nullptr) {
    plan.errors_quantized.assign(1, shape.f.norm() > 0.0 ? 1.0 : 0.0);
  }
  // The residual in hu at module n (target minus accumulator).
  double residual_hu(int n) const {
    return s.f(n) * PA_HU_PER_STROKE - pred.acc()[static_cast<size_t>(n)];
  }
  void push(const pa_msg& m) {
    check_frame(m);
    plan.items.push_back(m);
    pred.apply(m);
    plan.errors_quantized.push_back(pred.rel_error(s.f));
    if (hook) (*hook)(m);
  }
  // A term whose contribution over [n0, n0 + len) was already computed (all else is 0).
  void push_range(const pa_msg& m, int n0, const std::vector<int32_t>& c, double rel) {
    check_frame(m);
    plan.items.push_back(m);
    pred.add_range(n0, c);
    plan.errors_quantized.push_back(rel);
    if (hook) (*hook)(m);
  }
  void push_rect(const pa_msg& m, int x0, int y0, int w, int h, const std::vector<int32_t>& c,
                 double rel) {
    check_frame(m);
    plan.items.push_back(m);
    pred.add_rect(x0, y0, w, h, c);
    plan.errors_quantized.push_back(rel);
    if (hook) (*hook)(m);
  }
  bool done(const Options& o) const {
    return o.target_error > 0.0 && plan.errors_quantized.back() <= o.target_error;
  }
};

// Sum of squared differences between a residual and a contribution, both hu.
inline double sse_hu(const std::vector<double>& r, const std::vector<int32_t>& c) {
  double e = 0;
  for (size_t i = 0; i < r.size(); ++i) e += (r[i] - c[i]) * (r[i] - c[i]);
  return e;
}

// Make errors (float) as long as errors_quantized: pad with the last value or cut.
void align_curves(Plan& p);

}  // namespace pinarray::planners::detail
