// Simulator speed: simulated seconds per wall second for 16, 1,024 and 4,096 modules.
#include <benchmark/benchmark.h>  // BENCHMARK, benchmark::State, benchmark::Counter

#include <cmath>  // std::cos, std::sin, std::lround

#include "pinarray/sim/array.hpp"  // SimArray, shape_for, kMs

using namespace pinarray::sim;

namespace {
// The traveling-wave stream of the delay experiment: one T_WAVE frame every 5 ms on every bus,
// full dynamics (1 ms actuator steps, 16 ms firmware control loop, heartbeats).
void BM_WaveStream(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  ArrayConfig cfg;
  shape_for(n, cfg.rows, cfg.cols);
  SimArray a(cfg);
  a.boot(0.5);
  const double kTwoPi = 6.283185307179586;
  int64_t k = 0;
  double sim_s = 0;
  for (auto _ : st) {
    // One simulated second a round.
    const int64_t t0 = a.now_ns();
    for (int j = 0; j < 200; ++j, ++k) {
      pa_msg m{};
      m.kind = PA_K_T_WAVE;
      m.replace = 1;
      const double ph = kTwoPi * static_cast<double>(k) * 0.005 / 3.0;
      m.f[PA_T_WAVE_K] =
          static_cast<int32_t>(static_cast<uint32_t>(1u << 30) / static_cast<uint32_t>(n - 1));
      m.f[PA_T_WAVE_A] = static_cast<int32_t>(std::lround(0.4 * std::cos(ph) * 16384));
      m.f[PA_T_WAVE_B] = static_cast<int32_t>(std::lround(-0.4 * std::sin(ph) * 16384));
      a.send(-1, m, t0 + j * 5 * kMs);
    }
    a.run_until(t0 + 1000 * kMs);
    sim_s += 1.0;
  }
  st.counters["sim_s_per_wall_s"] = benchmark::Counter(sim_s, benchmark::Counter::kIsRate);
  st.counters["modules"] = n;
  st.counters["buses"] = a.buses();
}
}  // namespace

BENCHMARK(BM_WaveStream)
    ->Arg(16)
    ->Arg(1024)
    ->Arg(4096)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_MAIN();
