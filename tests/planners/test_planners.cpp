// Planner tests: the paper's Fig. 5 counts, exact frames, bit-exact prediction through the module
// core, atom models against pa_eval, codes, the wave stream, bad input and the LCM service.
#include <gtest/gtest.h>  // TEST, EXPECT_*
#include <time.h>         // clock_gettime, CLOCK_PROCESS_CPUTIME_ID

#include <cmath>   // std::abs
#include <cstdio>  // std::fopen
#include <random>  // std::mt19937
#include <string>  // std::string
#include <thread>  // std::thread
#include <tuple>   // std::tuple

#include <Eigen/QR>  // Eigen::ColPivHouseholderQR

#include "pinarray/module_core.h"          // pa_core, pa_core_handle
#include "pinarray/planners/dct.hpp"       // Dct
#include "pinarray/planners/gabor.hpp"     // gabor1d_decoded, fit_phase, ...
#include "pinarray/planners/mp.hpp"        // Mp1D
#include "pinarray/planners/plan_io.hpp"   // PlanService, to_lcm
#include "pinarray/planners/planner.hpp"   // plan, messages_to
#include "pinarray/planners/predict.hpp"   // Predictor
#include "pinarray/planners/quantize.hpp"  // codes, check_frame

namespace pp = pinarray::planners;

static pp::Shape shape(const std::string& name, int r, int c,
                       pp::Normalization n = pp::Normalization::Paper) {
  return pp::normalize(pp::named_heights(name, r, c, 7), r, c, n, name);
}

static const std::vector<std::string> kShapes = {"identity", "plane", "parabola",
                                                 "checkers", "peak",  "random"};

// --- The paper's Fig. 5(d) and the peak -----------------------------------------------------

TEST(Fig5, ParabolaSequentialElevenMessagesTo20Percent) {
  const auto p = pp::plan(shape("parabola", 4, 4), pp::Method::Sequential);
  EXPECT_EQ(pp::messages_to(p.errors, 0.2), 11);
  EXPECT_EQ(pp::messages_to(p.errors_quantized, 0.2), 11);
}

TEST(Fig5, ParabolaDct1dSevenMessagesTo20Percent) {
  const auto p = pp::plan(shape("parabola", 4, 4), pp::Method::Dct1d);
  EXPECT_EQ(pp::messages_to(p.errors, 0.2), 7);
  EXPECT_EQ(pp::messages_to(p.errors_quantized, 0.2), 7);
}

TEST(Fig5, ParabolaMpAtMostSixQuantizedMessagesTo20Percent) {
  const auto p = pp::plan(shape("parabola", 4, 4), pp::Method::Mp);
  const int k = pp::messages_to(p.errors_quantized, 0.2);
  EXPECT_GE(k, 1);
  EXPECT_LE(k, 6);
}

TEST(Fig5, PeakSequentialAndMpExactAfterOneMessage) {
  const auto s = shape("peak", 4, 4, pp::Normalization::Above);
  const auto seq = pp::plan(s, pp::Method::Sequential);
  ASSERT_EQ(seq.items.size(), 1u);
  EXPECT_EQ(seq.errors[1], 0.0);
  EXPECT_EQ(seq.errors_quantized[1], 0.0);  // a SETPOINT is exact to the hu
  const auto mp = pp::plan(s, pp::Method::Mp);
  EXPECT_LT(mp.errors[1], 1e-5);  // the envelope's tail at the neighbours, exp(-4 pi)-ish
  // Displayed: the fixed-point product of the peak is 1 hu off 32768 hu (2^-15 relative).
  EXPECT_LE(mp.errors_quantized[1], 2.0 / 32768);
}

TEST(Fig5, PaperNormalizationSpansTheStrokeAroundTheLevel) {
  const auto s = shape("parabola", 4, 4);
  EXPECT_DOUBLE_EQ(s.f.minCoeff(), -0.5);
  EXPECT_DOUBLE_EQ(s.f.maxCoeff(), 0.5);
  const auto a = shape("parabola", 4, 4, pp::Normalization::Above);
  EXPECT_DOUBLE_EQ(a.f.minCoeff(), 0.0);
  EXPECT_DOUBLE_EQ(a.f.maxCoeff(), 0.5);
}

// --- Every frame exact, every prediction bit for bit what module cores show ------------------

class AllMethods : public ::testing::TestWithParam<std::tuple<std::string, pp::Method>> {};

TEST_P(AllMethods, FramesExactAndModuleCoresShowThePrediction) {
  const auto [name, method] = GetParam();
  for (auto sz : {std::pair<int, int>{4, 4}, {5, 7}}) {
    const auto s = shape(name, sz.first, sz.second);
    pp::Options o;
    o.max_terms = method == pp::Method::Wave ? 40 : 0;
    const auto p = pp::plan(s, method, o);
    ASSERT_EQ(p.errors.size(), p.items.size() + 1);
    ASSERT_EQ(p.errors_quantized.size(), p.items.size() + 1);
    EXPECT_EQ(p.errors_quantized[0], 1.0);
    // One pa_core per module, configured like the daemon's embedded bus, fed the encoded frames.
    const int N = s.size();
    std::vector<pa_core> cores(static_cast<size_t>(N));
    for (int n = 0; n < N; ++n) {
      pa_core_init(&cores[static_cast<size_t>(n)], 1000u + n, static_cast<uint8_t>(n + 1));
      ASSERT_EQ(
          pa_core_set_geometry(&cores[static_cast<size_t>(n)], static_cast<uint8_t>(n % s.cols),
                               static_cast<uint8_t>(n / s.cols), static_cast<uint16_t>(s.cols),
                               static_cast<uint16_t>(s.rows)),
          0);
    }
    pp::Predictor pred(s.rows, s.cols);
    for (size_t k = 0; k < p.items.size(); ++k) {
      const pa_msg& m = p.items[k];
      EXPECT_NO_THROW(pp::check_frame(m)) << pa_kind_name(m.kind);
      pa_frame fr;
      uint8_t clamped = 0;
      ASSERT_EQ(pa_encode(&m, &fr, &clamped), PA_OK);
      for (auto& c : cores) pa_core_handle(&c, &fr);
      pred.apply(m);
      const Eigen::VectorXd& target = method == pp::Method::Wave ? p.frame_targets[k] : s.f;
      EXPECT_NEAR(pred.rel_error(target), p.errors_quantized[k + 1], 1e-9)
          << "after message " << k + 1;
    }
    for (int n = 0; n < N; ++n) {
      EXPECT_EQ(cores[static_cast<size_t>(n)].acc, p.displayed_hu[static_cast<size_t>(n)])
          << "module " << n;
      EXPECT_EQ(pred.acc()[static_cast<size_t>(n)], p.displayed_hu[static_cast<size_t>(n)]);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Planners, AllMethods,
    ::testing::Combine(::testing::ValuesIn(kShapes),
                       ::testing::Values(pp::Method::Sequential, pp::Method::Dct1d,
                                         pp::Method::Dct2d, pp::Method::Mp, pp::Method::Mp2d,
                                         pp::Method::Omp, pp::Method::Rbf, pp::Method::Wave)),
    [](const ::testing::TestParamInfo<AllMethods::ParamType>& pi) {
      return std::get<0>(pi.param) + "_" + pp::method_name(std::get<1>(pi.param));
    });

// Full plans converge: later terms correct earlier rounding, down to the fixed-point floor.
TEST(Quantized, FullPlansReachTheFixedPointFloor) {
  for (const auto& name : kShapes) {
    for (auto m : {pp::Method::Dct1d, pp::Method::Dct2d, pp::Method::Mp, pp::Method::Mp2d}) {
      pp::Options o;
      o.max_terms = 48;
      const auto p = pp::plan(shape(name, 4, 4), m, o);
      // 2e-3 of a +-0.5 stroke shape is ~ 4 hu rms per module: the evaluation's own rounding.
      EXPECT_LT(p.errors_quantized.back(), 2e-3) << name << " " << pp::method_name(m);
    }
  }
}

// The pursuit can move a slow cosine's frequency between two of the frame's steps, where it
// rounds to a constant that fits nothing; the quantized run must then send the matching step's
// atom and go on. Before, mp's and mp2d's plans of a plane at 36x36 .. 64x64 had no frame at all,
// and mp2d's 48x48 parabola stopped after 7 at 7 % error.
TEST(Quantized, GreedyPlansGoOnWhereThePursuitLeavesTheFramesGrid) {
  for (int side : {36, 48, 52}) {
    for (const std::string name : {"plane", "parabola"}) {
      for (auto m : {pp::Method::Mp, pp::Method::Mp2d}) {
        pp::Options o;
        o.max_terms = 40;
        const auto p = pp::plan(shape(name, side, side), m, o);
        EXPECT_EQ(40u, p.items.size()) << side << " " << name << " " << pp::method_name(m);
        EXPECT_LT(p.errors_quantized.back(), 0.1)
            << side << " " << name << " " << pp::method_name(m);
      }
    }
  }
}

// --- Float models of the atoms against the modules' evaluation -------------------------------

TEST(Models, FloatAtomsMatchPaEvalWithinAFewHu) {
  std::mt19937 g(3);
  for (auto sz : {std::pair<int, int>{4, 4}, {16, 16}, {7, 3}}) {
    pp::Predictor pr(sz.first, sz.second);
    const int N = sz.first * sz.second;
    const pp::Rect all{0, 0, sz.second, sz.first};
    double w1 = 0, w2 = 0, w3 = 0;
    std::vector<double> f;
    std::vector<int32_t> c;
    for (int it = 0; it < 3000; ++it) {
      pa_msg a = pp::make_msg(PA_K_T_GABOR1D);
      a.f[0] = static_cast<int32_t>(g() % 20000) - 10000;
      a.f[1] = static_cast<int32_t>(g() % 65536);
      a.f[2] = static_cast<int32_t>(g() % 4096);
      a.f[3] = static_cast<int32_t>(g() % 4096);
      a.f[4] = static_cast<int32_t>(g() % 256);
      pp::gabor1d_eval(pp::gabor1d_decoded(a, N), N, {0, N}, f);
      pr.eval_range(a, 0, N, c);
      for (int n = 0; n < N; ++n)
        w1 = std::max(w1, std::abs(f[static_cast<size_t>(n)] * 65536 - c[static_cast<size_t>(n)]));
      pa_msg b = pp::make_msg(PA_K_T_GABOR2D);
      b.f[0] = static_cast<int32_t>(g() % 20000) - 10000;
      b.f[1] = static_cast<int32_t>(g() % 256);
      b.f[2] = static_cast<int32_t>(g() % 256) - 128;
      b.f[3] = static_cast<int32_t>(g() % static_cast<unsigned>(2 * sz.second));
      b.f[4] = static_cast<int32_t>(g() % static_cast<unsigned>(2 * sz.first));
      b.f[5] = static_cast<int32_t>(g() % 128);
      b.f[6] = static_cast<int32_t>(g() % 128);
      pp::gabor2d_eval(pp::gabor2d_decoded(b), all, f);
      pr.eval_rect(b, 0, 0, sz.second, sz.first, c);
      for (int n = 0; n < N; ++n)
        w2 = std::max(w2, std::abs(f[static_cast<size_t>(n)] * 65536 - c[static_cast<size_t>(n)]));
      pa_msg r = pp::make_msg(PA_K_T_RBF);
      r.f[0] = static_cast<int32_t>(g() % 20000) - 10000;
      r.f[1] = static_cast<int32_t>(g() % 65536);
      r.f[2] = static_cast<int32_t>(g() % 1200) - 100;
      r.f[3] = static_cast<int32_t>(g() % 1200) - 100;
      pp::rbf_eval(pp::rbf_decoded(r), all, f);
      pr.eval_rect(r, 0, 0, sz.second, sz.first, c);
      for (int n = 0; n < N; ++n)
        w3 = std::max(w3, std::abs(f[static_cast<size_t>(n)] * 65536 - c[static_cast<size_t>(n)]));
    }
    EXPECT_LT(w1, 8.0);
    EXPECT_LT(w2, 8.0);
    EXPECT_LT(w3, 8.0);
  }
}

// The pursuit step's fit (recurrences for the envelope and carrier) against the atom's formula.
TEST(Models, Mp1DFitMatchesTheAtomFormula) {
  std::mt19937 g(11);
  for (int N : {16, 96, 4096}) {
    Eigen::VectorXd f(N);
    for (int n = 0; n < N; ++n) f(n) = static_cast<double>(g() % 2001) / 1000.0 - 1.0;
    const pp::Mp1D mp(f);
    for (int it = 0; it < 200; ++it) {
      const double s = std::exp2(static_cast<double>(g() % 1400) / 100.0 - 1.0);  // 0.5 .. 8192
      const double p = static_cast<double>(g() % (100u * N)) / 100.0;
      const double xi = static_cast<double>(g() % 5001) / 10000.0;
      const pp::MpMatch m = mp.fit(s, p, xi);
      std::vector<double> env(N), th(N);
      for (int n = 0; n < N; ++n) {
        env[static_cast<size_t>(n)] = pp::gabor1d_env(s, p, n, N);
        th[static_cast<size_t>(n)] = xi * n;
      }
      const pp::PhaseFit ref = pp::fit_phase(f.data(), env.data(), th.data(), N);
      EXPECT_NEAR(m.energy, ref.energy, 1e-9 * (1 + ref.energy)) << N << " " << s << " " << p;
      // (Narrow atoms between modules fit amplitudes of 10^4 strokes and more from 10^-4 envelope
      // values: ill-conditioned, both sums round differently at ~1e-9.)
      EXPECT_NEAR(m.atom.a, ref.a, 1e-7 * (1 + ref.a)) << N << " " << s << " " << p;
    }
  }
}

// The local updates (only the frames an atom overlaps, wrapping at the raster's end) leave the
// engine where a fresh one on the same residual would be.
TEST(Models, Mp1DLocalUpdatesEqualAFreshEngine) {
  std::mt19937 g(13);
  for (int N : {35, 96, 1024, 4096}) {
    Eigen::VectorXd f(N);
    for (int n = 0; n < N; ++n) f(n) = static_cast<double>(g() % 2001) / 1000.0 - 1.0;
    pp::Mp1D mp(f);
    std::vector<double> d;
    for (int k = 0; k < 40; ++k) {
      const pp::MpMatch m = mp.match();
      const pp::Mp1D fresh(mp.residual());
      const pp::MpMatch m2 = fresh.match();
      ASSERT_NEAR(m.energy, m2.energy, 1e-9 * m2.energy) << N << " term " << k;
      // Alternate narrow and wide atoms, and some across the raster's end.
      pp::MpMatch a = m;
      if (k % 3 == 1) a = mp.fit(std::exp2(static_cast<double>(g() % 8)), N - 2.0, 0.1);
      const pp::Span sp = pp::gabor1d_span(a.atom.s, a.atom.p, N);
      pp::gabor1d_eval(a.atom, N, sp, d);
      mp.subtract(sp.n0, d.data(), sp.len);
    }
  }
}

// At the benchmark's size the engine's match is the dictionary's maximum, one scale at a time
// (each block's own path: the small blocks' in-register FFTs, the cosines' FFTW transform):
// every atom of the scale (its rules written out here: positions round(s / 2) apart,
// frequencies j / Lf, Lf the power of two >= 2 s, or N / 2 where the envelope wraps) fitted one
// by one by Mp1D::fit's direct sums, none of the engine's folds, DFTs or FFTs.
TEST(Models, Mp1DMatchIsTheDictionaryMaximumAt4096Modules) {
  std::mt19937 g(29);
  const int N = 4096;
  Eigen::VectorXd f(N);
  for (int n = 0; n < N; ++n) f(n) = static_cast<double>(g() % 2001) / 1000.0 - 1.0;
  std::vector<double> scales;
  for (double s = 0.5; s <= 64.0; s *= 2) scales.push_back(s);
  scales.push_back(pp::kInf);
  for (double s : scales) {
    pp::MpDictionary d;
    d.cosines = !(s < pp::kInf);
    d.min_scale = d.cosines ? 1e9 : s;  // the cosines alone: no enveloped scale
    d.max_scale = d.cosines ? 1.0 : s;
    const pp::Mp1D mp(f, d);
    int Lf = 1;
    if (!(pp::gauss_pi_radius(s) <= 0.5 * N))
      Lf = s < pp::kInf ? N / 2 : N;
    else
      while (Lf < 2.0 * s) Lf *= 2;
    const int hop = s < pp::kInf ? std::max(1, static_cast<int>(std::lround(0.5 * s))) : N;
    double best = 0;
    long atoms = 0;
    for (int p = 0; p < N; p += hop)
      for (int j = 0; j <= Lf / 2; ++j, ++atoms)
        best = std::max(best, mp.fit(s, p, double(j) / Lf).energy);
    EXPECT_EQ(atoms, mp.atoms()) << s;
    EXPECT_NEAR(mp.match().energy, best, 1e-9 * best) << s;
  }
}

TEST(Models, Mp2DLocalUpdatesEqualAFreshEngine) {
  std::mt19937 g(17);
  for (auto sz : {std::pair<int, int>{5, 7}, {16, 16}, {24, 40}}) {
    const int R = sz.first, C = sz.second;
    Eigen::VectorXd f(R * C);
    for (int n = 0; n < R * C; ++n) f(n) = static_cast<double>(g() % 2001) / 1000.0 - 1.0;
    pp::Mp2D mp(f, R, C);
    std::vector<double> d;
    for (int k = 0; k < 25; ++k) {
      const pp::Mp2DMatch m = mp.match();
      const pp::Mp2D fresh(mp.residual(), R, C);
      ASSERT_NEAR(m.energy, fresh.match().energy, 1e-9 * m.energy) << R << "x" << C << " " << k;
      const pp::Rect rc = pp::gabor2d_rect(m.atom.s, m.atom.px, m.atom.py, R, C);
      pp::gabor2d_eval(m.atom, rc, d);
      mp.subtract(rc, d.data());
    }
  }
}

// The separable transforms (x per row, then y per (position, kx) column, folded, FFTW) give
// every atom's energy: the engine's match is the maximum over the discrete dictionary, written
// out here from MpDictionary's rules, of each atom's direct least-squares fit (Mp2D::fit sums
// over the atom's support). Odd sizes, the default lean dictionary and the denser one of before
// (windows longer than 8 bins fold; positions half a scale apart), after some atoms too. The
// default dictionary also at sizes with its widest scale (s = 8) and with sides of 32 and 64:
// their folds run the kernels with the window length fixed at compile time (s = 8's L = 37,
// the cosines' L = LF), the others' the length read at run time.
TEST(Models, Mp2DMatchIsTheMaximumOfDirectFits) {
  std::mt19937 g(5);
  pp::MpDictionary dense;
  dense.hop_2d = 0.5;
  dense.bins_2d = 4.0;
  dense.min_bins_2d = 8;
  using Size = std::pair<int, int>;
  const std::vector<Size> small{{7, 9}, {12, 5}, {17, 16}};
  std::vector<Size> wide = small;
  wide.insert(wide.end(), {{40, 32}, {20, 64}, {64, 20}});
  for (const auto& dict : {pp::MpDictionary{}, dense})
    for (auto sz : dict.hop_2d == 1.0 ? wide : small) {
      const int R = sz.first, C = sz.second;
      Eigen::VectorXd f(R * C);
      for (int n = 0; n < R * C; ++n) f(n) = static_cast<double>(g() % 2001) / 1000.0 - 1.0;
      pp::Mp2D mp(f, R, C, dict);
      std::vector<double> d;
      for (int k = 0; k < 4; ++k) {
        // The dictionary: scales min_scale * 2^j up to min(max(R, C) / 4, 8), then the cosines;
        // positions max(1, round(hop_2d s)) apart; bins j / Lf, Lf the power of two
        // >= max(bins_2d s, min_bins_2d) (cosines: >= the side, doubled below 16); kx <= 1/2.
        double best = 0;
        long atoms = 0;
        std::vector<double> scales;
        for (double s = dict.min_scale; s <= std::max(R, C) / 4.0 * (1 + 1e-9) && s <= 8; s *= 2)
          scales.push_back(s);
        if (scales.empty()) scales.push_back(dict.min_scale);
        scales.push_back(pp::kInf);
        for (double s : scales) {
          auto bins = [&](int side) {
            int L = 1;
            if (s < pp::kInf) {
              while (L < dict.bins_2d * s || L < dict.min_bins_2d) L *= 2;
            } else {
              while (L < side) L *= 2;
              if (L < 16) L *= 2;
            }
            return L;
          };
          const int Lx = bins(C), Ly = bins(R);
          const int step =
              s < pp::kInf ? std::max(1, static_cast<int>(std::lround(dict.hop_2d * s))) : 1 << 20;
          for (int py = 0; py < R; py += step)
            for (int px = 0; px < C; px += step)
              for (int jy = 0; jy < Ly; ++jy)
                for (int jx = 0; jx <= Lx / 2; ++jx) {
                  ++atoms;
                  const double ky = jy * 2 < Ly ? double(jy) / Ly : double(jy) / Ly - 1.0;
                  best = std::max(best, mp.fit(s, px, py, double(jx) / Lx, ky).energy);
                }
        }
        ASSERT_EQ(mp.atoms(), atoms) << R << "x" << C;
        const pp::Mp2DMatch m = mp.match();
        ASSERT_NEAR(m.energy, best, 1e-9 * best) << R << "x" << C << " term " << k;
        // The match's closed-form amplitude and phase are its direct fit's.
        const pp::Mp2DMatch direct = mp.fit(m.atom.s, m.atom.px, m.atom.py, m.atom.kx, m.atom.ky);
        EXPECT_NEAR(m.atom.a, direct.atom.a, 1e-9 * direct.atom.a);
        EXPECT_NEAR(std::remainder(m.atom.phi - direct.atom.phi, 1.0), 0.0, 1e-9);
        const pp::Rect rc = pp::gabor2d_rect(m.atom.s, m.atom.px, m.atom.py, R, C);
        pp::gabor2d_eval(m.atom, rc, d);
        mp.subtract(rc, d.data());
      }
    }
}

// Engines in several threads at once (fork_join then serves one of them, the others do
// all their blocks themselves) find the same atoms as one engine alone.
TEST(Models, Mp2DEnginesInThreadsAgree) {
  const int R = 40, C = 36;
  std::vector<Eigen::VectorXd> f(3, Eigen::VectorXd(R * C));
  std::mt19937 g(9);
  for (auto& v : f)
    for (int n = 0; n < R * C; ++n) v(n) = static_cast<double>(g() % 2001) / 1000.0 - 1.0;
  auto run = [&](const Eigen::VectorXd& x, std::vector<double>& out) {
    pp::Mp2D mp(x, R, C);
    std::vector<double> d;
    for (int k = 0; k < 12; ++k) {
      const pp::Mp2DMatch m = mp.match();
      out.push_back(m.energy);
      const pp::Rect rc = pp::gabor2d_rect(m.atom.s, m.atom.px, m.atom.py, R, C);
      pp::gabor2d_eval(m.atom, rc, d);
      mp.subtract(rc, d.data());
      mp.reset(mp.residual());  // a full recomputation every term
    }
  };
  std::vector<std::vector<double>> alone(3), together(3);
  for (size_t i = 0; i < 3; ++i) run(f[i], alone[i]);
  std::vector<std::thread> th;
  for (size_t i = 0; i < 3; ++i) th.emplace_back([&, i] { run(f[i], together[i]); });
  for (auto& t : th) t.join();
  for (size_t i = 0; i < 3; ++i) EXPECT_EQ(alone[i], together[i]) << i;
}

TEST(Models, OmpAmplitudesAreTheLeastSquaresFitOfItsAtoms) {
  // The growing Cholesky factor gives what a QR of all the chosen atoms gives (odd N = 63 and
  // N = 256, random shapes; 20 and 60 atoms), and errors[K] is the residual of the first K of them.
  for (const auto& [name, r, c, K] :
       {std::tuple{"random", 7, 9, 20}, std::tuple{"random", 16, 16, 60}}) {
    pp::Options o;
    o.max_terms = K;
    const pp::Shape s = shape(name, r, c);
    const auto p = pp::plan(s, pp::Method::Omp, o);
    const int N = s.size(), k = static_cast<int>(p.float_terms.size());
    ASSERT_EQ(k, K) << name;
    Eigen::MatrixXd B(N, k);
    Eigen::VectorXd a(k);
    std::vector<double> d;
    for (int j = 0; j < k; ++j) {
      const auto& t = p.float_terms[static_cast<size_t>(j)].v;
      pp::gabor1d_eval({1.0, t[1], t[2], t[3], t[4]}, N, {0, N}, d);
      B.col(j) = Eigen::Map<const Eigen::VectorXd>(d.data(), N);
      a(j) = t[0];
    }
    const Eigen::VectorXd ls = B.colPivHouseholderQr().solve(s.f);
    ASSERT_LE(ls.cwiseAbs().maxCoeff(), 1.99) << name;  // no fallback amplitude in this plan
    EXPECT_LE((ls - a).cwiseAbs().maxCoeff(), 1e-9) << name;
    Eigen::VectorXd approx = Eigen::VectorXd::Zero(N);
    for (int j = 0; j < k; ++j) {
      approx += a(j) * B.col(j);
      EXPECT_NEAR(p.errors[static_cast<size_t>(j + 1)], (s.f - approx).norm() / s.f.norm(), 1e-12);
    }
  }
}

TEST(Codes, EnvelopeAndWidthCodesRoundTrip) {
  for (int32_t w = 1; w < 4096; ++w) EXPECT_EQ(pp::gabor1d_w(pp::gabor1d_scale(w, 16), 16), w);
  for (int32_t w = 1; w < 256; ++w) EXPECT_EQ(pp::gabor2d_w(pp::gabor2d_scale(w)), w);
  for (int32_t w : {1, 2, 100, 16384, 65535}) EXPECT_EQ(pp::rbf_w(pp::rbf_sigma(w)), w);
  EXPECT_EQ(pp::gabor1d_w(pp::kInf, 16), 0);
  EXPECT_EQ(pp::amp_raw(0.5), 8192);
  EXPECT_EQ(pp::amp_raw(5.0), 32767);
}

// --- The DCT-II transforms against their definition -------------------------------------------

TEST(Dct, TwoDMatchesTheDirectSumAtEvenOddAndFlatSizes) {
  std::mt19937 g(5);
  for (auto sz : {std::pair<int, int>{4, 4}, {5, 7}, {8, 3}, {1, 6}, {6, 1}, {2, 2}, {16, 12}}) {
    const int R = sz.first, C = sz.second;
    Eigen::VectorXd x(R * C), y(R * C), y1(R * C);
    for (int i = 0; i < R * C; ++i) x(i) = static_cast<double>(g() % 2001) / 1000.0 - 1.0;
    pp::Dct(R, C, true).forward(x.data(), y.data());
    pp::Dct(R, C, false).forward(x.data(), y1.data());
    for (int v = 0; v < R; ++v)
      for (int u = 0; u < C; ++u) {
        double ref = 0;
        for (int yy = 0; yy < R; ++yy)
          for (int xx = 0; xx < C; ++xx)
            ref += 4.0 * x(yy * C + xx) * std::cos(pp::kPi * u * (2 * xx + 1) / (2.0 * C)) *
                   std::cos(pp::kPi * v * (2 * yy + 1) / (2.0 * R));
        EXPECT_NEAR(y(v * C + u), ref, 1e-10 * R * C)
            << R << "x" << C << " (" << u << "," << v << ")";
      }
    for (int t = 0; t < R * C; ++t) {
      double ref = 0;
      for (int n = 0; n < R * C; ++n)
        ref += 2.0 * x(n) * std::cos(pp::kPi * t * (2 * n + 1) / (2.0 * R * C));
      EXPECT_NEAR(y1(t), ref, 1e-10 * R * C);
    }
  }
}

// --- The traveling wave ----------------------------------------------------------------------

TEST(Wave, FramesAreThePapersKAandB) {
  pp::Options o;
  o.max_terms = 600;
  const auto s = shape("plane", 1, 16);
  const auto p = pp::plan(s, pp::Method::Wave, o);
  ASSERT_EQ(p.items.size(), 600u);
  const double v = 2 * pp::kPi / 3.0;
  for (size_t i = 0; i < p.items.size(); i += 37) {
    const pa_msg& m = p.items[i];
    EXPECT_EQ(m.kind, PA_K_T_WAVE);
    EXPECT_EQ(m.replace, 1);
    EXPECT_EQ(static_cast<uint32_t>(m.f[PA_T_WAVE_K]), 71582788u);  // 2^32 / (4 * 15), rounded
    const double t = static_cast<double>(i) * 0.005;
    EXPECT_EQ(m.f[PA_T_WAVE_A], pp::amp_raw(0.5 * std::cos(v * t)));
    EXPECT_EQ(m.f[PA_T_WAVE_B], pp::amp_raw(-0.5 * std::sin(v * t)));
    EXPECT_LT(p.errors[i + 1], 1e-12);
    EXPECT_LT(p.errors_quantized[i + 1], 1e-3);
  }
}

// --- Bad input -------------------------------------------------------------------------------

TEST(BadInput, ClearErrors) {
  Eigen::VectorXd z = Eigen::VectorXd::Ones(16);
  z(3) = std::nan("");
  EXPECT_THROW(pp::normalize(z, 4, 4, pp::Normalization::Paper), std::invalid_argument);
  EXPECT_THROW(pp::normalize(Eigen::VectorXd::Ones(15), 4, 4, pp::Normalization::Paper),
               std::invalid_argument);
  EXPECT_THROW(pp::normalize(Eigen::VectorXd(), 0, 0, pp::Normalization::Paper),
               std::invalid_argument);
  EXPECT_THROW(pp::named_heights("donut", 4, 4), std::invalid_argument);
  EXPECT_THROW(pp::parse_method("fft"), std::invalid_argument);
  EXPECT_THROW(pp::load_image("/nonexistent.png", 4, 4), std::invalid_argument);
  int r, c;
  EXPECT_THROW(pp::load_csv("/nonexistent.csv", r, c), std::invalid_argument);
  pp::Shape bad;
  bad.rows = 4;
  bad.cols = 4;
  bad.f = Eigen::VectorXd::Zero(3);
  EXPECT_THROW(pp::plan(bad, pp::Method::Mp), std::invalid_argument);
  // A flat shape is nothing to display: no frames, error 0.
  const auto p = pp::plan(pp::normalize(Eigen::VectorXd::Ones(16), 4, 4, pp::Normalization::Paper),
                          pp::Method::Mp);
  EXPECT_TRUE(p.items.empty());
}

TEST(BadInput, SequentialBeyondOneBusIsNotSendable) {
  const auto p = pp::plan(shape("random", 16, 16), pp::Method::Sequential);
  EXPECT_FALSE(p.unsendable.empty());
  EXPECT_THROW(pp::to_lcm(p, 1, 0, "test"), std::invalid_argument);
}

// --- The LCM service (LCM's in-process provider: the real library, no network) ---------------

TEST(Service, PlansGoodRequestsAndPublishesNothingForBadOnes) {
  lcm::LCM lcm("memq://");
  ASSERT_TRUE(lcm.good());
  pp::PlanService svc(lcm);
  struct Sink {
    std::vector<pinarray::plan_t> got;
    void on(const lcm::ReceiveBuffer*, const std::string&, const pinarray::plan_t* m) {
      got.push_back(*m);
    }
  } sink;
  lcm.subscribe(pp::kPlanChannel, &Sink::on, &sink);
  pinarray::shape_request_t r;
  r.utime = 0;
  r.version = pinarray::shape_request_t::VERSION;
  r.request_id = 42;
  r.rows = 4;
  r.cols = 4;
  r.num_heights = 16;
  const Eigen::VectorXd z = pp::named_heights("parabola", 4, 4);
  r.heights.assign(z.data(), z.data() + 16);
  r.normalization = pinarray::shape_request_t::NORM_PAPER;
  r.method = "dct1d";
  r.max_terms = 7;
  r.target_error = 0;
  r.display = pinarray::plan_t::DISPLAY_PROGRESSIVE;
  auto send = [&](const pinarray::shape_request_t& m) {
    lcm.publish(pp::kShapeChannel, &m);
    while (lcm.handleTimeout(50) > 0) {
    }
  };
  send(r);
  ASSERT_EQ(sink.got.size(), 1u);
  EXPECT_EQ(sink.got[0].plan_id, 42);
  EXPECT_EQ(sink.got[0].num_items, 7);
  EXPECT_EQ(sink.got[0].items[0].kind, PA_K_T_DCT1D);
  auto bad = r;
  bad.heights[5] = std::nan("");
  send(bad);
  bad = r;
  bad.num_heights = 15;
  bad.heights.resize(15);
  send(bad);
  bad = r;
  bad.method = "magic";
  send(bad);
  EXPECT_EQ(sink.got.size(), 1u);
  EXPECT_EQ(svc.rejected(), 3);
  EXPECT_EQ(svc.handled(), 1);
}

// --- Streaming (Options::on_frame, PlanStreamer) -----------------------------------------------

static pp::Options terms(int n) {
  pp::Options o;
  o.max_terms = n;
  return o;
}

static bool same_msg(const pa_msg& a, const pa_msg& b) {
  if (a.kind != b.kind || a.node != b.node || a.replace != b.replace) return false;
  for (int k = 0; k < PA_MAX_FIELDS; ++k)
    if (a.f[k] != b.f[k]) return false;
  return true;
}

TEST(Stream, OnFrameSeesEveryFrameOfTheGreedyMethodsInOrder) {
  for (pp::Method m : pp::all_methods()) {
    pp::Options o;
    o.max_terms = 40;
    std::vector<pa_msg> seen;
    o.on_frame = [&](const pa_msg& f) { seen.push_back(f); };
    const auto p = pp::plan(shape("random", 12, 12), m, o);
    if (!pp::streams_frames(m)) {
      EXPECT_TRUE(seen.empty()) << pp::method_name(m) << ": frames final only at the end";
      continue;
    }
    ASSERT_EQ(seen.size(), p.items.size()) << pp::method_name(m);
    ASSERT_FALSE(seen.empty()) << pp::method_name(m);
    for (size_t i = 0; i < seen.size(); ++i)
      EXPECT_TRUE(same_msg(seen[i], p.items[i])) << pp::method_name(m) << " frame " << i;
    // The hook changes nothing: the same plan without it.
    const auto q = pp::plan(shape("random", 12, 12), m, terms(40));
    ASSERT_EQ(q.items.size(), p.items.size());
    for (size_t i = 0; i < q.items.size(); ++i) EXPECT_TRUE(same_msg(q.items[i], p.items[i]));
  }
}

TEST(Stream, At64x64TheFirstFrameComesEarlyInThePlan) {
  // The point of streaming: a greedy plan's first frame exists long before the plan is done
  // (mp2d plans 200 terms at 64x64 in tens of ms; its first is ready within ~0.2 ms). Measured
  // in this process's CPU time, not the wall clock: the work done before the first frame
  // against the whole plan's, which other load on the host does not change.
  auto cpu_ms = [] {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
  };
  for (pp::Method m : {pp::Method::Mp, pp::Method::Mp2d}) {
    pp::Options o;
    o.max_terms = 200;
    double first = 0;
    int n = 0;
    o.on_frame = [&](const pa_msg&) {
      if (n++ == 0) first = cpu_ms();
    };
    // As in a running service: the dictionary tables and FFT plans for the array size are
    // built by the first plan of that size in the process (milliseconds for mp), not per plan.
    (void)pp::plan(shape("random", 64, 64), m, terms(2));
    const double t0 = cpu_ms();
    const auto p = pp::plan(shape("random", 64, 64), m, o);
    const double t1 = cpu_ms();
    ASSERT_EQ(static_cast<size_t>(n), p.items.size());
    ASSERT_GE(n, 150) << pp::method_name(m);
    EXPECT_LT((first - t0) * 10, t1 - t0) << pp::method_name(m) << ": first frame after "
                                          << first - t0 << " ms of " << t1 - t0 << " ms CPU";
    std::printf("%s 64x64: first frame after %.3f ms of a %.1f ms plan (process CPU time)\n",
                pp::method_name(m), first - t0, t1 - t0);
  }
}

struct PlanSink {
  std::vector<pinarray::plan_t> got;
  void on(const lcm::ReceiveBuffer*, const std::string&, const pinarray::plan_t* m) {
    got.push_back(*m);
  }
};

TEST(Service, StreamsGreedyPlansInPartsThatAddUpToThePlan) {
  lcm::LCM lcm("memq://");
  ASSERT_TRUE(lcm.good());
  pp::PlanService svc(lcm);
  PlanSink sink;
  lcm.subscribe(pp::kPlanChannel, &PlanSink::on, &sink);
  pinarray::shape_request_t r;
  r.utime = 0;
  r.version = pinarray::shape_request_t::VERSION;
  r.request_id = 77;
  r.rows = 48;
  r.cols = 48;
  r.num_heights = 48 * 48;
  const Eigen::VectorXd z = pp::named_heights("random", 48, 48, 7);
  r.heights.assign(z.data(), z.data() + z.size());
  r.normalization = pinarray::shape_request_t::NORM_PAPER;
  r.method = "mp2d";
  r.max_terms = 150;
  r.target_error = 0;
  r.display = pinarray::plan_t::DISPLAY_LATCHED;
  ASSERT_TRUE(svc.handle(r)) << svc.last_error();
  while (lcm.handleTimeout(50) > 0) {
  }
  const pp::Request q = pp::from_lcm(r);
  const auto want = pp::plan(q.shape, q.method, q.options);
  ASSERT_EQ(want.items.size(), 150u) << "a random shape needs every term";
  ASSERT_GE(sink.got.size(), 3u) << "a plan of tens of ms goes in parts of ~1 ms";
  EXPECT_EQ(static_cast<int>(sink.got.size()), svc.last_parts());
  EXPECT_EQ(sink.got[0].num_items, 1) << "part 0 as soon as the first frame exists";
  size_t next = 0;
  for (size_t k = 0; k < sink.got.size(); ++k) {
    const pinarray::plan_t& p = sink.got[k];
    EXPECT_EQ(p.version, pinarray::plan_t::VERSION);
    EXPECT_EQ(p.plan_id, 77);
    EXPECT_EQ(p.display, pinarray::plan_t::DISPLAY_LATCHED);
    EXPECT_EQ(p.first_item, static_cast<int32_t>(next));
    EXPECT_EQ(p.more, k + 1 < sink.got.size());
    EXPECT_EQ(p.start_utime, 0);
    EXPECT_EQ(p.num_items, static_cast<int32_t>(p.items.size()));
    for (const pinarray::plan_item_t& it : p.items) {
      ASSERT_LT(next, want.items.size());
      const pa_msg& m = want.items[next++];
      EXPECT_EQ(it.kind, m.kind);
      for (int f = 0; f < PA_MAX_FIELDS; ++f) EXPECT_EQ(it.field[f], m.f[f]) << "item " << next;
    }
  }
  EXPECT_EQ(next, want.items.size());
  // Non-greedy methods still publish one whole plan.
  sink.got.clear();
  r.method = "dct2d";
  ASSERT_TRUE(svc.handle(r));
  while (lcm.handleTimeout(50) > 0) {
  }
  ASSERT_EQ(sink.got.size(), 1u);
  EXPECT_FALSE(sink.got[0].more);
  EXPECT_EQ(sink.got[0].first_item, 0);
  EXPECT_EQ(sink.got[0].num_items, 150);
}

TEST(Service, AStreamerLeftUnfinishedClosesItsStream) {
  lcm::LCM lcm("memq://");
  ASSERT_TRUE(lcm.good());
  PlanSink sink;
  lcm.subscribe(pp::kPlanChannel, &PlanSink::on, &sink);
  {
    pp::PlanStreamer st(lcm, pp::kPlanChannel, 5, pinarray::plan_t::DISPLAY_PROGRESSIVE, "test", 4,
                        4);
    const auto p = pp::plan(shape("parabola", 4, 4), pp::Method::Mp, terms(3));
    for (const pa_msg& m : p.items) st.frame(m);  // the plan failed before finish()
  }
  {
    pp::PlanStreamer unused(lcm, pp::kPlanChannel, 6, 0, "test", 4, 4);  // nothing sent: no part
  }
  while (lcm.handleTimeout(50) > 0) {
  }
  ASSERT_GE(sink.got.size(), 2u);
  EXPECT_EQ(sink.got[0].first_item, 0);
  EXPECT_TRUE(sink.got[0].more);
  const pinarray::plan_t& last = sink.got.back();
  EXPECT_EQ(last.plan_id, 5);
  EXPECT_FALSE(last.more);
  EXPECT_EQ(last.num_items, 0) << "an empty last part: the daemon closes the stream at once";
  int total = 0;
  for (const auto& p : sink.got) total += p.num_items;
  EXPECT_LE(total, 3);
}
