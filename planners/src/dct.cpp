// DCT planners (paper eq. 1 and its separable 2-D extension) and the FFTW transform behind them.
#include "pinarray/planners/dct.hpp"

#include <algorithm>  // std::stable_sort, std::copy
#include <cmath>      // std::cos
#include <mutex>      // std::mutex
#include <numeric>    // std::iota
#include <vector>     // std::vector

#include <fftw3.h>  // fftw_plan_r2r_1d, FFTW_REDFT10, fftw_plan_dft_r2c_2d

#include "fftw_util.hpp"  // fftw_lock (the one lock of FFTW's planner in the process)
#include "internal.hpp"   // plan_dct, QuantRun

namespace pinarray::planners {

// The 1-D transform is FFTW's REDFT10. The 2-D one goes through a real 2-D FFT (Makhoul 1980):
// FFTW's 2-D REDFT10 is ~3.5x slower than its 2-D r2c on this machine, and the reordering plus
// one twiddle pass cost less than that difference.
//   v[n1, n2] = x[p1(n1), p2(n2)], p(n) = 2n for n < ceil(N/2), p(N-1-n) = 2n+1 (evens, then odds
//   reversed); V = DFT2(v); with W_N = exp(-i pi / 2N) and V[k1, -k2] = conj(V[-k1, k2]):
//   y[k1, k2] = 2 Re(W1^k1 (W2^k2 V[k1, k2] + W2^-k2 V[k1, -k2])),
//   y[k1, N2 - k2] = -2 Im(W1^k1 (W2^k2 V[k1, k2] - W2^-k2 V[k1, -k2])).
struct Dct::Impl {
  int rows = 0, cols = 0, n = 0;
  bool two_d = false;
  double* in = nullptr;               // 1-D: REDFT10 input; 2-D: the reordered v
  double* out = nullptr;              // 1-D only
  fftw_complex* spec = nullptr;       // 2-D: V, rows x (cols / 2 + 1)
  std::vector<int> src_row, src_col;  // v[n1, n2] = x[src_row[n1], src_col[n2]]
  std::vector<double> w1r, w1i, w2r, w2i;
  fftw_plan plan = nullptr;
};

static void twiddles(int N, int count, std::vector<double>& re, std::vector<double>& im) {
  re.resize(static_cast<size_t>(count));
  im.resize(static_cast<size_t>(count));
  for (int k = 0; k < count; ++k) {
    re[static_cast<size_t>(k)] = std::cos(kPi * k / (2.0 * N));
    im[static_cast<size_t>(k)] = -std::sin(kPi * k / (2.0 * N));
  }
}

static std::vector<int> makhoul_order(int N) {
  std::vector<int> src(static_cast<size_t>(N));
  for (int n = 0; 2 * n < N; ++n) src[static_cast<size_t>(n)] = 2 * n;
  for (int n = 0; 2 * n + 1 < N; ++n) src[static_cast<size_t>(N - 1 - n)] = 2 * n + 1;
  return src;
}

Dct::Dct(int rows, int cols, bool two_d, bool measure) : impl_(new Impl) {
  std::lock_guard<std::mutex> lock(detail::fftw_lock());  // FFTW's planner: one at a time
  Impl& I = *impl_;
  I.rows = rows;
  I.cols = cols;
  I.n = rows * cols;
  I.two_d = two_d;
  const unsigned flags = measure ? FFTW_MEASURE : FFTW_ESTIMATE;
  I.in = fftw_alloc_real(static_cast<size_t>(I.n));
  if (two_d) {
    I.spec = fftw_alloc_complex(static_cast<size_t>(rows * (cols / 2 + 1)));
    I.plan = fftw_plan_dft_r2c_2d(rows, cols, I.in, I.spec, flags);
    I.src_row = makhoul_order(rows);
    I.src_col = makhoul_order(cols);
    twiddles(rows, rows, I.w1r, I.w1i);
    twiddles(cols, cols / 2 + 1, I.w2r, I.w2i);
  } else {
    I.out = fftw_alloc_real(static_cast<size_t>(I.n));
    I.plan = fftw_plan_r2r_1d(I.n, I.in, I.out, FFTW_REDFT10, flags);
  }
}

Dct::~Dct() {
  std::lock_guard<std::mutex> lock(detail::fftw_lock());  // FFTW's planner: one at a time
  fftw_destroy_plan(impl_->plan);
  fftw_free(impl_->in);
  if (impl_->out) fftw_free(impl_->out);
  if (impl_->spec) fftw_free(impl_->spec);
}

void Dct::forward(const double* in, double* out) const {
  const Impl& I = *impl_;
  if (!I.two_d) {
    // Copies through the plan's own (aligned) buffers: the caller's arrays may be aligned
    // differently from what the plan was made for.
    std::copy(in, in + I.n, I.in);
    fftw_execute(I.plan);
    std::copy(I.out, I.out + I.n, out);
    return;
  }
  const int R = I.rows, C = I.cols, nc = C / 2 + 1;
  for (int n1 = 0; n1 < R; ++n1) {
    const double* src = in + static_cast<size_t>(I.src_row[static_cast<size_t>(n1)]) * C;
    double* dst = I.in + static_cast<size_t>(n1) * C;
    for (int n2 = 0; n2 < C; ++n2) dst[n2] = src[I.src_col[static_cast<size_t>(n2)]];
  }
  fftw_execute(I.plan);
  const int half = (C - 1) / 2;  // k2 in [1, half] pairs with C - k2 != k2
  for (int k1 = 0; k1 < R; ++k1) {
    const fftw_complex* A = I.spec + static_cast<size_t>(k1) * nc;
    const fftw_complex* B = I.spec + static_cast<size_t>((R - k1) % R) * nc;  // conj: V[k1, -k2]
    const double ar = I.w1r[static_cast<size_t>(k1)], ai = I.w1i[static_cast<size_t>(k1)];
    double* y = out + static_cast<size_t>(k1) * C;
    y[0] = 2.0 * (ar * (A[0][0] + B[0][0]) - ai * (A[0][1] - B[0][1]));
    for (int k2 = 1; k2 <= half; ++k2) {
      const double cr = I.w2r[static_cast<size_t>(k2)], ci = I.w2i[static_cast<size_t>(k2)];
      const double pr = cr * A[k2][0] - ci * A[k2][1], pi = cr * A[k2][1] + ci * A[k2][0];
      // Q = conj(W2^k2) conj(B) = conj(W2^k2 B)
      const double qr = cr * B[k2][0] - ci * B[k2][1], qi = -(cr * B[k2][1] + ci * B[k2][0]);
      const double sr = pr + qr, si = pi + qi, dr = pr - qr, di = pi - qi;
      y[k2] = 2.0 * (ar * sr - ai * si);
      y[C - k2] = -2.0 * (ar * di + ai * dr);
    }
    if (C % 2 == 0 && C > 1) {
      const int k2 = C / 2;
      const double cr = I.w2r[static_cast<size_t>(k2)], ci = I.w2i[static_cast<size_t>(k2)];
      const double pr = cr * A[k2][0] - ci * A[k2][1], pi = cr * A[k2][1] + ci * A[k2][0];
      const double qr = cr * B[k2][0] - ci * B[k2][1], qi = -(cr * B[k2][1] + ci * B[k2][0]);
      y[k2] = 2.0 * (ar * (pr + qr) - ai * (pi + qi));
    }
  }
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
