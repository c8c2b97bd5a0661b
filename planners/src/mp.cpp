// Paper eq. 3: matching pursuit over periodic Gabor atoms on the raster index, both steps of
// Mallat & Zhang, with MPTK-style local correlation updates; and the mp planner on top of it.
#include "pinarray/planners/mp.hpp"

#include <algorithm>  // std::max, std::min
#include <cmath>      // std::cos, std::log2
#include <complex>    // std::complex
#include <memory>     // std::unique_ptr

#include "fftw_util.hpp"  // R2C, fftw_lock
#include "internal.hpp"   // plan_mp, QuantRun

namespace pinarray::planners {

namespace detail {

std::mutex& fftw_lock() {
  static std::mutex m;
  return m;
}

R2C::R2C(int nx_, int ny_) : nx(nx_), ny(ny_) {
  std::lock_guard<std::mutex> g(fftw_lock());
  in = fftw_alloc_real(static_cast<size_t>(nx * ny));
  out = reinterpret_cast<std::complex<double>*>(
      fftw_alloc_complex(static_cast<size_t>(ny * (nx / 2 + 1))));
  plan = ny == 1 ? fftw_plan_dft_r2c_1d(nx, in, reinterpret_cast<fftw_complex*>(out), FFTW_ESTIMATE)
                 : fftw_plan_dft_r2c_2d(ny, nx, in, reinterpret_cast<fftw_complex*>(out),
                                        FFTW_ESTIMATE);
}

R2C::~R2C() {
  std::lock_guard<std::mutex> g(fftw_lock());
  fftw_destroy_plan(plan);
  fftw_free(in);
  fftw_free(out);
}

}  // namespace detail

using cd = std::complex<double>;

// Energy removed by the best atom of span{u, v} (u = e cos, v = e sin) from correlations and Gram.
static inline double pair_energy(double qu, double qv, double S0, cd Z) {
  const double uu = 0.5 * (S0 + Z.real()), vv = 0.5 * (S0 - Z.real()), uv = 0.5 * Z.imag();
  const double det = uu * vv - uv * uv;
  if (det > 1e-12 * S0 * S0) return (vv * qu * qu - 2.0 * uv * qu * qv + uu * qv * qv) / det;
  return uu >= vv ? (uu > 0 ? qu * qu / uu : 0.0) : qv * qv / vv;
}

struct Mp1D::Impl {
  struct Block {
    double s = kInf;
    int L = 0, Lf = 0, h = 0, hop = 1;
    bool full = false, exact = true;
    std::vector<int> pos;
    std::vector<double> win;
    double S0 = 0;
    std::vector<cd> W2, tw;
    detail::R2C* fft = nullptr;
    std::vector<double> bestE;
    std::vector<int> bestJ;
    double maxE = -1;
    int maxI = 0;
  };
  int N = 0;
  MpDictionary dict;
  Eigen::VectorXd r;
  std::vector<Block> blocks;
  std::map<int, std::unique_ptr<detail::R2C>> ffts;

  void build();
  void window(Block& b, int i);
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
      for (int i = 0; i < static_cast<int>(b.pos.size()); ++i) window(b, i);
      block_max(b);
    }
  }
};

void Mp1D::Impl::build() {
  std::vector<double> scales;
  // Default widest scale: a quarter of the array, at most 64 modules; wider shapes are left to the
  // pure cosines (every wider scale costs a full-length recomputation per atom).
  const double smax =
      dict.max_scale > 0 ? dict.max_scale : std::max(dict.min_scale, std::min(N / 4.0, 64.0));
  for (double s = dict.min_scale; s <= smax * (1 + 1e-9); s *= 2) scales.push_back(s);
  if (dict.cosines) scales.push_back(kInf);
  for (double s : scales) {
    Block b;
    b.s = s;
    int L = 1;
    if (s < kInf) {
      while (L < 2.0 * gauss_pi_radius(s)) L *= 2;
    }
    if (!(s < kInf) || L >= N) {
      b.full = true;
      b.L = N;
      // Bins must stay periodic on the raster: fold only by a divisor of N, and only long ones.
      b.Lf = (s < kInf && N % dict.fold == 0 && N / dict.fold >= 16) ? N / dict.fold : N;
    } else {
      b.L = L;
      // Short windows are zero-padded to at least 8 bins (finer frequencies for small arrays).
      b.Lf = std::min(N, std::max(8, L / dict.fold));
      while (N % b.Lf != 0 && b.Lf > L) b.Lf /= 2;
    }
    b.h = b.L / 2;
    b.exact = N % b.Lf == 0;
    b.hop = (s < kInf) ? std::max(1, static_cast<int>(std::lround(dict.hop * s))) : N;
    for (int p = 0; p < N; p += b.hop) b.pos.push_back(p);
    b.win.resize(static_cast<size_t>(b.L));
    for (int m = 0; m < b.L; ++m)
      b.win[static_cast<size_t>(m)] = b.full ? gabor1d_env(s, b.h, m, N) : gauss_pi(m - b.h, s);
    std::vector<double> w2f(static_cast<size_t>(b.Lf), 0.0);
    b.S0 = 0;
    for (int m = 0; m < b.L; ++m) {
      const double w2 = b.win[static_cast<size_t>(m)] * b.win[static_cast<size_t>(m)];
      w2f[static_cast<size_t>(m % b.Lf)] += w2;
      b.S0 += w2;
    }
    b.W2.resize(static_cast<size_t>(b.Lf));
    b.tw.resize(static_cast<size_t>(b.Lf));
    for (int k = 0; k < b.Lf; ++k) {
      b.tw[static_cast<size_t>(k)] = std::polar(1.0, -2 * kPi * k / b.Lf);
    }
    // W2 by an FFT of the folded squared window.
    auto& f = ffts[b.Lf];
    if (!f) f = std::make_unique<detail::R2C>(b.Lf);
    b.fft = f.get();
    std::copy(w2f.begin(), w2f.end(), b.fft->in);
    b.fft->run();
    for (int k = 0; k <= b.Lf / 2; ++k) {
      b.W2[static_cast<size_t>(k)] = b.fft->out[k];
      if (k > 0 && k < b.Lf - k) b.W2[static_cast<size_t>(b.Lf - k)] = std::conj(b.fft->out[k]);
    }
    b.bestE.assign(b.pos.size(), 0.0);
    b.bestJ.assign(b.pos.size(), 0);
    blocks.push_back(std::move(b));
  }
}

void Mp1D::Impl::window(Block& b, int i) {
  const int n0 = b.pos[static_cast<size_t>(i)] - b.h;
  const int nj = b.Lf / 2 + 1;
  double best = 0;
  int bestj = 0;
  const bool wraps = n0 < 0 || n0 + b.L > N;
  if (!b.exact && wraps) {
    // The bins are not periodic on the raster here: direct sums with the true indices.
    for (int j = 0; j < nj; ++j) {
      cd Q = 0, Z = 0;
      for (int m = 0; m < b.L; ++m) {
        const int n = ((n0 + m) % N + N) % N;
        const double w = b.win[static_cast<size_t>(m)];
        Q += r(n) * w * std::polar(1.0, -2 * kPi * double(j) * n / b.Lf);
        Z += w * w * std::polar(1.0, 4 * kPi * double(j) * n / b.Lf);
      }
      const double e = pair_energy(Q.real(), -Q.imag(), b.S0, Z);
      if (e > best) {
        best = e;
        bestj = j;
      }
    }
  } else {
    double* in = b.fft->in;
    std::fill(in, in + b.Lf, 0.0);
    int n = ((n0 % N) + N) % N;
    for (int m = 0, k = 0; m < b.L; ++m) {
      in[k] += r(n) * b.win[static_cast<size_t>(m)];
      if (++n == N) n = 0;
      if (++k == b.Lf) k = 0;
    }
    b.fft->run();
    const int Lf = b.Lf;
    const int s0 = ((n0 % Lf) + Lf) % Lf;
    int a1 = 0, a2 = 0;  // (j n0) mod Lf and (2 j n0) mod Lf
    const cd* X = b.fft->out;
    for (int j = 0; j < nj; ++j) {
      const cd Q = b.tw[static_cast<size_t>(a1)] * X[j];
      const cd Z =
          std::conj(b.W2[static_cast<size_t>((2 * j) % Lf)] * b.tw[static_cast<size_t>(a2)]);
      const double e = pair_energy(Q.real(), -Q.imag(), b.S0, Z);
      if (e > best) {
        best = e;
        bestj = j;
      }
      a1 += s0;
      if (a1 >= Lf) a1 -= Lf;
      a2 += 2 * s0;
      while (a2 >= Lf) a2 -= Lf;
    }
  }
  b.bestE[static_cast<size_t>(i)] = best;
  b.bestJ[static_cast<size_t>(i)] = bestj;
}

Mp1D::Mp1D(const Eigen::VectorXd& signal, const MpDictionary& dict) : impl_(new Impl) {
  impl_->N = static_cast<int>(signal.size());
  impl_->dict = dict;
  impl_->r = signal;
  impl_->build();
  impl_->all();
}

Mp1D::~Mp1D() = default;
int Mp1D::size() const {
  return impl_->N;
}
const Eigen::VectorXd& Mp1D::residual() const {
  return impl_->r;
}

long Mp1D::atoms() const {
  long n = 0;
  for (const auto& b : impl_->blocks) n += static_cast<long>(b.pos.size()) * (b.Lf / 2 + 1);
  return n;
}

void Mp1D::reset(const Eigen::VectorXd& residual) {
  impl_->r = residual;
  impl_->all();
}

MpMatch Mp1D::fit(double s, double p, double xi) const {
  const int N = impl_->N;
  const Span sp = gabor1d_span(s, p, N);
  thread_local std::vector<double> rr, ee, th;
  rr.resize(static_cast<size_t>(sp.len));
  ee.resize(static_cast<size_t>(sp.len));
  th.resize(static_cast<size_t>(sp.len));
  int n = sp.n0;
  for (int i = 0; i < sp.len; ++i) {
    rr[static_cast<size_t>(i)] = impl_->r(n);
    ee[static_cast<size_t>(i)] = gabor1d_env(s, p, n, N);
    th[static_cast<size_t>(i)] = xi * n;
    if (++n == N) n = 0;
  }
  const PhaseFit f = fit_phase(rr.data(), ee.data(), th.data(), sp.len);
  MpMatch m;
  m.atom = {f.a, s, p, xi, f.phi};
  m.energy = f.energy;
  return m;
}

MpMatch Mp1D::match() const {
  const Impl::Block* bb = nullptr;
  for (const auto& b : impl_->blocks)
    if (!bb || b.maxE > bb->maxE) bb = &b;
  if (!bb || bb->maxE <= 0) return {};
  const int i = bb->maxI;
  return fit(bb->s, bb->pos[static_cast<size_t>(i)],
             double(bb->bestJ[static_cast<size_t>(i)]) / bb->Lf);
}

MpMatch Mp1D::refine(const MpMatch& m0) const {
  // Pursuit step: pattern search on (position, frequency, log2 scale), halving the steps.
  MpMatch best = m0;
  if (best.energy <= 0) return best;
  const int N = impl_->N;
  const bool env = best.atom.s < kInf;
  double dp = env ? std::max(0.5, 0.25 * best.atom.s) : 0.0;
  double dxi = env ? 0.25 / std::max(1.0, best.atom.s) : 0.5 / N;
  double dls = env ? 0.5 : 0.0;
  for (int round = 0; round < 4; ++round) {
    bool improved = true;
    for (int it = 0; improved && it < 3; ++it) {
      improved = false;
      for (int c = 0; c < 3; ++c) {
        for (int sg : {-1, 1}) {
          double s = best.atom.s, p = best.atom.p, xi = best.atom.xi;
          if (c == 0) {
            if (!env) continue;
            p = std::fmod(p + sg * dp + N, static_cast<double>(N));
          } else if (c == 1) {
            xi = std::clamp(xi + sg * dxi, 0.0, 0.5);
            if (xi == best.atom.xi) continue;
          } else {
            if (!env) continue;
            s = s * std::exp2(sg * dls);
            if (s < 0.25 || s > 2.0 * N) continue;
          }
          const MpMatch t = fit(s, p, xi);
          if (t.energy > best.energy * (1 + 1e-12)) {
            best = t;
            improved = true;
          }
        }
      }
    }
    dp *= 0.5;
    dxi *= 0.5;
    dls *= 0.5;
  }
  return best;
}

void Mp1D::subtract(int n0, const double* delta, int len) {
  auto& I = *impl_;
  const int N = I.N;
  int n = ((n0 % N) + N) % N;
  const int c0 = n;
  for (int i = 0; i < len; ++i) {
    I.r(n) -= delta[i];
    if (++n == N) n = 0;
  }
  for (auto& b : I.blocks) {
    const int np = static_cast<int>(b.pos.size());
    if (b.full || len + b.L >= N || N % b.hop != 0) {
      if (b.full || len + b.L >= N) {
        for (int i = 0; i < np; ++i) I.window(b, i);
      } else {
        for (int i = 0; i < np; ++i) {
          // circular intersection of [p - h, p - h + L) with [c0, c0 + len)
          const int st = ((b.pos[static_cast<size_t>(i)] - b.h - c0) % N + N) % N;
          if (st < len || st + b.L > N) I.window(b, i);
        }
      }
    } else {
      // Window at p intersects iff c0 - L + h < p < c0 + len + h (unwrapped).
      const int plo = c0 - b.L + b.h + 1, phi = c0 + len + b.h - 1;
      int i0 = plo >= 0 ? (plo + b.hop - 1) / b.hop : -((-plo) / b.hop);
      for (int q = i0; q * b.hop <= phi; ++q) {
        const int pm = ((q * b.hop) % N + N) % N;
        I.window(b, pm / b.hop);
      }
    }
    I.block_max(b);
  }
}

namespace detail {

Plan plan_mp(const Shape& s, const Options& o) {
  Plan p;
  p.method = Method::Mp;
  p.rows = s.rows;
  p.cols = s.cols;
  const int N = s.size();
  const int budget = term_budget(s, o);
  std::vector<double> d;

  // Float64 run: the paper's dashed line (its own atoms, no quantization).
  {
    Mp1D mp(s.f);
    ErrorTrack ef(s.f);
    p.errors.assign(1, ef.rel());
    p.approx = Eigen::VectorXd::Zero(N);
    for (int k = 0; k < budget; ++k) {
      MpMatch m = mp.match();
      if (o.pursuit) m = mp.refine(m);
      if (m.energy <= 1e-24 * ef.f2) break;
      const Span sp = gabor1d_span(m.atom.s, m.atom.p, N);
      gabor1d_eval(m.atom, N, sp, d);
      int n = sp.n0;
      for (int i = 0; i < sp.len; ++i) {
        const double old = mp.residual()(n);
        ef.change(old, old - d[static_cast<size_t>(i)]);
        p.approx(n) += d[static_cast<size_t>(i)];
        if (++n == N) n = 0;
      }
      mp.subtract(sp.n0, d.data(), sp.len);
      p.errors.push_back(ef.f2 > 0 ? mp.residual().norm() / std::sqrt(ef.f2) : 0.0);
      p.float_terms.push_back(
          {PA_K_T_GABOR1D, {m.atom.a, m.atom.s, m.atom.p, m.atom.xi, m.atom.phi}});
    }
  }

  // Quantized run: the residual is what the modules will show, so every atom also corrects the
  // rounding of the earlier ones.
  QuantRun q(s, p);
  Mp1D mp(s.f);
  ErrorTrack eq(s.f);
  std::vector<double> rhu;
  std::vector<int32_t> c;
  for (int k = 0; k < budget && !q.done(o); ++k) {
    MpMatch m = mp.match();
    if (o.pursuit) m = mp.refine(m);
    if (m.energy <= 0) break;
    pa_msg msg = gabor1d_fields(m.atom, N);
    const Gabor1D gq = gabor1d_decoded(msg, N);
    // The envelope support as the module computes it (positions rounded): one module more each
    // side.
    Span sp = gabor1d_span(gq.s, gq.p, N);
    if (sp.len < N) {
      sp.n0 -= 1;
      sp.len = std::min(N, sp.len + 2);
    }
    rhu.resize(static_cast<size_t>(sp.len));
    for (int i = 0, n = ((sp.n0 % N) + N) % N; i < sp.len; ++i, n = (n + 1) % N)
      rhu[static_cast<size_t>(i)] = q.residual_hu(n);
    const EvalFn eval = [&](const pa_msg& mm, std::vector<int32_t>& out) {
      q.pred.eval_range(mm, sp.n0, sp.len, out);
    };
    // Phase: the float atom's, or re-fitted for the quantized scale, position and frequency
    // (near 0 and 1/2 turn per module the phase is ill-conditioned): keep whichever the modules'
    // exact contribution fits better.
    {
      Gabor1D g2 = gq;
      g2.phi = mp.fit(gq.s, gq.p, gq.xi).atom.phi;
      pa_msg alt = msg;
      alt.f[PA_T_GABOR1D_PHI] = gabor1d_fields(g2, N).f[PA_T_GABOR1D_PHI];
      std::vector<int32_t> c2;
      fit_amplitude(msg, PA_T_GABOR1D_A, rhu, eval, c);
      fit_amplitude(alt, PA_T_GABOR1D_A, rhu, eval, c2);
      if (sse_hu(rhu, c2) < sse_hu(rhu, c)) {
        msg = alt;
        c.swap(c2);
      }
    }
    if (msg.f[PA_T_GABOR1D_A] == 0) break;  // nothing left that a frame can express here
    d.resize(static_cast<size_t>(sp.len));
    for (int i = 0, n = ((sp.n0 % N) + N) % N; i < sp.len; ++i, n = (n + 1) % N) {
      d[static_cast<size_t>(i)] = c[static_cast<size_t>(i)] / double(PA_HU_PER_STROKE);
      const double old = mp.residual()(n);
      eq.change(old, old - d[static_cast<size_t>(i)]);
    }
    mp.subtract(sp.n0, d.data(), sp.len);
    q.push_range(msg, sp.n0, c, eq.f2 > 0 ? mp.residual().norm() / std::sqrt(eq.f2) : 0.0);
  }
  p.displayed_hu = q.pred.acc();
  align_curves(p);
  return p;
}

}  // namespace detail
}  // namespace pinarray::planners
