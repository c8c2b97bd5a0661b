// Matching pursuit with 2-D Gabor atoms over (x, y): windowed 2-D FFTs per scale and position,
// local updates after each atom, and the mp2d planner on top of it.
#include <algorithm>  // std::clamp
#include <cmath>      // std::exp2
#include <complex>    // std::complex

#include "fftw_util.hpp"  // R2C
#include "greedy.hpp"     // greedy_plan, Support
#include "internal.hpp"   // plan_mp2d, QuantRun
#include "pinarray/planners/mp.hpp"

namespace pinarray::planners {

using cd = std::complex<double>;

static inline double pair_energy2(double qu, double qv, double S0, cd Z) {
  const double uu = 0.5 * (S0 + Z.real()), vv = 0.5 * (S0 - Z.real()), uv = 0.5 * Z.imag();
  const double det = uu * vv - uv * uv;
  if (det > 1e-12 * S0 * S0) return (vv * qu * qu - 2.0 * uv * qu * qv + uu * qv * qv) / det;
  return uu >= vv ? (uu > 0 ? qu * qu / uu : 0.0) : qv * qv / vv;
}

struct Mp2D::Impl {
  // One axis of a block: window length, FFT length, and per position the clipped window.
  struct Axis {
    int L = 0, Lf = 0, h = 0;
    bool full = false;
    std::vector<int> pos;
    std::vector<int> o0;                 // first array index of the window at each position
    std::vector<std::vector<double>> g;  // envelope over [o0, o0 + L) clipped (0 outside)
    std::vector<double> S;               // sum of g^2
    std::vector<std::vector<cd>> Z;      // sum g^2 e^{i 4 pi j x / Lf}, j < Lf
  };
  struct Block {
    double s = kInf;
    Axis ax, ay;
    detail::R2C* fft = nullptr;
    std::vector<double> bestE;  // per window iy * nx + ix
    std::vector<int> bestJ;     // jy * (Lfx/2+1) + jx
    double maxE = -1;
    int maxI = 0;
  };
  int rows = 0, cols = 0;
  MpDictionary dict;
  Eigen::VectorXd r;
  std::vector<Block> blocks;
  std::map<std::pair<int, int>, std::unique_ptr<detail::R2C>> ffts;

  void make_axis(Axis& a, double s, int extent, double hop) {
    if (!(s < kInf)) {
      a.full = true;
      a.L = extent;
      a.Lf = 1;
      while (a.Lf < extent) a.Lf *= 2;
      if (a.Lf < 16) a.Lf *= 2;  // small arrays: twice the frequencies (zero padding)
      a.h = 0;
    } else {
      // The window is the envelope's support |x - p| < 4 s / sqrt(pi) (clipped to the array), so
      // an atom touches only the windows it overlaps; bins 1 / Lf apart, Lf the power of two
      // >= max(bins_2d * s, 8), at most 256 (KX, KY are in 1/256 turn).
      int h = std::max(0, static_cast<int>(std::ceil(gauss_pi_radius(s))) - 1);
      while (gauss_pi(h + 1, s) > 0) ++h;
      while (h > 0 && !(gauss_pi(h, s) > 0)) --h;
      a.L = 2 * h + 1;
      a.h = h;
      a.Lf = 8;
      while (a.Lf < dict.bins_2d * s) a.Lf *= 2;
      a.Lf = std::min(256, a.Lf);
    }
    const int step = (s < kInf) ? std::max(1, static_cast<int>(std::lround(hop * s))) : extent;
    for (int p = 0; p < extent; p += step) a.pos.push_back(s < kInf ? p : 0);
    for (int p : a.pos) {
      const int o0 = a.full ? 0 : p - a.h;
      a.o0.push_back(o0);
      std::vector<double> g(static_cast<size_t>(a.L), 0.0);
      double S = 0;
      for (int m = 0; m < a.L; ++m) {
        const int x = o0 + m;
        if (x < 0 || x >= extent) continue;
        g[static_cast<size_t>(m)] = gauss_pi(x - p, s);
        S += g[static_cast<size_t>(m)] * g[static_cast<size_t>(m)];
      }
      std::vector<cd> Z(static_cast<size_t>(a.Lf));
      for (int j = 0; j < a.Lf; ++j) {
        cd z = 0;
        for (int m = 0; m < a.L; ++m) {
          const double w = g[static_cast<size_t>(m)];
          if (w != 0) z += w * w * std::polar(1.0, 4 * kPi * double(j) * (o0 + m) / a.Lf);
        }
        Z[static_cast<size_t>(j)] = z;
      }
      a.g.push_back(std::move(g));
      a.S.push_back(S);
      a.Z.push_back(std::move(Z));
    }
  }

  void build() {
    std::vector<double> scales;
    // Default widest scale: a quarter of the array, at most 8 modules (then the cosines).
    const double smax = dict.max_scale > 0
                            ? dict.max_scale
                            : std::max(dict.min_scale, std::min(std::max(rows, cols) / 4.0, 8.0));
    for (double s = dict.min_scale; s <= smax * (1 + 1e-9); s *= 2) scales.push_back(s);
    if (dict.cosines) scales.push_back(kInf);
    for (double s : scales) {
      Block b;
      b.s = s;
      make_axis(b.ax, s, cols, dict.hop);
      make_axis(b.ay, s, rows, dict.hop);
      auto& f = ffts[{b.ax.Lf, b.ay.Lf}];
      if (!f) f = std::make_unique<detail::R2C>(b.ax.Lf, b.ay.Lf);
      b.fft = f.get();
      b.bestE.assign(b.ax.pos.size() * b.ay.pos.size(), 0.0);
      b.bestJ.assign(b.bestE.size(), 0);
      blocks.push_back(std::move(b));
    }
  }

  void window(Block& b, int ix, int iy) {
    const Axis &ax = b.ax, &ay = b.ay;
    const int Lfx = ax.Lf, Lfy = ay.Lf, ncx = Lfx / 2 + 1;
    const int x0 = ax.o0[static_cast<size_t>(ix)], y0 = ay.o0[static_cast<size_t>(iy)];
    const auto& gx = ax.g[static_cast<size_t>(ix)];
    const auto& gy = ay.g[static_cast<size_t>(iy)];
    // Folded by the array index (x mod Lfx, y mod Lfy): bin (jx, jy) of the FFT is then the
    // correlation itself, no twiddle per bin.
    double* in = b.fft->in;
    std::fill(in, in + Lfx * Lfy, 0.0);
    const int kx0 = ((x0 % Lfx) + Lfx) % Lfx;
    for (int my = 0, ky = ((y0 % Lfy) + Lfy) % Lfy; my < ay.L;
         ++my, ky = ky + 1 == Lfy ? 0 : ky + 1) {
      const int y = y0 + my;
      const double wy = gy[static_cast<size_t>(my)];
      if (wy == 0 || y < 0 || y >= rows) continue;
      double* row = in + ky * Lfx;
      const double* rr = r.data() + y * cols;
      for (int mx = 0, kx = kx0; mx < ax.L; ++mx, kx = kx + 1 == Lfx ? 0 : kx + 1) {
        const int x = x0 + mx;
        const double wx = gx[static_cast<size_t>(mx)];
        if (wx == 0 || x < 0 || x >= cols) continue;
        row[kx] += rr[x] * wx * wy;
      }
    }
    b.fft->run();
    const double S0 = ax.S[static_cast<size_t>(ix)] * ay.S[static_cast<size_t>(iy)];
    const auto& Zx = ax.Z[static_cast<size_t>(ix)];
    const auto& Zy = ay.Z[static_cast<size_t>(iy)];
    double best = 0;
    int bj = 0;
    const double tiny = 1e-12 * S0 * S0;
    for (int jy = 0; jy < Lfy; ++jy) {
      const cd zy = Zy[static_cast<size_t>(jy)];  // Z[j] is already at frequency 2 j / Lf
      const cd* X = b.fft->out + jy * ncx;
      for (int jx = 0; jx < ncx; ++jx) {
        // pair_energy2 without its division: e > best <=> num > best det (det > 0).
        const double qu = X[jx].real(), qv = -X[jx].imag();
        const cd Z = Zx[static_cast<size_t>(jx)] * zy;
        const double uu = 0.5 * (S0 + Z.real()), vv = 0.5 * (S0 - Z.real()), uv = 0.5 * Z.imag();
        const double det = uu * vv - uv * uv;
        if (det > tiny) {
          const double num = vv * qu * qu - 2.0 * uv * qu * qv + uu * qv * qv;
          if (num > best * det) {
            best = num / det;
            bj = jy * ncx + jx;
          }
        } else {
          const double e = pair_energy2(qu, qv, S0, Z);
          if (e > best) {
            best = e;
            bj = jy * ncx + jx;
          }
        }
      }
    }
    const size_t wi = static_cast<size_t>(iy) * ax.pos.size() + static_cast<size_t>(ix);
    b.bestE[wi] = best;
    b.bestJ[wi] = bj;
  }

  void block_max(Block& b) {
    b.maxE = -1;
    for (size_t i = 0; i < b.bestE.size(); ++i)
      if (b.bestE[i] > b.maxE) {
        b.maxE = b.bestE[i];
        b.maxI = static_cast<int>(i);
      }
  }

  void all() {
    for (auto& b : blocks) {
      for (int iy = 0; iy < static_cast<int>(b.ay.pos.size()); ++iy)
        for (int ix = 0; ix < static_cast<int>(b.ax.pos.size()); ++ix) window(b, ix, iy);
      block_max(b);
    }
  }

  // Positions of an axis whose window touches [c0, c0 + len).
  static void touched(const Axis& a, int c0, int len, std::vector<int>& out) {
    out.clear();
    for (int i = 0; i < static_cast<int>(a.pos.size()); ++i) {
      const int o0 = a.o0[static_cast<size_t>(i)];
      if (a.full || (o0 < c0 + len && c0 < o0 + a.L)) out.push_back(i);
    }
  }
};

Mp2D::Mp2D(const Eigen::VectorXd& signal, int rows, int cols, const MpDictionary& dict)
    : impl_(new Impl) {
  impl_->rows = rows;
  impl_->cols = cols;
  impl_->dict = dict;
  impl_->r = signal;
  impl_->build();
  impl_->all();
}
Mp2D::~Mp2D() = default;
const Eigen::VectorXd& Mp2D::residual() const {
  return impl_->r;
}
void Mp2D::reset(const Eigen::VectorXd& residual) {
  impl_->r = residual;
  impl_->all();
}

long Mp2D::atoms() const {
  long n = 0;
  for (const auto& b : impl_->blocks)
    n += static_cast<long>(b.bestE.size()) * (b.ax.Lf / 2 + 1) * b.ay.Lf;
  return n;
}

Mp2DMatch Mp2D::fit(double s, double px, double py, double kx, double ky) const {
  const Rect rc = gabor2d_rect(s, px, py, impl_->rows, impl_->cols);
  thread_local std::vector<double> rr, ee, th;
  const size_t n = static_cast<size_t>(rc.w * rc.h);
  rr.resize(n);
  ee.resize(n);
  th.resize(n);
  for (int j = 0; j < rc.h; ++j) {
    const int y = rc.y0 + j;
    const double gy = gauss_pi(y - py, s);
    for (int i = 0; i < rc.w; ++i) {
      const int x = rc.x0 + i;
      const size_t k = static_cast<size_t>(j * rc.w + i);
      rr[k] = impl_->r(y * impl_->cols + x);
      ee[k] = gauss_pi(x - px, s) * gy;
      th[k] = kx * x + ky * y;
    }
  }
  const PhaseFit f = fit_phase(rr.data(), ee.data(), th.data(), static_cast<int>(n));
  Mp2DMatch m;
  m.atom = {f.a, s, px, py, kx, ky, f.phi};
  m.energy = f.energy;
  return m;
}

Mp2DMatch Mp2D::match() const {
  const Impl::Block* bb = nullptr;
  for (const auto& b : impl_->blocks)
    if (!bb || b.maxE > bb->maxE) bb = &b;
  if (!bb || bb->maxE <= 0) return {};
  const size_t nx = bb->ax.pos.size();
  const int wi = bb->maxI;
  const int ix = static_cast<int>(static_cast<size_t>(wi) % nx),
            iy = static_cast<int>(static_cast<size_t>(wi) / nx);
  const int ncx = bb->ax.Lf / 2 + 1;
  const int bj = bb->bestJ[static_cast<size_t>(wi)];
  const int jx = bj % ncx, jy = bj / ncx;
  double ky = double(jy) / bb->ay.Lf;
  if (ky >= 0.5) ky -= 1.0;
  const double px = bb->s < kInf ? bb->ax.pos[static_cast<size_t>(ix)] : 0.0;
  const double py = bb->s < kInf ? bb->ay.pos[static_cast<size_t>(iy)] : 0.0;
  return fit(bb->s, px, py, double(jx) / bb->ax.Lf, ky);
}

Mp2DMatch Mp2D::refine(const Mp2DMatch& m0) const {
  Mp2DMatch best = m0;
  if (best.energy <= 0) return best;
  const bool env = best.atom.s < kInf;
  double dp = env ? std::max(0.5, 0.25 * best.atom.s) : 0.0;
  double dk = env ? 0.25 / std::max(1.0, best.atom.s) : 0.5 / std::max(impl_->rows, impl_->cols);
  double dls = env ? 0.5 : 0.0;
  for (int round = 0; round < 4; ++round) {
    bool improved = true;
    for (int it = 0; improved && it < 3; ++it) {
      improved = false;
      for (int c = 0; c < 5; ++c) {
        if (!env && (c == 0 || c == 1 || c == 4)) continue;
        for (int sg : {-1, 1}) {
          Gabor2D g = best.atom;
          if (c == 0) g.px = std::clamp(g.px + sg * dp, 0.0, impl_->cols - 1.0);
          if (c == 1) g.py = std::clamp(g.py + sg * dp, 0.0, impl_->rows - 1.0);
          if (c == 2) g.kx = std::clamp(g.kx + sg * dk, 0.0, 0.5);
          if (c == 3) g.ky = std::clamp(g.ky + sg * dk, -0.5, 0.5);
          if (c == 4) {
            g.s *= std::exp2(sg * dls);
            if (g.s < 0.45 || g.s > 100.0) continue;
          }
          const Mp2DMatch t = fit(g.s, g.px, g.py, g.kx, g.ky);
          if (t.energy > best.energy * (1 + 1e-12)) {
            best = t;
            improved = true;
          }
        }
      }
    }
    dp *= 0.5;
    dk *= 0.5;
    dls *= 0.5;
  }
  return best;
}

void Mp2D::subtract(const Rect& rc, const double* delta) {
  auto& I = *impl_;
  for (int j = 0; j < rc.h; ++j)
    for (int i = 0; i < rc.w; ++i) {
      const int x = rc.x0 + i, y = rc.y0 + j;
      if (x >= 0 && x < I.cols && y >= 0 && y < I.rows) I.r(y * I.cols + x) -= delta[j * rc.w + i];
    }
  std::vector<int> tx, ty;
  for (auto& b : I.blocks) {
    Impl::touched(b.ax, rc.x0, rc.w, tx);
    Impl::touched(b.ay, rc.y0, rc.h, ty);
    for (int iy : ty)
      for (int ix : tx) I.window(b, ix, iy);
    I.block_max(b);
  }
}

namespace detail {

namespace {

// mp2d's parts of the greedy loop (greedy.hpp).
struct Mp2DEngine {
  Mp2D mp;
  int rows, cols;
  explicit Mp2DEngine(const Shape& s) : mp(s.f, s.rows, s.cols), rows(s.rows), cols(s.cols) {}
  Mp2DMatch match() const { return mp.match(); }
  Mp2DMatch refine(const Mp2DMatch& m) const { return mp.refine(m); }
  static double energy(const Mp2DMatch& m) { return m.energy; }
  Support eval(const Mp2DMatch& m, std::vector<double>& d) const {
    const Rect rc = gabor2d_rect(m.atom.s, m.atom.px, m.atom.py, rows, cols);
    gabor2d_eval(m.atom, rc, d);
    return Support::rect(rc, cols);
  }
  void subtract(const Support& sp, const double* d) { mp.subtract(sp.rc, d); }
  const Eigen::VectorXd& residual() const { return mp.residual(); }
  FloatTerm term(const Mp2DMatch& m) const {
    const Gabor2D& g = m.atom;
    return {PA_K_T_GABOR2D, {g.a, g.s, g.px, g.py, g.kx, g.ky, g.phi}};
  }
  bool quantize(const Mp2DMatch& m, const QuantRun& q, pa_msg& msg, Support& out,
                std::vector<int32_t>& c) const {
    msg = gabor2d_fields(m.atom);
    const Gabor2D gq = gabor2d_decoded(msg);
    Gabor2D g2 = gq;
    g2.phi = mp.fit(gq.s, gq.px, gq.py, gq.kx, gq.ky).atom.phi;
    pa_msg alt = msg;
    alt.f[PA_T_GABOR2D_PHI] = gabor2d_fields(g2).f[PA_T_GABOR2D_PHI];
    if (gq.kx != m.atom.kx && -gq.kx != m.atom.kx) {
      // kx was folded or clamped (x Nyquist is not expressible): only the re-fitted phase fits.
      msg = alt;
    }
    // The support as the modules compute it (positions rounded): one module more each side.
    const Rect r0 = gabor2d_rect(gq.s, gq.px, gq.py, rows, cols);
    Rect rc{std::max(0, r0.x0 - 1), std::max(0, r0.y0 - 1), 0, 0};
    rc.w = std::min(cols, r0.x0 + r0.w + 1) - rc.x0;
    rc.h = std::min(rows, r0.y0 + r0.h + 1) - rc.y0;
    out = Support::rect(rc, cols);
    thread_local std::vector<double> rhu;
    residual_hu(q, out, rhu);
    const EvalFn eval = [&](const pa_msg& mm, std::vector<int32_t>& o) {
      q.pred.eval_rect(mm, rc.x0, rc.y0, rc.w, rc.h, o);
    };
    std::vector<int32_t> c2;
    fit_amplitude(msg, PA_T_GABOR2D_A, rhu, eval, c);
    fit_amplitude(alt, PA_T_GABOR2D_A, rhu, eval, c2);
    if (sse_hu(rhu, c2) < sse_hu(rhu, c)) {
      msg = alt;
      c.swap(c2);
    }
    return msg.f[PA_T_GABOR2D_A] != 0;
  }
};

}  // namespace

Plan plan_mp2d(const Shape& s, const Options& o) {
  Plan p;
  p.method = Method::Mp2d;
  p.rows = s.rows;
  p.cols = s.cols;
  greedy_plan<Mp2DEngine>(s, o, p);
  return p;
}

}  // namespace detail
}  // namespace pinarray::planners
