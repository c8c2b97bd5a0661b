// Float64 atom models matching the modules' term evaluation, and their frame field encodings.
#include "pinarray/planners/gabor.hpp"

#include <algorithm>  // std::clamp, std::min
#include <cmath>      // std::exp, std::floor, std::atan2, std::cos, std::sin
#include <complex>    // std::complex
#include <vector>     // std::vector

#include "pinarray/planners/quantize.hpp"  // make_msg, gabor1d_w

namespace pinarray::planners {

static double wrap01(double t) {
  return t - std::floor(t);
}

double gauss_pi(double d, double s) {
  if (!(s < kInf)) return 1.0;
  const double x = 1.7724538509055159 * std::abs(d) / s;
  return x >= 4.0 ? 0.0 : std::exp(-x * x);
}

double gabor1d_env(double s, double p, int n, int N) {
  if (!(s < kInf)) return 1.0;
  double d = std::abs(n - p);
  d = std::fmod(d, static_cast<double>(N));
  if (d > 0.5 * N) d = N - d;
  return std::min(1.0, gauss_pi(d, s) + gauss_pi(N - d, s));
}

Span gabor1d_span(double s, double p, int N) {
  if (!(s < kInf)) return {0, N};
  const double R = gauss_pi_radius(s);
  const int n0 = static_cast<int>(std::floor(p - R)) - 1;
  const int len = static_cast<int>(std::ceil(p + R)) + 2 - n0;
  if (len >= N) return {0, N};
  return {((n0 % N) + N) % N, len};
}

void gabor1d_eval(const Gabor1D& g, int N, const Span& sp, std::vector<double>& out) {
  out.resize(static_cast<size_t>(sp.len));
  int n = sp.n0;
  for (int i = 0; i < sp.len; ++i) {
    out[static_cast<size_t>(i)] =
        g.a * gabor1d_env(g.s, g.p, n, N) * std::cos(2 * kPi * (g.xi * n + g.phi));
    if (++n == N) n = 0;
  }
}

pa_msg gabor1d_fields(const Gabor1D& g, int N) {
  pa_msg m = make_msg(PA_K_T_GABOR1D);
  double xi = wrap01(g.xi), phi = g.phi;
  if (xi > 0.5) {  // cos(2 pi ((1 - xi) n - phi)) is the same atom on integer n
    xi = 1.0 - xi;
    phi = -phi;
  }
  m.f[PA_T_GABOR1D_K] = static_cast<int32_t>(std::clamp(std::lround(xi * 8192.0), 0L, 4095L));
  m.f[PA_T_GABOR1D_P] = static_cast<int32_t>(std::lround(wrap01(g.p / N) * 65536.0) & 0xFFFF);
  m.f[PA_T_GABOR1D_W] = gabor1d_w(g.s, N);
  m.f[PA_T_GABOR1D_PHI] = static_cast<int32_t>(std::lround(wrap01(phi) * 256.0) & 0xFF);
  return m;
}

Gabor1D gabor1d_decoded(const pa_msg& m, int N) {
  Gabor1D g;
  g.a = m.f[PA_T_GABOR1D_A] / double(kAmpPerStroke);
  g.p = m.f[PA_T_GABOR1D_P] / 65536.0 * N;
  g.xi = m.f[PA_T_GABOR1D_K] / 8192.0;
  g.s = gabor1d_scale(m.f[PA_T_GABOR1D_W], N);
  g.phi = m.f[PA_T_GABOR1D_PHI] / 256.0;
  return g;
}

Rect gabor2d_rect(double s, double px, double py, int rows, int cols) {
  if (!(s < kInf)) return {0, 0, cols, rows};
  const double R = gauss_pi_radius(s);
  const int x0 = std::max(0, static_cast<int>(std::floor(px - R))),
            x1 = std::min(cols, static_cast<int>(std::ceil(px + R)) + 1);
  const int y0 = std::max(0, static_cast<int>(std::floor(py - R))),
            y1 = std::min(rows, static_cast<int>(std::ceil(py + R)) + 1);
  return {x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0)};
}

void gabor2d_eval(const Gabor2D& g, const Rect& r, std::vector<double>& out) {
  // Separable: a G(x - px) G(y - py) cos(2 pi (kx x + ky y + phi)) = Re(cx_x cy_y) with
  // cx = G(x - px) e^{2 pi i kx x} and cy = a G(y - py) e^{2 pi i (ky y + phi)}: an exp and a
  // sincos per row and column, not a cos per module (a tenth of a pursuit term at 64x64).
  out.resize(static_cast<size_t>(r.w * r.h));
  thread_local std::vector<std::complex<double>> cx;
  cx.resize(static_cast<size_t>(r.w));
  for (int i = 0; i < r.w; ++i) {
    const int x = r.x0 + i;
    const double gx = gauss_pi(x - g.px, g.s), th = 2 * kPi * g.kx * x;
    cx[static_cast<size_t>(i)] = {gx * std::cos(th), gx * std::sin(th)};
  }
  for (int j = 0; j < r.h; ++j) {
    const int y = r.y0 + j;
    const double gy = g.a * gauss_pi(y - g.py, g.s), th = 2 * kPi * (g.ky * y + g.phi);
    const std::complex<double> cy{gy * std::cos(th), gy * std::sin(th)};  // a may be negative
    double* o = out.data() + static_cast<size_t>(j * r.w);
    for (int i = 0; i < r.w; ++i) {
      const std::complex<double> c = cx[static_cast<size_t>(i)];
      o[i] = c.real() * cy.real() - c.imag() * cy.imag();
    }
  }
}

pa_msg gabor2d_fields(const Gabor2D& g) {
  pa_msg m = make_msg(PA_K_T_GABOR2D);
  double kx = g.kx - std::round(g.kx), ky = g.ky - std::round(g.ky), phi = g.phi;
  if (kx < 0) {  // (kx, ky, phi) and (-kx, -ky, -phi) are the same atom
    kx = -kx;
    ky = -ky;
    phi = -phi;
  }
  ky = ky - std::floor(ky + 0.5);  // [-1/2, 1/2)
  m.f[PA_T_GABOR2D_KX] = static_cast<int32_t>(std::clamp(std::lround(kx * 256.0), 0L, 127L));
  long kyr = std::lround(ky * 256.0);
  if (kyr == 128) kyr = -128;
  m.f[PA_T_GABOR2D_KY] = static_cast<int32_t>(std::clamp(kyr, -128L, 127L));
  m.f[PA_T_GABOR2D_PX] = static_cast<int32_t>(std::clamp(std::lround(2.0 * g.px), 0L, 511L));
  m.f[PA_T_GABOR2D_PY] = static_cast<int32_t>(std::clamp(std::lround(2.0 * g.py), 0L, 511L));
  m.f[PA_T_GABOR2D_W] = gabor2d_w(g.s);
  m.f[PA_T_GABOR2D_PHI] = static_cast<int32_t>(std::lround(wrap01(phi) * 128.0) & 0x7F);
  return m;
}

Gabor2D gabor2d_decoded(const pa_msg& m) {
  Gabor2D g;
  g.a = m.f[PA_T_GABOR2D_A] / double(kAmpPerStroke);
  g.s = gabor2d_scale(m.f[PA_T_GABOR2D_W]);
  g.px = m.f[PA_T_GABOR2D_PX] / 2.0;
  g.py = m.f[PA_T_GABOR2D_PY] / 2.0;
  g.kx = m.f[PA_T_GABOR2D_KX] / 256.0;
  g.ky = m.f[PA_T_GABOR2D_KY] / 256.0;
  g.phi = m.f[PA_T_GABOR2D_PHI] / 128.0;
  return g;
}

double gauss_sigma(double d, double sigma) {
  if (!(sigma < kInf)) return 1.0;
  const double x = std::abs(d) / sigma;
  return x >= 4.0 ? 0.0 : std::exp(-x * x);
}

Rect rbf_rect(double sigma, double dx, double dy, int rows, int cols) {
  if (!(sigma < kInf)) return {0, 0, cols, rows};
  const double R = 4.0 * sigma;
  const int x0 = std::max(0, static_cast<int>(std::floor(dx - R))),
            x1 = std::min(cols, static_cast<int>(std::ceil(dx + R)) + 1);
  const int y0 = std::max(0, static_cast<int>(std::floor(dy - R))),
            y1 = std::min(rows, static_cast<int>(std::ceil(dy + R)) + 1);
  return {x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0)};
}

void rbf_eval(const Rbf& g, const Rect& r, std::vector<double>& out) {
  out.resize(static_cast<size_t>(r.w * r.h));
  for (int j = 0; j < r.h; ++j) {
    const double ey = gauss_sigma(r.y0 + j - g.dy, g.sigma);
    for (int i = 0; i < r.w; ++i)
      out[static_cast<size_t>(j * r.w + i)] = g.a * gauss_sigma(r.x0 + i - g.dx, g.sigma) * ey;
  }
}

pa_msg rbf_fields(const Rbf& g) {
  pa_msg m = make_msg(PA_K_T_RBF);
  m.f[PA_T_RBF_W] = rbf_w(g.sigma);
  m.f[PA_T_RBF_DX] = static_cast<int32_t>(std::clamp(std::lround(g.dx * 64.0), -32768L, 32767L));
  m.f[PA_T_RBF_DY] = static_cast<int32_t>(std::clamp(std::lround(g.dy * 64.0), -32768L, 32767L));
  return m;
}

Rbf rbf_decoded(const pa_msg& m) {
  Rbf g;
  g.a = m.f[PA_T_RBF_A] / double(kAmpPerStroke);
  g.sigma = rbf_sigma(m.f[PA_T_RBF_W]);
  g.dx = m.f[PA_T_RBF_DX] / 64.0;
  g.dy = m.f[PA_T_RBF_DY] / 64.0;
  return g;
}

PhaseLs solve_ls(double qu, double qv, double uu, double vv, double uv) {
  PhaseLs l;
  const double det = uu * vv - uv * uv;
  if (det > 1e-12 * (uu + vv) * (uu + vv)) {
    l.al = (vv * qu - uv * qv) / det;
    l.be = (uu * qv - uv * qu) / det;
  } else if (uu >= vv && uu > 0) {
    l.al = qu / uu;
  } else if (vv > 0) {
    l.be = qv / vv;
  }
  l.energy = l.al * qu + l.be * qv;
  return l;
}

PhaseFit phase_of(const PhaseLs& l) {
  PhaseFit f;
  f.energy = l.energy;
  f.a = std::hypot(l.al, l.be);
  f.phi = f.a > 0 ? wrap01(std::atan2(-l.be, l.al) / (2 * kPi)) : 0.0;
  return f;
}

PhaseFit solve_phase(double qu, double qv, double uu, double vv, double uv) {
  return phase_of(solve_ls(qu, qv, uu, vv, uv));
}

PhaseFit fit_phase(const double* r, const double* env, const double* theta, int len) {
  double qu = 0, qv = 0, uu = 0, vv = 0, uv = 0;
  for (int i = 0; i < len; ++i) {
    const double c = std::cos(2 * kPi * theta[i]), s = std::sin(2 * kPi * theta[i]);
    const double u = env[i] * c, v = env[i] * s;
    qu += r[i] * u;
    qv += r[i] * v;
    uu += u * u;
    vv += v * v;
    uv += u * v;
  }
  return solve_phase(qu, qv, uu, vv, uv);
}

}  // namespace pinarray::planners
