// Field encodings of the term frames and the exact amplitude choice against pa_eval.
#include "pinarray/planners/quantize.hpp"

#include <algorithm>  // std::clamp
#include <cmath>      // std::floor, std::lround, std::sqrt, std::log2
#include <cstring>    // std::memcpy, std::memset
#include <stdexcept>  // std::logic_error
#include <string>     // std::to_string

#include "pinarray/term_eval.h"  // pa_amp_scale, PA_AMP_UNIT

#include "simd.hpp"  // PA_CLONES

namespace pinarray::planners {

pa_msg make_msg(uint8_t kind) {
  pa_msg m;
  std::memset(&m, 0, sizeof m);
  m.kind = kind;
  return m;
}

int32_t amp_raw(double strokes) {
  const double r = std::round(strokes * kAmpPerStroke);
  return static_cast<int32_t>(std::clamp(r, -32768.0, 32767.0));
}

// M = mant * 2^e with mant in [mlo, 2 mlo) and e in [emin, emax]: the code of the nearest M.
static int32_t float_code(double M, int mlo, int emin, int emax, int bits_mant) {
  int e = static_cast<int>(std::floor(std::log2(M / mlo)));
  e = std::clamp(e, emin, emax);
  long mant = std::lround(M / std::ldexp(1.0, e));
  if (mant >= 2 * mlo && e < emax) {
    ++e;
    mant = std::lround(M / std::ldexp(1.0, e));
  }
  mant = std::clamp(mant, static_cast<long>(mlo), static_cast<long>(2 * mlo - 1));
  int32_t code = ((e - emin) << bits_mant) | static_cast<int32_t>(mant - mlo);
  return code == 0 ? 1 : code;  // 0 means "no envelope"
}

int32_t gabor1d_w(double s, int N) {
  if (!(s < kInf)) return 0;
  const double M = std::sqrt(kPi) * N / s;
  return float_code(M, 256, -6, 9, 8);
}

double gabor1d_scale(int32_t w, int N) {
  if (w == 0) return kInf;
  const double M = (256 + (w & 255)) * std::ldexp(1.0, (w >> 8) - 6);
  return std::sqrt(kPi) * N / M;
}

int32_t gabor2d_w(double s) {
  if (!(s < kInf)) return 0;
  const double M = 65536.0 * std::sqrt(kPi) / (2.0 * s);
  return float_code(M, 32, 4, 11, 5);
}

double gabor2d_scale(int32_t w) {
  if (w == 0) return kInf;
  const double M = (32 + (w & 31)) * std::ldexp(1.0, (w >> 5) + 4);
  return 65536.0 * std::sqrt(kPi) / (2.0 * M);
}

int32_t rbf_w(double sigma) {
  if (!(sigma < kInf)) return 0;
  return static_cast<int32_t>(std::clamp(std::lround(16384.0 / sigma), 1L, 65535L));
}

double rbf_sigma(int32_t w) {
  return w == 0 ? kInf : 16384.0 / w;
}

void check_frame(const pa_msg& m) {
  pa_frame fr;
  uint8_t clamped = 0;
  const int st = pa_encode(&m, &fr, &clamped);
  if (st != PA_OK)
    throw std::logic_error(std::string("planned ") + pa_kind_name(m.kind) +
                           " frame does not encode exactly: " + pa_status_name(st) +
                           " (clamped mask " + std::to_string(clamped) + ")");
  pa_msg back;
  const int ds = pa_decode(&fr, &back);
  bool same =
      ds == PA_OK && back.kind == m.kind && (!pa_kind_is_term(m.kind) || back.replace == m.replace);
  if (m.kind == PA_K_SETPOINT) same = same && back.node == m.node;
  for (int i = 0; same && i < pa_kind_nfields(m.kind); ++i) same = back.f[i] == m.f[i];
  if (!same)
    throw std::logic_error(std::string("planned ") + pa_kind_name(m.kind) +
                           " frame does not decode to itself (" + pa_status_name(ds) + ")");
}

static double sse(const std::vector<double>& r, const std::vector<int32_t>& c) {
  double s = 0.0;
  for (size_t i = 0; i < r.size(); ++i) {
    const double d = r[i] - c[i];
    s += d * d;
  }
  return s;
}

// The least-squares amplitude (raw) from sum r b and sum b^2 of the unit-stroke basis b.
static int32_t amp_start(double rb, double bb) {
  return static_cast<int32_t>(std::clamp(std::round(kAmpPerStroke * rb / bb), -32768.0, 32767.0));
}

// The exact search over neighbouring raw values: from a (error best), one step at a time in
// each direction while err(candidate) is lower. Returns the amplitude, best its error.
template <class Err>
static int32_t walk_amplitude(int32_t a, double& best, Err err) {
  for (int dir : {-1, 1}) {
    for (int step = 1; step <= 8; ++step) {
      const int32_t cand = a + dir * step;
      if (cand < -32768 || cand > 32767) break;
      const double e = err(cand);
      if (!(e < best)) break;
      best = e;
      a = cand;
      step = 0;  // keep walking from the new best
    }
  }
  return a;
}

// The wave's value is not a rounding of A times something independent of A: every amplitude
// tried is evaluated.
static double fit_amplitude_eval(pa_msg& m, int amp_field, const std::vector<double>& residual_hu,
                                 const EvalFn& eval, std::vector<int32_t>& contrib) {
  thread_local std::vector<int32_t> b, c;
  auto value = [&](int32_t a, std::vector<int32_t>& out) {
    m.f[amp_field] = a;
    eval(m, out);
  };
  value(kAmpPerStroke, b);
  double rb = 0.0, bb = 0.0;
  for (size_t i = 0; i < b.size(); ++i) {
    rb += residual_hu[i] * b[i];
    bb += double(b[i]) * b[i];
  }
  if (bb == 0.0) {
    m.f[amp_field] = 0;
    contrib.assign(b.size(), 0);
    return sse(residual_hu, contrib);
  }
  const int32_t a0 = amp_start(rb, bb);
  value(a0, contrib);
  double best = sse(residual_hu, contrib);
  const int32_t a = walk_amplitude(a0, best, [&](int32_t cand) {
    value(cand, c);
    return sse(residual_hu, c);
  });
  value(a, contrib);  // leaves m.f[amp_field] = a
  return best;
}

namespace {

typedef double v4d __attribute__((vector_size(32)));
__attribute__((always_inline)) inline v4d ld4(const double* p) {
  v4d v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// The modules' value at amplitude a from the unit value u (pa_amp_scale's floor((a u + 2^12) /
// 2^13)) in double, four lanes at a time: a u is exact (|a u| < 2^36), the division by 2^13 is
// exact, and the floor is the round to nearest of adding and removing 1.5 * 2^52 (exact for
// |x| < 2^51; GCC does not fold it without -ffast-math), minus one where that rounded up.
// Only the choice of A uses it; the contribution kept is pa_amp_scale's.
__attribute__((always_inline)) inline v4d scaled4(v4d a, v4d u) {
  const double M = 6755399441055744.0;  // 1.5 * 2^52
  const v4d x = (a * u + 4096.0) * (1.0 / 8192.0);
  const v4d rn = (x + M) - M;
  return rn > x ? rn - 1.0 : rn;
}

// Sums for amplitude a over n modules: sum (r - v)^2, and (for the least-squares start)
// sum r v and sum v^2, v the scaled unit values u. Four lanes, then the lanes in order: the
// same sums on every machine.
struct AmpSums {
  double sse = 0, rv = 0, vv = 0;
};
PA_CLONES("default", "avx2")
AmpSums amp_sums(double a, const double* u, const double* r, size_t n) {
  v4d e4 = {0, 0, 0, 0}, rv4 = e4, vv4 = e4;
  const v4d a4 = a + v4d{};
  size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const v4d v = scaled4(a4, ld4(u + i)), ri = ld4(r + i), d = ri - v;
    e4 += d * d;
    rv4 += ri * v;
    vv4 += v * v;
  }
  AmpSums s;
  for (int l = 0; l < 4; ++l) {
    s.sse += e4[l];
    s.rv += rv4[l];
    s.vv += vv4[l];
  }
  for (; i < n; ++i) {
    const double v = std::floor((a * u[i] + 4096.0) * (1.0 / 8192.0)), d = r[i] - v;
    s.sse += d * d;
    s.rv += r[i] * v;
    s.vv += v * v;
  }
  return s;
}

}  // namespace

double fit_amplitude(pa_msg& m, int amp_field, const std::vector<double>& residual_hu,
                     const EvalFn& eval, std::vector<int32_t>& contrib) {
  if (m.kind == PA_K_T_WAVE) return fit_amplitude_eval(m, amp_field, residual_hu, eval, contrib);
  // The contribution is linear in the amplitude up to the modules' rounding: a least-squares
  // start from the unit-stroke basis, then the exact search over neighbouring raw values. Every
  // kind but the wave ends in the modules' rounding of A times a value independent of A, so the
  // term is evaluated once, at A = PA_AMP_UNIT, and each amplitude tried is that scaled (the
  // evaluations were most of a quantized mp2d plan), its error summed without storing it.
  thread_local std::vector<int32_t> unit;
  thread_local std::vector<double> u;
  m.f[amp_field] = PA_AMP_UNIT;
  eval(m, unit);
  const size_t n = unit.size();
  u.resize(n);
  for (size_t i = 0; i < n; ++i) u[i] = unit[i];
  const double* r = residual_hu.data();
  const AmpSums b = amp_sums(kAmpPerStroke, u.data(), r, n);
  if (b.vv == 0.0) {  // zero at every module: amplitude 0 is all there is
    m.f[amp_field] = 0;
    contrib.assign(n, 0);
    return b.sse;
  }
  double best = amp_sums(amp_start(b.rv, b.vv), u.data(), r, n).sse;
  const int32_t a = walk_amplitude(amp_start(b.rv, b.vv), best, [&](int32_t cand) {
    return amp_sums(cand, u.data(), r, n).sse;
  });
  m.f[amp_field] = a;
  contrib.resize(n);
  for (size_t i = 0; i < n; ++i) contrib[i] = pa_amp_scale(static_cast<int16_t>(a), unit[i]);
  return best;
}

}  // namespace pinarray::planners
