// Error bound of the fixed-point term evaluation against the float64 paper equations.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <algorithm>  // std::max
#include <cmath>      // std::fabs
#include <cstdio>     // std::printf
#include <random>     // std::mt19937_64, std::uniform_int_distribution
#include <utility>    // std::pair
#include <vector>     // std::vector

#include "pinarray/term_eval.h"  // pa_eval, pa_eval_gabor2d_rect, pa_term_data, pa_geom_init, pa_amp_scale, pa_*_q15
#include "reference_eval.hpp"  // reference_eval
#include "random_term.hpp"     // testing_pa::random_term

namespace {

using pinarray::test::reference_eval;

// One table lookup (cos or Gaussian, interpolated) is within 2 LSB of Q15.
constexpr double kLookup = 2.0 / 32768.0;
constexpr double kPhaseLsb = 2 * pinarray::test::kPi / 8589934592.0;  // 2 pi 2^-33 per index

// The documented bound (docs/protocol.md, "Error bounds"), in hu, of one term at one module.
double bound(const pa_msg& t) {
  switch (t.kind) {
    case PA_K_T_DCT1D: {
      const double w = t.f[PA_T_DCT1D_T] ? 2.0 : 1.0;
      return w * 4.0 * std::fabs(t.f[PA_T_DCT1D_A]) * (kLookup + t.f[PA_T_DCT1D_T] * kPhaseLsb) +
             1.0;
    }
    case PA_K_T_DCT2D: {
      const double w = (t.f[PA_T_DCT2D_U] ? 2.0 : 1.0) * (t.f[PA_T_DCT2D_V] ? 2.0 : 1.0);
      const double ph = (t.f[PA_T_DCT2D_U] + t.f[PA_T_DCT2D_V]) * kPhaseLsb;
      return w * (4.0 * std::fabs(t.f[PA_T_DCT2D_A]) * (2 * kLookup + ph) + 1.0) + 1.0;
    }
    case PA_K_T_GABOR1D:
      return 4.0 * std::fabs(t.f[PA_T_GABOR1D_A]) * 2 * kLookup + 2.0;
    case PA_K_T_GABOR2D:
      return 4.0 * std::fabs(t.f[PA_T_GABOR2D_A]) * 2 * kLookup + 2.0;
    case PA_K_T_RBF:
      return 4.0 * std::fabs(t.f[PA_T_RBF_A]) * 2 * kLookup + 1.0;
    case PA_K_T_WAVE:
      return 4.0 * (std::fabs(t.f[PA_T_WAVE_A]) + std::fabs(t.f[PA_T_WAVE_B])) * kLookup + 1.0;
    default:
      return 0.0;
  }
}

using testing_pa::random_term;

struct Size {
  int cols, rows, terms;
};

class TermEvalBound : public ::testing::TestWithParam<uint8_t> {};

TEST_P(TermEvalBound, HoldsAtEverySizeAndModule) {
  const uint8_t kind = GetParam();
  std::mt19937_64 rng(0x5eed0000u + kind);
  const std::vector<Size> sizes = {{4, 4, 4000}, {16, 16, 400}, {64, 64, 40},  {256, 256, 6},
                                   {5, 3, 4000}, {9, 7, 2000},  {37, 100, 30}, {256, 255, 6}};
  double worst_ratio = 0.0, worst_rel = 0.0;
  long long evaluations = 0;
  for (const Size& sz : sizes) {
    std::vector<pa_geom> geo(static_cast<size_t>(sz.cols) * sz.rows);
    for (int y = 0; y < sz.rows; ++y)
      for (int x = 0; x < sz.cols; ++x)
        ASSERT_EQ(0, pa_geom_init(&geo[static_cast<size_t>(y) * sz.cols + x],
                                  static_cast<uint8_t>(x), static_cast<uint8_t>(y),
                                  static_cast<uint16_t>(sz.cols), static_cast<uint16_t>(sz.rows)));
    for (int k = 0; k < sz.terms; ++k) {
      pa_msg t = random_term(kind, rng);
      if (kind == PA_K_T_DCT1D && k % 2 == 0) {  // half of them in the meaningful 0..N-1
        t.f[PA_T_DCT1D_T] =
            static_cast<int32_t>(rng() % (static_cast<uint64_t>(sz.cols) * sz.rows));
      }
      const double b = bound(t);
      const double amp = b;  // for the relative figure below
      for (int y = 0; y < sz.rows; ++y) {
        for (int x = 0; x < sz.cols; ++x) {
          const double ref = reference_eval(t, x, y, sz.cols, sz.rows);
          const double got = pa_eval(&geo[static_cast<size_t>(y) * sz.cols + x], &t);
          const double err = std::fabs(got - ref);
          ++evaluations;
          worst_ratio = std::max(worst_ratio, err / b);
          worst_rel = std::max(worst_rel, err / amp);
          if (err > b) {
            ADD_FAILURE() << pa_kind_name(kind) << " at (" << x << "," << y << ") of " << sz.cols
                          << "x" << sz.rows << ": got " << got << " ref " << ref << " err " << err
                          << " > bound " << b << " fields " << t.f[0] << " " << t.f[1] << " "
                          << t.f[2] << " " << t.f[3] << " " << t.f[4] << " " << t.f[5] << " "
                          << t.f[6];
            return;
          }
        }
      }
    }
  }
  std::printf("%-10s %lld evaluations, worst error / bound = %.3f\n", pa_kind_name(kind),
              evaluations, worst_ratio);
}

INSTANTIATE_TEST_SUITE_P(AllForms, TermEvalBound,
                         ::testing::Values(PA_K_T_DCT1D, PA_K_T_DCT2D, PA_K_T_GABOR1D,
                                           PA_K_T_GABOR2D, PA_K_T_RBF, PA_K_T_WAVE),
                         [](const ::testing::TestParamInfo<uint8_t>& i) {
                           return std::string(pa_kind_name(i.param));
                         });

TEST(TermEvalPrimitives, CosineAndGaussianTablesWithinTwoLsb) {
  double worst_cos = 0, worst_gauss = 0;
  for (uint64_t p = 0; p < (1ull << 32); p += 65537) {
    const double ref =
        32768.0 * std::cos(2 * pinarray::test::kPi * static_cast<double>(p) / 4294967296.0);
    worst_cos = std::max(worst_cos, std::fabs(pa_cos_q15(static_cast<uint32_t>(p)) - ref));
  }
  for (uint32_t x = 0; x < (5u << 16); x += 7) {
    const double xv = x / 65536.0;
    const double ref = 32768.0 * std::exp(-xv * xv);
    worst_gauss = std::max(worst_gauss, std::fabs(pa_gauss_q15(x) - ref));
  }
  std::printf("cos worst %.3f LSB, gauss worst %.3f LSB\n", worst_cos, worst_gauss);
  EXPECT_LE(worst_cos, 2.0);
  EXPECT_LE(worst_gauss, 2.0);
}

TEST(TermEvalGeometry, RejectsModulesOutsideTheArray) {
  pa_geom g;
  EXPECT_EQ(-1, pa_geom_init(&g, 4, 0, 4, 4));
  EXPECT_EQ(-1, pa_geom_init(&g, 0, 0, 0, 4));
  EXPECT_EQ(-1, pa_geom_init(&g, 0, 0, 257, 1));
  EXPECT_EQ(0, pa_geom_init(&g, 255, 255, 256, 256));
  EXPECT_EQ(65535u, g.n);
  EXPECT_EQ(65536u, g.n_total);
}

// The planners evaluate a term once at A = PA_AMP_UNIT and scale that for every amplitude they
// try (pa_amp_scale): it must be what the modules compute at that amplitude, every kind but the
// wave, at every module, for every amplitude edge and random ones.
TEST(TermEvalAmplitude, ScalingTheUnitValueIsTheModulesValueAtEveryAmplitude) {
  std::mt19937_64 rng(11);
  const std::pair<uint8_t, int> kinds[] = {{PA_K_T_DCT1D, PA_T_DCT1D_A},
                                           {PA_K_T_DCT2D, PA_T_DCT2D_A},
                                           {PA_K_T_GABOR1D, PA_T_GABOR1D_A},
                                           {PA_K_T_GABOR2D, PA_T_GABOR2D_A},
                                           {PA_K_T_RBF, PA_T_RBF_A}};
  const struct { int cols, rows; } sizes[] = {{4, 4}, {16, 16}, {7, 9}, {64, 64}};
  std::uniform_int_distribution<int> amp(-32768, 32767);
  long checked = 0, nonzero = 0;
  for (const auto& k : kinds)
    for (const auto& sz : sizes)
      for (int t = 0; t < 60; ++t) {
        pa_msg m = random_term(k.first, rng);
        std::vector<int16_t> as = {-32768, -32767, -1, 0, 1, 8191, 8192, 16384, 32767};
        for (int i = 0; i < 12; ++i) as.push_back(static_cast<int16_t>(amp(rng)));
        std::uniform_int_distribution<int> ux(0, sz.cols - 1), uy(0, sz.rows - 1);
        for (int j = 0; j < 24; ++j) {
          pa_geom g;
          ASSERT_EQ(0,
                    pa_geom_init(&g, static_cast<uint8_t>(ux(rng)), static_cast<uint8_t>(uy(rng)),
                                 static_cast<uint16_t>(sz.cols), static_cast<uint16_t>(sz.rows)));
          m.f[k.second] = PA_AMP_UNIT;
          const int32_t r = pa_eval(&g, &m);
          for (int16_t a : as) {
            m.f[k.second] = a;
            const int32_t want = pa_eval(&g, &m);
            ASSERT_EQ(want, pa_amp_scale(a, r)) << pa_kind_name(m.kind) << " A=" << a << " r=" << r;
            ++checked;
            nonzero += want != 0;
          }
        }
      }
  EXPECT_GT(nonzero, checked / 4);  // the terms were not all zero where evaluated
}

TEST(TermEvalKinds, NonTermsContributeNothing) {
  pa_geom g;
  ASSERT_EQ(0, pa_geom_init(&g, 1, 2, 4, 4));
  pa_msg m{};
  m.kind = PA_K_SETPOINT;
  m.f[0] = 1000;
  EXPECT_EQ(0, pa_eval(&g, &m));
}

}  // namespace

// The planners evaluate a Gabor2D frame over a rectangle with its envelope factors per row and
// per column (pa_eval_gabor2d_rect): it must be pa_eval at every module of the rectangle, for
// random frames (random envelopes, flat ones, centres outside the array), sizes and rectangles.
TEST(TermEvalRect, Gabor2DOverARectangleIsPaEvalAtEveryModule) {
  std::mt19937_64 rng(12);
  const struct { int cols, rows; } sizes[] = {{1, 1}, {4, 4}, {7, 9}, {64, 64}, {256, 3}};
  long checked = 0, nonzero = 0;
  for (const auto& sz : sizes) {
    std::vector<pa_geom> geom(static_cast<size_t>(sz.cols * sz.rows));
    for (int y = 0; y < sz.rows; ++y)
      for (int x = 0; x < sz.cols; ++x)
        ASSERT_EQ(0, pa_geom_init(&geom[static_cast<size_t>(y * sz.cols + x)],
                                  static_cast<uint8_t>(x), static_cast<uint8_t>(y),
                                  static_cast<uint16_t>(sz.cols), static_cast<uint16_t>(sz.rows)));
    for (int t = 0; t < 200; ++t) {
      pa_msg m = random_term(PA_K_T_GABOR2D, rng);
      if (t % 10 == 0) m.f[PA_T_GABOR2D_W] = 0;  // no envelope
      std::uniform_int_distribution<int> ux(0, sz.cols - 1), uy(0, sz.rows - 1);
      const int x0 = ux(rng), y0 = uy(rng);
      const int w = std::uniform_int_distribution<int>(1, sz.cols - x0)(rng);
      const int h = std::uniform_int_distribution<int>(1, sz.rows - y0)(rng);
      uint8_t d[8];
      ASSERT_EQ(PA_K_T_GABOR2D - PA_K_T_DCT1D + 1, pa_term_data(&m, d));
      std::vector<int32_t> out(static_cast<size_t>(w * h), 12345);
      pa_eval_gabor2d_rect(d, geom.data(), static_cast<uint16_t>(x0), static_cast<uint16_t>(y0),
                           static_cast<uint16_t>(w), static_cast<uint16_t>(h), out.data());
      for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i) {
          const int32_t want = pa_eval(&geom[static_cast<size_t>((y0 + j) * sz.cols + x0 + i)], &m);
          ASSERT_EQ(want, out[static_cast<size_t>(j * w + i)])
              << sz.cols << "x" << sz.rows << " module (" << x0 + i << ", " << y0 + j << ")";
          ++checked;
          nonzero += want != 0;
        }
    }
  }
  EXPECT_GT(nonzero, checked / 10);  // the frames were not all zero where evaluated
}
