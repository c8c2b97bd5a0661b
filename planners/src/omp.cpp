// Orthogonal matching pursuit: MP's atoms, every amplitude re-fitted by least squares after each.
#include <algorithm>  // std::clamp, std::min
#include <cmath>      // std::sqrt
#include <vector>     // std::vector

#include <Eigen/Core>  // Eigen::MatrixXd, Eigen::Lower

#include "internal.hpp"  // plan_omp, QuantRun
#include "pinarray/planners/mp.hpp"

namespace pinarray::planners::detail {

namespace {

// Least squares over a growing set of columns. The Gram's Cholesky factor grows by one row per
// column (O(N k) for the new Gram row, O(k^2) for the triangular solves) instead of a QR of all
// k columns after each atom (O(N k^2), O(N K^3) over a plan: over a minute at 33x31).
// A column the earlier ones already span (numerically) keeps the amplitude it was given: it
// leaves the least-squares target and the factor.
class GrowingLs {
 public:
  GrowingLs(const Eigen::VectorXd& f, int kmax)
      : f_(f),
        B_(f.size(), kmax),
        L_(kmax, kmax),
        bt_(kmax),
        fixed_(Eigen::VectorXd::Zero(f.size())) {}

  // Adds column b; its amplitude is the re-fit's, or `fallback` (clamped to what a frame carries)
  // when the re-fit needs amplitudes beyond +-1.99 (nearly dependent atoms) or b is dependent.
  // The earlier amplitudes then stay as they were.
  void add(const Eigen::VectorXd& b, double fallback) {
    const int k = k_;
    const double bb = b.squaredNorm();
    // The Gram row over b's nonzero runs only (a local atom touches few modules).
    Eigen::VectorXd g = Eigen::VectorXd::Zero(k);
    const int N = static_cast<int>(b.size());
    for (int a = 0; a < N;) {
      if (b(a) == 0) {
        ++a;
        continue;
      }
      int e = a + 1, gap = 0;
      for (; e < N && gap < 8; ++e) gap = b(e) == 0 ? gap + 1 : 0;
      e -= gap;
      g.noalias() += B_.block(a, 0, e - a, k).transpose() * b.segment(a, e - a);
      a = e;
    }
    Eigen::VectorXd l = g;
    L_.topLeftCorner(k, k).triangularView<Eigen::Lower>().solveInPlace(l);
    const double dd = bb - l.squaredNorm();
    if (dd > 1e-12 * bb) {
      B_.col(k) = b;
      L_.row(k).head(k) = l.transpose();
      L_(k, k) = std::sqrt(dd);
      bt_(k) = b.dot(f_ - fixed_);
      // y = L^{-1} bt grows by one entry (the earlier ones stay unless a fixed column moved bt).
      y_.conservativeResize(k + 1);
      y_(k) = (bt_(k) - l.dot(y_.head(k))) / L_(k, k);
      k_ = k + 1;
      Eigen::VectorXd c2 = y_;
      L_.topLeftCorner(k_, k_).transpose().triangularView<Eigen::Upper>().solveInPlace(c2);
      if (c2.cwiseAbs().maxCoeff() > 1.99) {
        c2 = c_;
        c2.conservativeResize(k_);
        c2(k) = std::clamp(fallback, -1.99, 1.99);
      }
      c_ = c2;
      order_.push_back(k);
      return;
    }
    // Dependent: a fixed amplitude, outside the fit from now on.
    const double a = std::clamp(fallback, -1.99, 1.99);
    fixed_ += a * b;
    bt_.head(k) -= a * g;
    y_ = bt_.head(k);
    L_.topLeftCorner(k, k).triangularView<Eigen::Lower>().solveInPlace(y_);
    fixed_amp_.push_back(a);
    order_.push_back(-static_cast<int>(fixed_amp_.size()));
  }
  // The residual f - (all columns at their amplitudes).
  Eigen::VectorXd residual() const { return f_ - fixed_ - B_.leftCols(k_) * c_; }
  int size() const { return static_cast<int>(order_.size()); }
  // The amplitude of the i-th column added.
  double amp(int i) const {
    const int o = order_[static_cast<size_t>(i)];
    return o >= 0 ? c_(o) : fixed_amp_[static_cast<size_t>(-o - 1)];
  }

 private:
  const Eigen::VectorXd& f_;
  Eigen::MatrixXd B_, L_;  // the fitted columns; the Cholesky factor of their Gram
  Eigen::VectorXd bt_;     // B^T (f - fixed)
  Eigen::VectorXd y_;      // L^{-1} bt
  Eigen::VectorXd c_;      // fitted amplitudes
  Eigen::VectorXd fixed_;  // sum of the dependent columns at their amplitudes
  std::vector<double> fixed_amp_;
  std::vector<int> order_;  // per column added: its index in B, or -(1 + index in fixed_amp_)
  int k_ = 0;
};

}  // namespace

Plan plan_omp(const Shape& s, const Options& o) {
  // The plan is the final K-atom fit, one frame per atom in the order they were chosen, each with
  // its re-fitted amplitude; errors[K] is what the first K of those frames show. (A stream that
  // re-sends corrections would spend a frame per corrected amplitude.)
  Plan p;
  p.method = Method::Omp;
  p.rows = s.rows;
  p.cols = s.cols;
  const int N = s.size();
  const int budget = std::min(term_budget(s, o), N);  // more than N atoms cannot be independent
  const double nf = s.f.norm();
  std::vector<double> d;
  {
    Mp1D mp(s.f);
    std::vector<Gabor1D> atoms;
    std::vector<Eigen::VectorXd> cols;
    GrowingLs ls(s.f, budget);
    for (int k = 0; k < budget; ++k) {
      MpMatch m = mp.match();
      if (o.pursuit) m = mp.refine(m);
      if (m.energy <= 1e-24 * nf * nf) break;
      Gabor1D g = m.atom;
      g.a = 1.0;
      gabor1d_eval(g, N, {0, N}, d);
      cols.push_back(Eigen::Map<Eigen::VectorXd>(d.data(), N));
      ls.add(cols.back(), m.atom.a);
      atoms.push_back(g);
      // The re-fit moves every amplitude, so the residual's change is dense: a full recomputation.
      mp.reset(ls.residual());
    }
    p.approx = Eigen::VectorXd::Zero(N);
    p.errors.assign(1, nf > 0 ? 1.0 : 0.0);
    for (int k = 0; k < ls.size(); ++k) {
      const double a = ls.amp(k);
      p.approx += a * cols[static_cast<size_t>(k)];
      p.errors.push_back(nf > 0 ? (s.f - p.approx).norm() / nf : 0.0);
      const Gabor1D& g = atoms[static_cast<size_t>(k)];
      p.float_terms.push_back({PA_K_T_GABOR1D, {a, g.s, g.p, g.xi, g.phi}});
    }
  }
  // Quantized: the bases are what the modules evaluate for the quantized fields.
  QuantRun q(s, p);
  Mp1D mp(s.f);
  std::vector<pa_msg> msgs;
  GrowingLs ls(s.f, budget);
  std::vector<int32_t> hu;
  for (int k = 0; k < budget; ++k) {
    MpMatch m = mp.match();
    if (o.pursuit) m = mp.refine(m);
    if (m.energy <= 0) break;
    pa_msg msg = gabor1d_fields(m.atom, N);
    const Gabor1D gq = gabor1d_decoded(msg, N);
    Gabor1D g2 = gq;
    g2.phi = mp.fit(gq.s, gq.p, gq.xi).atom.phi;
    msg.f[PA_T_GABOR1D_PHI] = gabor1d_fields(g2, N).f[PA_T_GABOR1D_PHI];
    msg.f[PA_T_GABOR1D_A] = kAmpPerStroke;
    q.pred.eval_range(msg, 0, N, hu);
    Eigen::VectorXd col(N);
    for (int n = 0; n < N; ++n) col(n) = hu[static_cast<size_t>(n)] / double(PA_HU_PER_STROKE);
    if (col.squaredNorm() == 0) break;
    // The fallback amplitude: the matching-pursuit one for this basis on the current residual.
    const double a0 = mp.residual().dot(col) / col.squaredNorm();
    ls.add(col, a0);
    msgs.push_back(msg);
    const Eigen::VectorXd res = ls.residual();
    if (o.target_error > 0 && nf > 0 && res.norm() / nf <= o.target_error) break;
    mp.reset(res);
  }
  for (size_t k = 0; k < msgs.size(); ++k) {
    msgs[k].f[PA_T_GABOR1D_A] = amp_raw(ls.amp(static_cast<int>(k)));
    if (msgs[k].f[PA_T_GABOR1D_A] != 0) q.push(msgs[k]);
  }
  p.displayed_hu = q.pred.acc();
  align_curves(p);
  return p;
}

}  // namespace pinarray::planners::detail
