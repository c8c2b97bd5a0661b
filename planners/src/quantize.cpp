// Field encodings of the term frames and the exact amplitude choice against pa_eval.
#include "pinarray/planners/quantize.hpp"

#include <algorithm>  // std::clamp
#include <cmath>      // std::lround, std::sqrt, std::log2
#include <cstring>    // std::memset
#include <stdexcept>  // std::logic_error
#include <string>     // std::to_string

#include "pinarray/term_eval.h"  // pa_amp_scale, PA_AMP_UNIT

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

void fit_amplitude(pa_msg& m, int amp_field, const std::vector<double>& residual_hu,
                   const EvalFn& eval, std::vector<int32_t>& contrib) {
  // The contribution is linear in the amplitude up to the modules' rounding: a least-squares
  // start from the unit-stroke basis, then the exact search over neighbouring raw values. Every
  // kind but the wave ends in the modules' rounding of A times a value independent of A, so the
  // term is evaluated once, at A = PA_AMP_UNIT, and each amplitude tried is that scaled
  // (pa_amp_scale: the modules' value, tested), not evaluated again at every module (the
  // evaluations were most of a quantized mp2d plan).
  const bool scalable = m.kind != PA_K_T_WAVE;
  thread_local std::vector<int32_t> unit, b, c;
  if (scalable) {
    m.f[amp_field] = PA_AMP_UNIT;
    eval(m, unit);
  }
  auto value = [&](int32_t a, std::vector<int32_t>& out) {
    if (!scalable) {
      m.f[amp_field] = a;
      eval(m, out);
      return;
    }
    out.resize(unit.size());
    for (size_t i = 0; i < unit.size(); ++i)
      out[i] = pa_amp_scale(static_cast<int16_t>(a), unit[i]);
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
    return;
  }
  int32_t a =
      static_cast<int32_t>(std::clamp(std::round(kAmpPerStroke * rb / bb), -32768.0, 32767.0));
  value(a, contrib);
  double best = sse(residual_hu, contrib);
  for (int dir : {-1, 1}) {
    for (int step = 1; step <= 8; ++step) {
      const int32_t cand = a + dir * step;
      if (cand < -32768 || cand > 32767) break;
      value(cand, c);
      const double e = sse(residual_hu, c);
      if (e < best) {
        best = e;
        contrib = c;
        a = cand;
        step = 0;  // keep walking from the new best
      } else {
        break;
      }
    }
  }
  m.f[amp_field] = a;
}

}  // namespace pinarray::planners
