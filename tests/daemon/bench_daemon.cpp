// pinarrayd benchmarks (not a ctest): period error on the simulated bus at T_msg = 1 and 5 ms,
// LCM publish -> frame handed to the bus, and bus-limited throughput against the exact line rate.
// Results go to docs/bench/daemon.md with this command line.
#include <pthread.h>  // pthread_setschedparam
#include <sched.h>    // SCHED_FIFO
#include <unistd.h>   // getpid

#include <algorithm>      // std::sort
#include <atomic>         // std::atomic
#include <cstdio>         // std::printf
#include <mutex>          // std::mutex
#include <random>         // std::mt19937
#include <string>         // std::string
#include <thread>         // std::thread
#include <unordered_map>  // std::unordered_map
#include <vector>         // std::vector

#include <CLI/CLI.hpp>  // CLI::App

#include "can_timing.hpp"       // can_frame_ns
#include "daemon.hpp"           // Daemon, PlanTrace
#include "pinarray/plan_t.hpp"  // pinarray::plan_t
#include "scheduler.hpp"        // Scheduler
#include "sim_bus.hpp"          // SimBus
#include "test_helpers.hpp"     // testing_pa::frame, plan, item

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

// A plain LCM subscriber: what LCM + the kernel cost on their own (publish -> handler entry).
struct RefSubscriber {
  std::mutex mu;
  std::unordered_map<int64_t, std::pair<int64_t, int64_t>>
      got;  // id -> (handler mono, kernel real)
  void on(const lcm::ReceiveBuffer* rb, const std::string&, const pinarray::plan_t* p) {
    const int64_t t = mono_ns();
    std::lock_guard<std::mutex> lk(mu);
    got.emplace(p->plan_id, std::make_pair(t, rb->recv_utime * 1000));
  }
};

struct Stamp {
  int64_t mono = 0, real = 0;
};

std::string stats(const std::vector<double>& v) {
  char b[120];
  std::snprintf(b, sizeof(b), "p50 %7.1f  p99 %7.1f  max %7.1f us (n %zu)", pct(v, 0.5),
                pct(v, 0.99), v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()), v.size());
  return b;
}

// One run: the daemon and two reference subscribers on the same multicast group (one port each,
// so none of them sees the others' datagrams), the same plan_t bytes, publishes interleaved so all
// three meet the same host. Reference "plain": a SCHED_OTHER thread in lcm.handle(), as any
// client. Reference "rt": its handle thread is SCHED_FIFO at the sender's priority (LCM's own
// receive thread stays SCHED_OTHER either way: it is created by the subscribe call in main).
void latency_bench(int plans, bool rt, int run) {
  const int port = 20000 + (getpid() * 7 + run * 3) % 40000;
  auto url = [](int p) { return "udpm://239.255.76.67:" + std::to_string(p) + "?ttl=0"; };
  Config cfg;
  cfg.bus = "sim";
  cfg.lcm_url = url(port);
  cfg.realtime = rt;
  cfg.array_hz = 0;
  cfg.send_geometry = false;
  finish_config(&cfg);
  Daemon d(cfg);
  std::mutex mu;
  std::unordered_map<int64_t, PlanTrace> traces;
  d.set_plan_trace_hook([&](const PlanTrace& t) {
    std::lock_guard<std::mutex> lk(mu);
    traces.emplace(t.plan_id, t);
  });
  if (!d.start().empty()) {
    std::printf("latency: daemon did not start\n");
    return;
  }
  std::atomic<bool> stop{false};
  std::thread loop([&] { d.run(stop); });

  RefSubscriber plain, rtsub;
  lcm::LCM plain_lcm(url(port + 1)), rt_lcm(url(port + 2));
  plain_lcm.subscribe("PINARRAY_PLAN", &RefSubscriber::on, &plain);
  rt_lcm.subscribe("PINARRAY_PLAN", &RefSubscriber::on, &rtsub);
  std::thread plain_thr([&] {
    while (!stop) plain_lcm.handleTimeout(20);
  });
  bool ref_rt = false;
  std::thread rt_thr([&] {
    sched_param sp{};
    sp.sched_priority = cfg.rt_priority;
    ref_rt = rt && pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    while (!stop) rt_lcm.handleTimeout(20);
  });
  lcm::LCM pub_d(url(port)), pub_plain(url(port + 1)), pub_rt(url(port + 2));
  std::unordered_map<int64_t, Stamp> published[3];
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  lcm::LCM* pubs[3] = {&pub_d, &pub_plain, &pub_rt};
  for (int i = 1; i <= plans; ++i) {
    pinarray::plan_t p = testing_pa::plan(
        {testing_pa::item(PA_K_T_RBF, 0, {1000, 2000, 64, 64}, true)}, 0, false, i);
    for (int k = 0; k < 3; ++k) {
      Stamp s{mono_ns(), real_ns()};
      pubs[k]->publish("PINARRAY_PLAN", &p);
      published[k][i] = s;
      // 8 ms between the daemon's plans (> T_msg: its sender is idle when one arrives).
      std::this_thread::sleep_for(std::chrono::microseconds(8000 / 3));
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  stop = true;
  loop.join();
  plain_thr.join();
  rt_thr.join();
  const int64_t real_minus_mono = real_ns() - mono_ns();

  std::vector<double> total, pub_kernel, kernel_handler, handler_valid, valid_submit, submit_sent;
  {
    std::lock_guard<std::mutex> lk(mu);
    for (const auto& [id, s] : published[0]) {
      auto it = traces.find(id);
      if (it == traces.end()) continue;
      const PlanTrace& t = it->second;
      const int64_t kernel_mono = t.kernel_rx_real_ns - real_minus_mono;
      total.push_back(static_cast<double>(t.sent_ns - s.mono) / 1e3);
      pub_kernel.push_back(static_cast<double>(t.kernel_rx_real_ns - s.real) / 1e3);
      kernel_handler.push_back(static_cast<double>(t.handler_ns - kernel_mono) / 1e3);
      handler_valid.push_back(static_cast<double>(t.validated_ns - t.handler_ns) / 1e3);
      valid_submit.push_back(static_cast<double>(t.submitted_ns - t.validated_ns) / 1e3);
      submit_sent.push_back(static_cast<double>(t.sent_ns - t.submitted_ns) / 1e3);
    }
  }
  auto ref = [&](RefSubscriber& r, int k, std::vector<double>* tot, std::vector<double>* pk,
                 std::vector<double>* kh) {
    std::lock_guard<std::mutex> lk(r.mu);
    for (const auto& [id, s] : published[k]) {
      auto it = r.got.find(id);
      if (it == r.got.end()) continue;
      const int64_t kernel_mono = it->second.second - real_minus_mono;
      tot->push_back(static_cast<double>(it->second.first - s.mono) / 1e3);
      pk->push_back(static_cast<double>(it->second.second - s.real) / 1e3);
      kh->push_back(static_cast<double>(it->second.first - kernel_mono) / 1e3);
    }
  };
  std::vector<double> p_tot, p_pk, p_kh, r_tot, r_pk, r_kh;
  ref(plain, 1, &p_tot, &p_pk, &p_kh);
  ref(rtsub, 2, &r_tot, &r_pk, &r_kh);
  std::printf(
      "latency run %d (%d plans each, 1 frame, sim 4x4, daemon sender SCHED_FIFO %s, ref-rt "
      "SCHED_FIFO %s)\n",
      run, plans, d.scheduler().counters().realtime ? "yes" : "no", ref_rt ? "yes" : "no");
  std::printf("  LCM publish -> frame handed to the bus : %s\n", stats(total).c_str());
  std::printf("    publish -> kernel rx (SO_TIMESTAMP)  : %s\n", stats(pub_kernel).c_str());
  std::printf("    kernel rx -> plan handler            : %s\n", stats(kernel_handler).c_str());
  std::printf("    handler -> validated                 : %s\n", stats(handler_valid).c_str());
  std::printf("    validated -> submitted               : %s\n", stats(valid_submit).c_str());
  std::printf("    submitted -> handed to the bus       : %s\n", stats(submit_sent).c_str());
  std::printf("  reference plain subscriber (publish -> handler): %s\n", stats(p_tot).c_str());
  std::printf("    kernel rx -> handler                 : %s\n", stats(p_kh).c_str());
  std::printf("  reference SCHED_FIFO subscriber        : %s\n", stats(r_tot).c_str());
  std::printf("    kernel rx -> handler                 : %s\n", stats(r_kh).c_str());
  std::fflush(stdout);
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
  CLI::App app{"pinarrayd benchmarks (see docs/bench/daemon.md)"};
  bool no_rt = false;
  std::string only = "all";
  int plans = 500, runs = 1;
  app.add_flag("--no-realtime", no_rt, "no SCHED_FIFO / mlockall for the sending thread");
  app.add_option("--only", only, "period | latency | throughput | all")
      ->check(CLI::IsMember({"period", "latency", "throughput", "all"}));
  app.add_option("--plans", plans, "plans per latency run")->check(CLI::Range(10, 100000));
  app.add_option("--runs", runs, "latency runs")->check(CLI::Range(1, 100));
  CLI11_PARSE(app, argc, argv);
  const bool rt = !no_rt;
  if (only == "all" || only == "period") {
    period_bench(0.005, 1000, rt);
    period_bench(0.001, 5000, rt);
  }
  if (only == "all" || only == "latency") {
    for (int r = 1; r <= runs; ++r) latency_bench(plans, rt, r);
  }
  if (only == "all" || only == "throughput") {
    throughput_bench(500000, 2.0, rt);
    throughput_bench(1000000, 2.0, rt);
  }
  return 0;
}
