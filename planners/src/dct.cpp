// DCT planners (paper eq. 1 and its separable 2-D extension) and the FFTW transform behind them.
#include "pinarray/planners/dct.hpp"

#include <algorithm>  // std::stable_sort
#include <cmath>      // std::cos
#include <mutex>      // std::mutex
#include <numeric>    // std::iota
#include <vector>     // std::vector

#include <fftw3.h>  // fftw_plan_r2r_1d, FFTW_REDFT10

#include "internal.hpp"  // plan_dct, QuantRun

namespace pinarray::planners {

namespace {
std::mutex& fftw_planner_mutex() {  // FFTW's planner is not thread safe; execution is
  static std::mutex m;
  return m;
}
}  // namespace

struct Dct::Impl {
  int n = 0;
  double* in = nullptr;
  double* out = nullptr;
  fftw_plan plan = nullptr;
};

Dct::Dct(int rows, int cols, bool two_d, bool measure) : impl_(new Impl) {
  std::lock_guard<std::mutex> lock(fftw_planner_mutex());
  impl_->n = rows * cols;
  impl_->in = fftw_alloc_real(static_cast<size_t>(impl_->n));
  impl_->out = fftw_alloc_real(static_cast<size_t>(impl_->n));
  const unsigned flags = measure ? FFTW_MEASURE : FFTW_ESTIMATE;
  impl_->plan =
      two_d ? fftw_plan_r2r_2d(rows, cols, impl_->in, impl_->out, FFTW_REDFT10, FFTW_REDFT10, flags)
            : fftw_plan_r2r_1d(impl_->n, impl_->in, impl_->out, FFTW_REDFT10, flags);
}

Dct::~Dct() {
  std::lock_guard<std::mutex> lock(fftw_planner_mutex());
  fftw_destroy_plan(impl_->plan);
  fftw_free(impl_->in);
  fftw_free(impl_->out);
}

void Dct::forward(const double* in, double* out) const {
  fftw_execute_r2r(impl_->plan, const_cast<double*>(in), out);  // new-array execute: no copy
}

namespace detail {

// Float basis of term index t (1-D) or (u, v) (2-D) at every module, including the factor 2 per
// nonzero index that the modules apply: f = sum a * basis.
static Eigen::VectorXd dct_basis(const Shape& s, bool two_d, int t) {
  const int N = s.size();
  Eigen::VectorXd b(N);
  if (!two_d) {
    const double w = t ? 2.0 : 1.0;
    for (int n = 0; n < N; ++n) b(n) = w * std::cos(kPi * t * (2 * n + 1) / (2.0 * N));
    return b;
  }
  const int u = t % s.cols, v = t / s.cols;
  const double w = (u ? 2.0 : 1.0) * (v ? 2.0 : 1.0);
  for (int y = 0; y < s.rows; ++y)
    for (int x = 0; x < s.cols; ++x)
      b(y * s.cols + x) = w * std::cos(kPi * u * (2 * x + 1) / (2.0 * s.cols)) *
                          std::cos(kPi * v * (2 * y + 1) / (2.0 * s.rows));
  return b;
}

static pa_msg dct_msg(const Shape& s, bool two_d, int t) {
  pa_msg m = make_msg(two_d ? PA_K_T_DCT2D : PA_K_T_DCT1D);
  if (two_d) {
    m.f[PA_T_DCT2D_U] = t % s.cols;
    m.f[PA_T_DCT2D_V] = t / s.cols;
  } else {
    m.f[PA_T_DCT1D_T] = t;
  }
  return m;
}

Plan plan_dct(const Shape& s, const Options& o, bool two_d) {
  Plan p;
  p.method = two_d ? Method::Dct2d : Method::Dct1d;
  p.rows = s.rows;
  p.cols = s.cols;
  const int N = s.size();
  const double scale = two_d ? 4.0 * N : 2.0 * N;  // coefficient a = transform / scale
  Dct dct(s.rows, s.cols, two_d);
  Eigen::VectorXd a(N);
  dct.forward(s.f.data(), a.data());
  a /= scale;
  std::vector<int> order(static_cast<size_t>(N));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int i, int j) { return std::abs(a(i)) > std::abs(a(j)); });
  const double amax = a.cwiseAbs().maxCoeff();
  while (!order.empty() && !(std::abs(a(order.back())) > 1e-12 * amax)) order.pop_back();
  const int budget = term_budget(s, o);

  // Float64: the paper's dashed lines.
  p.approx = Eigen::VectorXd::Zero(N);
  ErrorTrack ef(s.f);
  p.errors.assign(1, ef.rel());
  for (int k = 0; k < budget && k < static_cast<int>(order.size()); ++k) {
    const int t = order[static_cast<size_t>(k)];
    p.approx += a(t) * dct_basis(s, two_d, t);
    if (two_d)
      p.float_terms.push_back({PA_K_T_DCT2D, {double(t % s.cols), double(t / s.cols), a(t)}});
    else
      p.float_terms.push_back({PA_K_T_DCT1D, {double(t), a(t)}});
    const double nf = s.f.norm();
    p.errors.push_back(nf > 0 ? (s.f - p.approx).norm() / nf : 0.0);
  }

  // Quantized: the same indices in the same order, each amplitude fitted exactly to what the
  // modules show so far; once every index is sent, the largest coefficient of what is left.
  QuantRun q(s, p);
  std::vector<double> r(static_cast<size_t>(N));
  std::vector<int32_t> c;
  Eigen::VectorXd rv(N), ra(N);
  const EvalFn eval = [&](const pa_msg& m, std::vector<int32_t>& out) {
    q.pred.eval_range(m, 0, N, out);
  };
  for (int k = 0; k < budget && !q.done(o); ++k) {
    for (int n = 0; n < N; ++n) r[static_cast<size_t>(n)] = q.residual_hu(n);
    int t;
    if (k < static_cast<int>(order.size())) {
      t = order[static_cast<size_t>(k)];
    } else {
      for (int n = 0; n < N; ++n) rv(n) = r[static_cast<size_t>(n)];
      dct.forward(rv.data(), ra.data());
      ra.cwiseAbs().maxCoeff(&t);
      if (std::abs(ra(t)) / scale < 0.5 * PA_AMP_HU) break;  // rounds to a zero amplitude
    }
    pa_msg m = dct_msg(s, two_d, t);
    fit_amplitude(m, 0, r, eval, c);  // A is field 0 of both DCT kinds
    if (m.f[0] == 0 && k >= static_cast<int>(order.size())) break;
    // The error over all modules after adding c.
    ErrorTrack eq(s.f);
    double r2 = 0.0;
    for (int n = 0; n < N; ++n) {
      const double d = (r[static_cast<size_t>(n)] - c[static_cast<size_t>(n)]) / PA_HU_PER_STROKE;
      r2 += d * d;
    }
    q.push_range(m, 0, c, eq.f2 > 0 ? std::sqrt(r2 / eq.f2) : 0.0);
  }
  p.displayed_hu = q.pred.acc();
  align_curves(p);
  return p;
}

}  // namespace detail
}  // namespace pinarray::planners
