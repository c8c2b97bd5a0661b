// Paper eq. 4: greedy Gaussian RBF terms (matching over centres and widths, continuous
// refinement, exact amplitude); K = 1 is the object-manipulation case.
#include <algorithm>  // std::clamp
#include <cmath>      // std::exp2

#include "greedy.hpp"    // greedy_plan, Support
#include "internal.hpp"  // plan_rbf, QuantRun
#include "pinarray/planners/gabor.hpp"

namespace pinarray::planners::detail {

namespace {

struct RbfFit {
  Rbf g;
  double energy = 0;
};

class RbfSearch {
 public:
  RbfSearch(const Eigen::VectorXd& f, int rows, int cols) : r(f), R(rows), C(cols) {
    for (double s = 0.5; s <= std::max(rows, cols); s *= 2) sig.push_back(s);
    sig.push_back(kInf);
  }
  // Best amplitude for a given centre and width on the residual.
  RbfFit fit(double sigma, double dx, double dy) const {
    const Rect rc = rbf_rect(sigma, dx, dy, R, C);
    double rg = 0, gg = 0;
    for (int j = 0; j < rc.h; ++j) {
      const double gy = gauss_sigma(rc.y0 + j - dy, sigma);
      for (int i = 0; i < rc.w; ++i) {
        const double g = gauss_sigma(rc.x0 + i - dx, sigma) * gy;
        rg += r((rc.y0 + j) * C + rc.x0 + i) * g;
        gg += g * g;
      }
    }
    RbfFit f;
    f.g = {gg > 0 ? rg / gg : 0.0, sigma, dx, dy};
    f.energy = gg > 0 ? rg * rg / gg : 0.0;
    return f;
  }
  // Matching step: every module as centre, every width of the dictionary (separable sums).
  RbfFit match() const {
    RbfFit best;
    std::vector<double> t(static_cast<size_t>(R * C)), gx, gy;
    for (double s : sig) {
      const int rad = s < kInf ? static_cast<int>(std::ceil(4 * s)) : std::max(R, C);
      auto g = [&](int d) { return gauss_sigma(d, s); };
      for (int y = 0; y < R; ++y)
        for (int x = 0; x < C; ++x) {
          double a = 0;
          for (int xx = std::max(0, x - rad); xx < std::min(C, x + rad + 1); ++xx)
            a += r(y * C + xx) * g(xx - x);
          t[static_cast<size_t>(y * C + x)] = a;
        }
      for (int y = 0; y < R; ++y)
        for (int x = 0; x < C; ++x) {
          double a = 0, sy = 0, sx = 0;
          for (int yy = std::max(0, y - rad); yy < std::min(R, y + rad + 1); ++yy) {
            a += t[static_cast<size_t>(yy * C + x)] * g(yy - y);
            sy += g(yy - y) * g(yy - y);
          }
          for (int xx = std::max(0, x - rad); xx < std::min(C, x + rad + 1); ++xx)
            sx += g(xx - x) * g(xx - x);
          const double e = a * a / (sx * sy);
          if (e > best.energy) best = fit(s, x, y);
        }
    }
    return best;
  }
  RbfFit refine(const RbfFit& f0) const {
    RbfFit best = f0;
    if (best.energy <= 0 || !(best.g.sigma < kInf)) return best;
    double dp = 0.5, dls = 0.5;
    for (int round = 0; round < 5; ++round) {
      bool improved = true;
      for (int it = 0; improved && it < 3; ++it) {
        improved = false;
        for (int c = 0; c < 3; ++c)
          for (int sg : {-1, 1}) {
            Rbf g = best.g;
            // Centres on the array, widths from half a module, amplitudes a frame can carry:
            // otherwise the search runs off to huge atoms whose tails alone touch the array.
            if (c == 0) g.dx = std::clamp(g.dx + sg * dp, 0.0, C - 1.0);
            if (c == 1) g.dy = std::clamp(g.dy + sg * dp, 0.0, R - 1.0);
            if (c == 2)
              g.sigma = std::clamp(g.sigma * std::exp2(sg * dls), 0.5, 4.0 * std::max(R, C));
            const RbfFit t = fit(g.sigma, g.dx, g.dy);
            if (std::abs(t.g.a) < 1.99 && t.energy > best.energy * (1 + 1e-12)) {
              best = t;
              improved = true;
            }
          }
      }
      dp *= 0.5;
      dls *= 0.5;
    }
    return best;
  }
  Eigen::VectorXd r;
  int R, C;
  std::vector<double> sig;
};

// rbf's parts of the greedy loop (greedy.hpp).
struct RbfEngine {
  RbfSearch rs;
  explicit RbfEngine(const Shape& s) : rs(s.f, s.rows, s.cols) {}
  RbfFit match() const { return rs.match(); }
  RbfFit refine(const RbfFit& f) const { return rs.refine(f); }
  static double energy(const RbfFit& f) { return f.energy; }
  Support eval(const RbfFit& f, std::vector<double>& d) const {
    const Rect rc = rbf_rect(f.g.sigma, f.g.dx, f.g.dy, rs.R, rs.C);
    rbf_eval(f.g, rc, d);
    return Support::rect(rc, rs.C);
  }
  void subtract(const Support& sp, const double* d) {
    sp.each([&](size_t i, int n) { rs.r(n) -= d[i]; });
  }
  const Eigen::VectorXd& residual() const { return rs.r; }
  FloatTerm term(const RbfFit& f) const { return {PA_K_T_RBF, {f.g.a, f.g.sigma, f.g.dx, f.g.dy}}; }
  bool quantize(const RbfFit& f, const QuantRun& q, pa_msg& msg, Support& out,
                std::vector<int32_t>& c) const {
    msg = rbf_fields(f.g);
    const Rbf gq = rbf_decoded(msg);
    // The support as the modules compute it (centre rounded): one module more each side.
    const Rect r0 = rbf_rect(gq.sigma, gq.dx, gq.dy, rs.R, rs.C);
    Rect rc{std::max(0, r0.x0 - 1), std::max(0, r0.y0 - 1), 0, 0};
    rc.w = std::min(rs.C, r0.x0 + r0.w + 1) - rc.x0;
    rc.h = std::min(rs.R, r0.y0 + r0.h + 1) - rc.y0;
    out = Support::rect(rc, rs.C);
    thread_local std::vector<double> rhu;
    residual_hu(q, out, rhu);
    const EvalFn eval = [&](const pa_msg& mm, std::vector<int32_t>& o) {
      q.pred.eval_rect(mm, rc.x0, rc.y0, rc.w, rc.h, o);
    };
    fit_amplitude(msg, PA_T_RBF_A, rhu, eval, c);
    return msg.f[PA_T_RBF_A] != 0;
  }
};

}  // namespace

Plan plan_rbf(const Shape& s, const Options& o) {
  Plan p;
  p.method = Method::Rbf;
  p.rows = s.rows;
  p.cols = s.cols;
  greedy_plan<RbfEngine>(s, o, p);
  return p;
}

}  // namespace pinarray::planners::detail
