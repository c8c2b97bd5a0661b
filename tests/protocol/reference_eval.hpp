// Float64 evaluation of the paper's equations for a decoded term: the reference of the tests.
#pragma once

#include <cmath>  // std::cos, std::exp, std::sqrt

#include "pinarray/protocol.h"  // pa_msg, PA_T_* field indices

namespace pinarray::test {

constexpr double kPi = 3.14159265358979323846;

// Contribution in hu (2^-16 stroke) at module (x, y) of a cols x rows array.
inline double reference_eval(const pa_msg& t, int x, int y, int cols, int rows) {
  const double n = static_cast<double>(y) * cols + x;
  const double N = static_cast<double>(rows) * cols;
  switch (t.kind) {
    case PA_K_T_DCT1D: {  // eq. 1: a_0 + 2 sum a_t cos(pi t (2n+1) / 2N)
      const double a = 4.0 * t.f[PA_T_DCT1D_A];
      const double k = t.f[PA_T_DCT1D_T];
      return (k == 0 ? 1.0 : 2.0) * a * std::cos(kPi * k * (2 * n + 1) / (2 * N));
    }
    case PA_K_T_DCT2D: {
      const double a = 4.0 * t.f[PA_T_DCT2D_A];
      const double u = t.f[PA_T_DCT2D_U], v = t.f[PA_T_DCT2D_V];
      return (u == 0 ? 1.0 : 2.0) * (v == 0 ? 1.0 : 2.0) * a *
             std::cos(kPi * u * (2 * x + 1) / (2.0 * cols)) *
             std::cos(kPi * v * (2 * y + 1) / (2.0 * rows));
    }
    case PA_K_T_GABOR1D: {  // eq. 3 with the periodic Gaussian g_s summed over images
      const double a = 4.0 * t.f[PA_T_GABOR1D_A];
      const int w = t.f[PA_T_GABOR1D_W];
      const double p = t.f[PA_T_GABOR1D_P] / 65536.0 * N;
      const double kturn = t.f[PA_T_GABOR1D_K] / 8192.0;  // turns per module
      const double phi = t.f[PA_T_GABOR1D_PHI] / 256.0;
      double g = 1.0;
      if (w != 0) {
        const double M = (256 + (w & 255)) * std::ldexp(1.0, (w >> 8) - 6);
        const double s = std::sqrt(kPi) * N / M;
        g = 0.0;
        for (int j = -3; j <= 3; ++j) {
          const double d = (n - p - j * N) / s;
          g += std::exp(-kPi * d * d);
        }
      }
      return a * g * std::cos(2 * kPi * (kturn * n + phi));
    }
    case PA_K_T_GABOR2D: {
      const double a = 4.0 * t.f[PA_T_GABOR2D_A];
      const int w = t.f[PA_T_GABOR2D_W];
      const double px = t.f[PA_T_GABOR2D_PX] / 2.0, py = t.f[PA_T_GABOR2D_PY] / 2.0;
      double g = 1.0;
      if (w != 0) {
        const double M = (32 + (w & 31)) * std::ldexp(1.0, (w >> 5) + 4);
        const double s = 65536.0 * std::sqrt(kPi) / (2 * M);
        const double dx = (x - px) / s, dy = (y - py) / s;
        g = std::exp(-kPi * (dx * dx + dy * dy));
      }
      const double turns = (t.f[PA_T_GABOR2D_KX] * x + t.f[PA_T_GABOR2D_KY] * y) / 256.0 +
                           t.f[PA_T_GABOR2D_PHI] / 128.0;
      return a * g * std::cos(2 * kPi * turns);
    }
    case PA_K_T_RBF: {  // eq. 4
      const double a = 4.0 * t.f[PA_T_RBF_A];
      const int w = t.f[PA_T_RBF_W];
      if (w == 0) return a;
      const double sigma = 16384.0 / w;
      const double dx = x - t.f[PA_T_RBF_DX] / 64.0, dy = y - t.f[PA_T_RBF_DY] / 64.0;
      return a * std::exp(-(dx * dx + dy * dy) / (sigma * sigma));
    }
    case PA_K_T_WAVE: {  // eq. 6 rewritten: a cos(k n - pi/2) + b cos(k n)
      const double k =
          2 * kPi * static_cast<double>(static_cast<uint32_t>(t.f[PA_T_WAVE_K])) / 4294967296.0;
      return 4.0 * t.f[PA_T_WAVE_A] * std::cos(k * n - kPi / 2) +
             4.0 * t.f[PA_T_WAVE_B] * std::cos(k * n);
    }
    default:
      return 0.0;
  }
}

}  // namespace pinarray::test
