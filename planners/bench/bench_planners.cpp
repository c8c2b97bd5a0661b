// Planner benchmarks (Google Benchmark): DCT-II 2-D, matching pursuit 1-D/2-D first term and
// terms per second, and whole quantized plans. bench_compare.py runs these beside scipy/NumPy.
#include <benchmark/benchmark.h>  // BENCHMARK, benchmark::State

#include <chrono>  // std::chrono::milliseconds
#include <memory>  // std::unique_ptr
#include <thread>  // std::this_thread::sleep_for
#include <vector>  // std::vector

#include "pinarray/planners/dct.hpp"      // Dct
#include "pinarray/planners/mp.hpp"       // Mp1D, Mp2D
#include "pinarray/planners/planner.hpp"  // plan
#include "pinarray/planners/shape.hpp"    // named_heights, normalize

namespace pp = pinarray::planners;

static Eigen::VectorXd random_shape(int rows, int cols) {
  return pp::normalize(pp::named_heights("random", rows, cols, 1), rows, cols,
                       pp::Normalization::Paper)
      .f;
}

static void BM_Dct2d(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  const pp::Dct dct(n, n, true, /*measure=*/true);
  const Eigen::VectorXd in = random_shape(n, n);
  Eigen::VectorXd out(n * n);
  for (auto _ : st) {
    dct.forward(in.data(), out.data());
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_Dct2d)->Arg(16)->Arg(64)->Arg(128)->Arg(256)->Unit(benchmark::kMicrosecond);

// First term of a new shape: correlations of the whole dictionary and the best atom (the
// dictionary's tables for this size come from the process-wide cache after the first iteration).
// On one thread: its CPU time is the whole cost.
static void BM_Mp1dFirstTerm(benchmark::State& st) {
  const int side = static_cast<int>(st.range(0));
  const Eigen::VectorXd f = random_shape(side, side);
  const int threads = pp::mp_threads();
  pp::set_mp_threads(1);
  for (auto _ : st) {
    pp::Mp1D mp(f);
    benchmark::DoNotOptimize(mp.match());
  }
  pp::set_mp_threads(threads);
}
// The same with the blocks spread over range(1) threads: wall time (UseRealTime) is the latency;
// the CPU time shown is the whole process's. Idle: 2 ms without work before each shape, so the
// pool's threads have gone to sleep and must be woken (a planner service's first shape after a
// pause); back to back they are still spinning.
template <bool TwoD, bool Idle>
static void first_term_threads(benchmark::State& st) {
  const int side = static_cast<int>(st.range(0));
  const Eigen::VectorXd f = random_shape(side, side);
  const int threads = pp::mp_threads();
  pp::set_mp_threads(static_cast<int>(st.range(1)));
  for (auto _ : st) {
    if (Idle) {
      st.PauseTiming();
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      st.ResumeTiming();
    }
    if (TwoD) {
      pp::Mp2D mp(f, side, side);
      benchmark::DoNotOptimize(mp.match());
    } else {
      pp::Mp1D mp(f);
      benchmark::DoNotOptimize(mp.match());
    }
  }
  pp::set_mp_threads(threads);
}
template <bool Idle>
static void BM_Mp1dFirstTermThreads(benchmark::State& st) {
  first_term_threads<false, Idle>(st);
}
// The same with the dictionary's tables built inside the timing (a process's first shape of
// this size; FFTW's plans stay cached, like wisdom).
static void BM_Mp1dFirstTermCold(benchmark::State& st) {
  const int side = static_cast<int>(st.range(0));
  const Eigen::VectorXd f = random_shape(side, side);
  for (auto _ : st) {
    st.PauseTiming();
    pp::Mp1D::drop_cached_layouts();
    st.ResumeTiming();
    pp::Mp1D mp(f);
    benchmark::DoNotOptimize(mp.match());
  }
}
static void BM_Mp2dFirstTerm(benchmark::State& st) {
  const int side = static_cast<int>(st.range(0));
  const Eigen::VectorXd f = random_shape(side, side);
  for (auto _ : st) {
    pp::Mp2D mp(f, side, side);
    benchmark::DoNotOptimize(mp.match());
  }
}
// mp2d's latency as mp's (BM_Mp1dFirstTermThreads): range(1) threads (1: the caller runs every
// block, the one-core figure), wall time; Idle: 2 ms without work before each shape.
template <bool Idle>
static void BM_Mp2dFirstTermThreads(benchmark::State& st) {
  first_term_threads<true, Idle>(st);
}
// Per-term cost after the first: the engine is built once outside the timing loop, and reset to
// the shape (outside the timing) every kPlanTerms terms, so the average is over the first terms
// of a plan, not over however many terms the benchmark's iteration count reaches (thousands on
// a 64x64 shape: a residual down to noise, where every atom is array-wide).
constexpr int kPlanTerms = 256;
template <bool TwoD, bool Pursuit>
static void BM_MpNextTerm(benchmark::State& st) {
  const int side = static_cast<int>(st.range(0));
  const Eigen::VectorXd f = random_shape(side, side);
  std::vector<double> d;
  std::unique_ptr<pp::Mp1D> m1;
  std::unique_ptr<pp::Mp2D> m2;
  if (TwoD)
    m2 = std::make_unique<pp::Mp2D>(f, side, side);
  else
    m1 = std::make_unique<pp::Mp1D>(f);
  int k = 0;
  for (auto _ : st) {
    if (++k == kPlanTerms) {
      st.PauseTiming();
      if (TwoD)
        m2->reset(f);
      else
        m1->reset(f);
      k = 0;
      st.ResumeTiming();
    }
    if (!TwoD) {
      pp::MpMatch m = m1->match();
      if (Pursuit) m = m1->refine(m);
      const pp::Span sp = pp::gabor1d_span(m.atom.s, m.atom.p, side * side);
      pp::gabor1d_eval(m.atom, side * side, sp, d);
      m1->subtract(sp.n0, d.data(), sp.len);
    } else {
      pp::Mp2DMatch m = m2->match();
      if (Pursuit) m = m2->refine(m);
      const pp::Rect rc = pp::gabor2d_rect(m.atom.s, m.atom.px, m.atom.py, side, side);
      pp::gabor2d_eval(m.atom, rc, d);
      m2->subtract(rc, d.data());
    }
  }
  st.counters["terms_per_s"] =
      benchmark::Counter(static_cast<double>(st.iterations()), benchmark::Counter::kIsRate);
  st.counters["atoms"] = static_cast<double>(TwoD ? m2->atoms() : m1->atoms());
}

BENCHMARK(BM_Mp1dFirstTerm)->Arg(4)->Arg(64)->Arg(128)->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_Mp1dFirstTermThreads, false)
    ->Args({64, 2})
    ->Args({128, 2})
    ->UseRealTime()
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_Mp1dFirstTermThreads, true)
    ->Args({64, 1})
    ->Args({64, 2})
    ->UseRealTime()
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Mp1dFirstTermCold)->Arg(4)->Arg(64)->Arg(128)->Unit(benchmark::kMicrosecond);
// mp2d's full recomputation spreads its blocks over fork_join's threads: CPU time of the process.
BENCHMARK(BM_Mp2dFirstTerm)
    ->Arg(4)
    ->Arg(64)
    ->Arg(128)
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_Mp2dFirstTermThreads, false)
    ->Args({64, 1})
    ->Args({64, 2})
    ->Args({128, 1})
    ->Args({128, 2})
    ->UseRealTime()
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_Mp2dFirstTermThreads, true)
    ->Args({64, 1})
    ->Args({64, 2})
    ->UseRealTime()
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_MpNextTerm, false, false)
    ->Arg(4)
    ->Arg(64)
    ->Arg(128)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_MpNextTerm, false, true)
    ->Arg(4)
    ->Arg(64)
    ->Arg(128)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_MpNextTerm, true, false)
    ->Arg(4)
    ->Arg(64)
    ->Arg(128)
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_MpNextTerm, true, true)
    ->Arg(4)
    ->Arg(64)
    ->Arg(128)
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMicrosecond);

// A whole quantized plan (both runs, every frame checked, pa_eval at every touched module); the
// float and the quantized run go on two threads when the pool has them: wall time and the
// process's CPU time.
static void BM_PlanQuantized(benchmark::State& st) {
  const int side = static_cast<int>(st.range(0));
  const auto m = static_cast<pp::Method>(st.range(1));
  const pp::Shape s = pp::normalize(pp::named_heights("random", side, side, 1), side, side,
                                    pp::Normalization::Paper);
  pp::Options o;
  o.max_terms = static_cast<int>(st.range(2));
  for (auto _ : st) benchmark::DoNotOptimize(pp::plan(s, m, o));
  st.SetLabel(pp::method_name(m));
}
BENCHMARK(BM_PlanQuantized)
    ->Args({4, static_cast<int>(pp::Method::Mp), 16})
    ->Args({4, static_cast<int>(pp::Method::Mp2d), 16})
    ->Args({64, static_cast<int>(pp::Method::Mp), 200})
    ->Args({64, static_cast<int>(pp::Method::Mp2d), 200})
    ->Args({64, static_cast<int>(pp::Method::Dct2d), 200})
    ->UseRealTime()
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
