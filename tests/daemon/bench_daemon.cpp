// pinarrayd benchmarks (not a ctest): period error on the simulated bus at T_msg = 1 and 5 ms,
// LCM publish -> frame handed to the bus, and bus-limited throughput against the exact line rate.
// Results go to docs/bench/daemon.md with this command line.
#include <unistd.h>  // getpid

#include <algorithm>      // std::sort
#include <atomic>         // std::atomic
#include <cstdio>         // std::printf
#include <mutex>          // std::mutex
#include <random>         // std::mt19937
#include <thread>         // std::thread
#include <unordered_map>  // std::unordered_map
#include <vector>         // std::vector

#include "can_timing.hpp"    // can_frame_ns
#include "daemon.hpp"        // Daemon
#include "scheduler.hpp"     // Scheduler
#include "sim_bus.hpp"       // SimBus
#include "test_helpers.hpp"  // testing_pa::frame, plan, item

using namespace pinarrayd;

namespace {

SimConfig sim4x4(int64_t bitrate, int txq, bool rt) {
  SimConfig c;
  c.realtime = rt;
  for (const ModulePlace& m : Layout::raster(4, 4).modules) c.modules.push_back({m.node, m.x, m.y});
  c.bitrate = bitrate;
  c.txqueuelen = txq;
  c.heartbeat = true;
  return c;
}

double pct(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

Plan random_terms(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  Plan p;
  p.id = 1;
  for (int i = 0; i < n; ++i) {
    p.frames.push_back(testing_pa::frame(
        PA_K_T_RBF, 0,
        {static_cast<int32_t>(rng() % 65536) - 32768, static_cast<int32_t>(rng() % 65536),
         static_cast<int32_t>(rng() % 65536) - 32768,
         static_cast<int32_t>(rng() % 65536) - 32768}));
  }
  return p;
}

void period_bench(double t_msg_s, int frames, bool rt) {
  SimBus bus(sim4x4(500000, 10, rt));
  SchedulerConfig sc;
  sc.t_msg_ns = static_cast<int64_t>(t_msg_s * 1e9);
  sc.realtime = rt;
  sc.record_all_periods = true;
  Scheduler s(bus, sc);
  s.start();
  s.submit_plan(random_terms(frames, 1));
  while (s.counters().plan_frames_sent < frames)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const SchedulerCounters c = s.counters();
  s.stop(false);
  std::vector<double> err;
  for (int64_t d : s.period_samples_ns())
    err.push_back(std::fabs(static_cast<double>(d) / 1e3 - t_msg_s * 1e6));
  std::printf(
      "period T_msg %.0f ms, %zu intervals, SCHED_FIFO %s: |error| p50 %.1f us, p99 %.1f us, max "
      "%.1f us; "
      "deadline misses %lld\n",
      t_msg_s * 1e3, err.size(), c.realtime ? "yes" : "no", pct(err, 0.5), pct(err, 0.99),
      err.empty() ? 0.0 : *std::max_element(err.begin(), err.end()),
      static_cast<long long>(c.deadline_misses));
}

void latency_bench(int plans, bool rt) {
  Config cfg;
  cfg.bus = "sim";
  cfg.lcm_url = "udpm://239.255.76.67:" + std::to_string(20000 + getpid() % 40000) + "?ttl=0";
  cfg.realtime = rt;
  cfg.array_hz = 0;
  cfg.send_geometry = false;
  finish_config(&cfg);
  Daemon d(cfg);
  std::mutex mu;
  std::unordered_map<int64_t, int64_t> handed;  // plan id -> first frame hand-off, mono ns
  d.set_extra_sent_hook([&](const pa_frame&, int64_t id, int64_t t) {
    std::lock_guard<std::mutex> lk(mu);
    handed.emplace(id, t);
  });
  if (!d.start().empty()) {
    std::printf("latency: daemon did not start\n");
    return;
  }
  std::atomic<bool> stop{false};
  std::thread loop([&] { d.run(stop); });
  lcm::LCM pub(cfg.lcm_url);
  std::unordered_map<int64_t, int64_t> published;
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  for (int i = 1; i <= plans; ++i) {
    pinarray::plan_t p = testing_pa::plan(
        {testing_pa::item(PA_K_T_RBF, 0, {1000, 2000, 64, 64}, true)}, 0, false, i);
    const int64_t t = mono_ns();
    pub.publish("PINARRAY_PLAN", &p);
    published[i] = t;
    std::this_thread::sleep_for(std::chrono::milliseconds(8));  // > T_msg: the sender is idle
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  stop = true;
  loop.join();
  std::vector<double> lat;
  {
    std::lock_guard<std::mutex> lk(mu);
    for (const auto& [id, t] : published) {
      auto it = handed.find(id);
      if (it != handed.end()) lat.push_back(static_cast<double>(it->second - t) / 1e3);
    }
  }
  std::printf(
      "LCM publish -> frame handed to the bus (sim, SCHED_FIFO %s): %zu/%d plans, p50 %.1f us, p99 "
      "%.1f us, "
      "max %.1f us\n",
      d.scheduler().counters().realtime ? "yes" : "no", lat.size(), plans, pct(lat, 0.5),
      pct(lat, 0.99), lat.empty() ? 0.0 : *std::max_element(lat.begin(), lat.end()));
}

void throughput_bench(int64_t bitrate, double seconds, bool rt) {
  SimBus bus(sim4x4(bitrate, 10, rt));
  SchedulerConfig sc;
  sc.mode = SchedMode::BusLimited;
  sc.realtime = rt;
  Scheduler s(bus, sc);
  const int n = static_cast<int>(seconds * static_cast<double>(bitrate) / 120.0);
  Plan p = random_terms(n, 2);
  int64_t wire_ns = 0, bits = 0;
  for (const pa_frame& f : p.frames) {
    wire_ns += can_frame_ns(f, bitrate);
    bits += can_frame_bits(f).total();
  }
  std::atomic<int64_t> first{0};
  s.set_sent_hook([&](const pa_frame&, int64_t, int64_t t) {
    int64_t z = 0;
    first.compare_exchange_strong(z, t);
  });
  s.start();
  s.submit_plan(p);
  while (bus.stats().host_frames < n) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const SimBusStats st = bus.stats();
  const BusCounters bc = bus.counters();
  s.stop(false);
  const double elapsed = static_cast<double>(st.last_host_end_ns - first.load());
  const double line_fps = static_cast<double>(bitrate) / (static_cast<double>(bits) / n);
  const double fps = n / (elapsed / 1e9);
  std::printf(
      "bus-limited %lld bit/s: %d frames (%.1f stuffed bits avg) in %.3f s: %.0f frames/s vs exact "
      "line "
      "rate %.0f frames/s = %.1f%% (host frames only; %lld module frames shared the bus, %.1f%% "
      "busy "
      "incl. them); dropped %lld, enobufs waits %lld\n",
      static_cast<long long>(bitrate), n, static_cast<double>(bits) / n, elapsed / 1e9, fps,
      line_fps, 100.0 * static_cast<double>(wire_ns) / elapsed,
      static_cast<long long>(st.module_frames), 100.0 * static_cast<double>(st.busy_ns) / elapsed,
      static_cast<long long>(bc.tx_frames - st.host_frames), static_cast<long long>(bc.enobufs));
}

}  // namespace

int main(int argc, char** argv) {
  const bool rt = !(argc > 1 && std::string(argv[1]) == "--no-realtime");
  period_bench(0.005, 1000, rt);
  period_bench(0.001, 5000, rt);
  latency_bench(500, rt);
  throughput_bench(500000, 2.0, rt);
  throughput_bench(1000000, 2.0, rt);
  return 0;
}
