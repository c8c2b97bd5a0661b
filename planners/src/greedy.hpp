// Internal: the greedy loop that mp, mp2d and rbf share (match, refine, subtract; once in float64
// and once quantized against the modules' evaluation), with each method's parts in an engine.
#pragma once

#include <cmath>      // std::sqrt
#include <cstdint>    // int32_t
#include <exception>  // std::exception_ptr, std::current_exception, std::rethrow_exception
#include <vector>     // std::vector

#include "fork_join.hpp"  // fork_join

#include "internal.hpp"                 // Plan, QuantRun, ErrorTrack, term_budget, align_curves
#include "pinarray/planners/gabor.hpp"  // Rect

namespace pinarray::planners::detail {

// Where a term is nonzero: the raster range [n0, n0 + len) (wrapping at N), or a rectangle of
// the array (row major). Contributions and residual slices are laid out in this order.
struct Support {
  bool is_rect = false;
  int n0 = 0, len = 0;
  Rect rc;
  int N = 0, cols = 0;
  static Support range(int n0, int len, int N) {
    Support s;
    s.n0 = n0;
    s.len = len;
    s.N = N;
    return s;
  }
  static Support rect(const Rect& r, int cols) {
    Support s;
    s.is_rect = true;
    s.rc = r;
    s.cols = cols;
    return s;
  }
  size_t size() const { return static_cast<size_t>(is_rect ? rc.w * rc.h : len); }
  // f(i, n): the i-th element of the support is module n.
  template <class F>
  void each(F f) const {
    if (!is_rect) {
      int n = ((n0 % N) + N) % N;
      for (int i = 0; i < len; ++i) {
        f(static_cast<size_t>(i), n);
        if (++n == N) n = 0;
      }
      return;
    }
    for (int j = 0; j < rc.h; ++j)
      for (int i = 0; i < rc.w; ++i)
        f(static_cast<size_t>(j * rc.w + i), (rc.y0 + j) * cols + rc.x0 + i);
  }
};

// The residual in hu over a support (what fit_amplitude matches).
inline void residual_hu(const QuantRun& q, const Support& sp, std::vector<double>& out) {
  out.resize(sp.size());
  sp.each([&](size_t i, int n) { out[i] = q.residual_hu(n); });
}

// An engine holds a method's search over its own residual:
//   explicit Engine(const Shape&);
//   Match match() const;  Match refine(const Match&) const;  static double energy(const Match&);
//   Support eval(const Match&, std::vector<double>& d) const;  // the float atom on its support
//   void subtract(const Support&, const double* d);            // residual -= d, updates
//   const Eigen::VectorXd& residual() const;
//   FloatTerm term(const Match&) const;
//   // The frame for a match, its support and its exact contribution (hu) on the modules shown
//   // by q; false when no frame can express what is left there (amplitude 0).
//   bool quantize(const Match&, const QuantRun& q, pa_msg&, Support&, std::vector<int32_t>&);
template <class Engine>
void greedy_plan(const Shape& s, const Options& o, Plan& p) {
  const int N = s.size();
  const int budget = term_budget(s, o);

  // Float64 run: the paper's dashed line (its own atoms, no quantization).
  auto float_run = [&] {
    std::vector<double> d;
    Engine e(s);
    ErrorTrack ef(s.f);
    p.errors.assign(1, ef.rel());
    p.approx = Eigen::VectorXd::Zero(N);
    for (int k = 0; k < budget; ++k) {
      auto m = e.match();
      if (o.pursuit) m = e.refine(m);
      if (Engine::energy(m) <= 1e-24 * ef.f2) break;
      const Support sp = e.eval(m, d);
      sp.each([&](size_t i, int n) {
        const double old = e.residual()(n);
        ef.change(old, old - d[i]);
        p.approx(n) += d[i];
      });
      e.subtract(sp, d.data());
      p.errors.push_back(ef.f2 > 0 ? e.residual().norm() / std::sqrt(ef.f2) : 0.0);
      p.float_terms.push_back(e.term(m));
    }
  };

  // Quantized run: the residual is what the modules will show, so every term also corrects the
  // rounding of the earlier ones.
  auto quantized_run = [&] {
    std::vector<double> d;
    QuantRun q(s, p, o);  // with Options::on_frame: the frames stream out as they are made
    Engine e(s);
    ErrorTrack eq(s.f);
    std::vector<int32_t> c;
    for (int k = 0; k < budget && !q.done(o); ++k) {
      const auto m0 = e.match();
      const auto m = o.pursuit ? e.refine(m0) : m0;
      if (Engine::energy(m) <= 0) break;
      pa_msg msg;
      Support sp;
      // The pursuit can move a frequency between two of the frame's steps, where its rounding
      // fits nothing (a plane's slow cosine rounds to a constant): then the matching step's
      // atom, which is on the dictionary's grid and so on the frame's. Only if neither can be
      // sent is the plan done.
      if (!e.quantize(m, q, msg, sp, c) && !(o.pursuit && e.quantize(m0, q, msg, sp, c))) break;
      d.resize(sp.size());
      sp.each([&](size_t i, int n) {
        d[i] = c[i] / double(PA_HU_PER_STROKE);
        const double old = e.residual()(n);
        eq.change(old, old - d[i]);
      });
      e.subtract(sp, d.data());
      const double rel = eq.f2 > 0 ? e.residual().norm() / std::sqrt(eq.f2) : 0.0;
      if (sp.is_rect)
        q.push_rect(msg, sp.rc.x0, sp.rc.y0, sp.rc.w, sp.rc.h, c, rel);
      else
        q.push_range(msg, sp.n0, c, rel);
    }
    p.displayed_hu = q.pred.acc();
  };

  // The runs are independent (they fill different members of p): on two threads when the pool
  // has them, so a plan takes the longer run's time, not the sum (their engines' recomputations
  // then run on their own thread). The quantized run goes first: it is the longer one and the
  // one whose frames are sent. A task must not throw through fork_join: errors are carried out.
  std::exception_ptr err[2];
  fork_join(2, [&](int i) {
    try {
      if (i == 0)
        quantized_run();
      else
        float_run();
    } catch (...) {
      err[i] = std::current_exception();
    }
  });
  for (const auto& x : err)
    if (x) std::rethrow_exception(x);
  align_curves(p);
}

}  // namespace pinarray::planners::detail
