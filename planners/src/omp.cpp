// Orthogonal matching pursuit: MP's atoms, every amplitude re-fitted by least squares after each.
#include <algorithm>  // std::clamp

#include <Eigen/QR>  // Eigen::ColPivHouseholderQR

#include "internal.hpp"  // plan_omp, QuantRun
#include "pinarray/planners/mp.hpp"

namespace pinarray::planners::detail {

// Columns: the chosen atoms at unit amplitude over all modules; returns least-squares weights.
static Eigen::VectorXd ls_fit(const Eigen::MatrixXd& B, const Eigen::VectorXd& f) {
  return B.colPivHouseholderQr().solve(f);
}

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
    Eigen::MatrixXd B(N, 0);
    Eigen::VectorXd c;
    for (int k = 0; k < budget; ++k) {
      MpMatch m = mp.match();
      if (o.pursuit) m = mp.refine(m);
      if (m.energy <= 1e-24 * nf * nf) break;
      Gabor1D g = m.atom;
      g.a = 1.0;
      gabor1d_eval(g, N, {0, N}, d);
      B.conservativeResize(N, B.cols() + 1);
      B.col(B.cols() - 1) = Eigen::Map<Eigen::VectorXd>(d.data(), N);
      Eigen::VectorXd c2 = ls_fit(B, s.f);
      if (c2.cwiseAbs().maxCoeff() > 1.99) {
        // Nearly dependent atoms: the re-fit needs amplitudes no frame can carry. Keep the earlier
        // amplitudes and give this atom its matching-pursuit amplitude instead.
        c2.resize(B.cols());
        c2.head(B.cols() - 1) = c;
        c2(B.cols() - 1) = std::clamp(m.atom.a, -1.99, 1.99);
      }
      atoms.push_back(g);
      c = c2;
      mp.reset(s.f - B * c);
    }
    p.approx = Eigen::VectorXd::Zero(N);
    p.errors.assign(1, nf > 0 ? 1.0 : 0.0);
    for (int k = 0; k < B.cols(); ++k) {
      p.approx += c(k) * B.col(k);
      p.errors.push_back(nf > 0 ? (s.f - p.approx).norm() / nf : 0.0);
      const Gabor1D& g = atoms[static_cast<size_t>(k)];
      p.float_terms.push_back({PA_K_T_GABOR1D, {c(k), g.s, g.p, g.xi, g.phi}});
    }
  }
  // Quantized: the bases are what the modules evaluate for the quantized fields.
  QuantRun q(s, p);
  Mp1D mp(s.f);
  std::vector<pa_msg> msgs;
  Eigen::MatrixXd B(N, 0);
  Eigen::VectorXd c;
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
    B.conservativeResize(N, B.cols() + 1);
    B.col(B.cols() - 1) = col;
    Eigen::VectorXd c2 = ls_fit(B, s.f);
    if (c2.cwiseAbs().maxCoeff() > 1.99) {
      const Eigen::VectorXd res0 =
          B.cols() > 1 ? Eigen::VectorXd(s.f - B.leftCols(B.cols() - 1) * c) : s.f;
      c2.resize(B.cols());
      if (B.cols() > 1) c2.head(B.cols() - 1) = c;
      c2(B.cols() - 1) = std::clamp(res0.dot(col) / col.squaredNorm(), -1.99, 1.99);
    }
    msgs.push_back(msg);
    c = c2;
    const Eigen::VectorXd res = s.f - B * c;
    if (o.target_error > 0 && nf > 0 && res.norm() / nf <= o.target_error) break;
    mp.reset(res);
  }
  for (size_t k = 0; k < msgs.size(); ++k) {
    msgs[k].f[PA_T_GABOR1D_A] = amp_raw(c(static_cast<Eigen::Index>(k)));
    if (msgs[k].f[PA_T_GABOR1D_A] != 0) q.push(msgs[k]);
  }
  p.displayed_hu = q.pred.acc();
  align_curves(p);
  return p;
}

}  // namespace pinarray::planners::detail
