// pinarrayd benchmarks (not a ctest): period error on the simulated bus at T_msg = 1 and 5 ms,
// LCM publish -> frame handed to the bus, and bus-limited throughput against the exact line rate.
// Results go to docs/bench/daemon.md with this command line.
#include <poll.h>         // poll
#include <pthread.h>      // pthread_setschedparam, pthread_setaffinity_np
#include <sched.h>        // SCHED_FIFO, cpu_set_t
#include <sys/eventfd.h>  // eventfd
#include <unistd.h>       // getpid, read, write, close

#include <algorithm>      // std::sort
#include <atomic>         // std::atomic
#include <memory>         // std::unique_ptr
#include <cstdio>         // std::printf
#include <mutex>          // std::mutex
#include <random>         // std::mt19937
#include <string>         // std::string
#include <thread>         // std::thread
#include <unordered_map>  // std::unordered_map
#include <vector>         // std::vector

#include <CLI/CLI.hpp>  // CLI::App

#include "can_timing.hpp"       // can_frame_ns
#include "cpu_latency.hpp"      // CpuLatencyRequest
#include "daemon.hpp"           // Daemon, PlanTrace
#include "pinarray/plan_t.hpp"  // pinarray::plan_t
#include "plan_validate.hpp"    // plan_from_bytes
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

double load1() {
  double l = -1;
  if (FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &l) != 1) l = -1;
    std::fclose(f);
  }
  return l;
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

void period_bench(double t_msg_s, int frames, bool rt, bool qos) {
  SimBus bus(sim4x4(500000, 10, rt));
  SchedulerConfig sc;
  sc.t_msg_ns = static_cast<int64_t>(t_msg_s * 1e9);
  sc.realtime = rt;
  sc.cpu_latency_qos = qos;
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
      "period T_msg %.0f ms, %zu intervals, SCHED_FIFO %s, CPU latency 0 %s: |error| p50 %.1f us, "
      "p99 %.1f us, max %.1f us; deadline misses %lld\n",
      t_msg_s * 1e3, err.size(), c.realtime ? "yes" : "no", c.cpu_latency ? "held" : "no",
      pct(err, 0.5), pct(err, 0.99), err.empty() ? 0.0 : *std::max_element(err.begin(), err.end()),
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

// A daemon under test and what it reported per plan.
struct Target {
  std::unique_ptr<Daemon> d;
  std::mutex mu;
  std::unordered_map<int64_t, PlanTrace> traces;
};

// One run: two daemons (LCM handled on the sending thread, the default; and LCM handled on a
// separate SCHED_OTHER thread that hands the plan over, as before) and two reference subscribers,
// each on its own port of one multicast group (so none sees the others' datagrams), the same
// plan_t bytes, publishes interleaved so all four meet the same host. Reference "plain": a
// SCHED_OTHER thread in lcm.handle(), as any client. Reference "rt": its handle thread is
// SCHED_FIFO at the sender's priority. LCM's own receive thread is SCHED_OTHER in all four: it is
// created by subscribe() on this thread.
void latency_bench(int plans, bool rt, bool qos, int run, const std::string& variants,
                   int daemon_cpu) {
  const int port = 20000 + (getpid() * 7 + run * 5) % 40000;
  auto url = [](int p) { return "udpm://239.255.76.67:" + std::to_string(p) + "?ttl=0"; };
  // Which daemons take part: the default design, the earlier one, or both side by side.
  std::vector<int> kinds;
  if (variants != "thread") kinds.push_back(0);
  if (variants != "sender") kinds.push_back(1);
  Target tg[2];
  const char* names[2] = {"LCM on the sending thread", "LCM thread + hand-off"};
  for (int k : kinds) {
    Config cfg;
    cfg.bus = "sim";
    cfg.lcm_url = url(port + (k == 0 ? 0 : 3));
    cfg.realtime = rt;
    cfg.array_hz = 0;
    cfg.send_geometry = false;
    finish_config(&cfg);
    tg[k].d = std::make_unique<Daemon>(cfg);
    tg[k].d->set_lcm_on_sender(k == 0);
    tg[k].d->set_cpu_latency_qos(qos);
    Target* t = &tg[k];
    t->d->set_plan_trace_hook([t](const PlanTrace& tr) {
      std::lock_guard<std::mutex> lk(t->mu);
      t->traces.emplace(tr.plan_id, tr);
    });
    // --daemon-cpu: every thread the daemon starts (sender, simulated bus, LCM's receive thread)
    // inherits this thread's affinity, so they share one CPU; this thread is let go after.
    cpu_set_t all, one;
    const bool pin =
        daemon_cpu >= 0 && pthread_getaffinity_np(pthread_self(), sizeof(all), &all) == 0;
    if (pin) {
      CPU_ZERO(&one);
      CPU_SET(daemon_cpu, &one);
      pthread_setaffinity_np(pthread_self(), sizeof(one), &one);
    }
    const std::string err = t->d->start();
    if (pin) pthread_setaffinity_np(pthread_self(), sizeof(all), &all);
    if (!err.empty()) {
      std::printf("latency: daemon did not start\n");
      return;
    }
  }
  std::atomic<bool> stop{false};
  std::vector<std::thread> loops;
  for (int k : kinds) loops.emplace_back([&, k] { tg[k].d->run(stop); });

  RefSubscriber plain, rtsub;
  lcm::LCM plain_lcm(url(port + 1)), rt_lcm(url(port + 2));
  plain_lcm.subscribe("PINARRAY_PLAN", &RefSubscriber::on, &plain);
  rt_lcm.subscribe("PINARRAY_PLAN", &RefSubscriber::on, &rtsub);
  std::thread plain_thr([&] {
    while (!stop) plain_lcm.handleTimeout(20);
  });
  std::atomic<bool> ref_rt{false};
  const int prio = tg[kinds[0]].d->config().rt_priority;
  std::thread rt_thr([&] {
    sched_param sp{};
    sp.sched_priority = prio;
    ref_rt = rt && pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    while (!stop) rt_lcm.handleTimeout(20);
  });
  // Publish order in each 8 ms cycle: daemon 0, plain, daemon 1, rt (those taking part).
  lcm::LCM pub0(url(port)), pub_plain(url(port + 1)), pub1(url(port + 3)), pub_rt(url(port + 2));
  lcm::LCM* pubs[4] = {&pub0, &pub_plain, &pub1, &pub_rt};
  std::unordered_map<int64_t, Stamp> published[4];
  std::vector<int> order;  // publishers taking part, in cycle order
  if (variants != "thread") order.push_back(0);
  order.push_back(1);
  if (variants != "sender") order.push_back(2);
  order.push_back(3);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const bool qos_held = tg[kinds[0]].d->scheduler().counters().cpu_latency;
  for (int i = 1; i <= plans; ++i) {
    pinarray::plan_t p = testing_pa::plan(
        {testing_pa::item(PA_K_T_RBF, 0, {1000, 2000, 64, 64}, true)}, 0, false, i);
    for (int k : order) {
      Stamp st{mono_ns(), real_ns()};
      pubs[k]->publish("PINARRAY_PLAN", &p);
      published[k][i] = st;
      // 8 ms between one daemon's plans (> T_msg: its sender is idle when one arrives).
      std::this_thread::sleep_for(std::chrono::microseconds(8000 / order.size()));
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  stop = true;
  for (std::thread& t : loops) t.join();
  plain_thr.join();
  rt_thr.join();
  const int64_t real_minus_mono = real_ns() - mono_ns();

  std::printf(
      "latency run %d: %d plans each (1 frame), sim 4x4, sender SCHED_FIFO %s, ref-rt %s, PM QoS "
      "CPU latency 0 %s, daemon CPU %d, load %.2f\n",
      run, plans, tg[kinds[0]].d->scheduler().counters().realtime ? "yes" : "no",
      ref_rt ? "yes" : "no", qos_held ? "held" : "not held", daemon_cpu, load1());
  for (int k : kinds) {
    std::vector<double> total, pub_kernel, kernel_handler, handler_valid, valid_submit, submit_sent;
    std::lock_guard<std::mutex> lk(tg[k].mu);
    for (const auto& [id, st] : published[k == 0 ? 0 : 2]) {
      auto it = tg[k].traces.find(id);
      if (it == tg[k].traces.end()) continue;
      const PlanTrace& t = it->second;
      const int64_t kernel_mono = t.kernel_rx_real_ns - real_minus_mono;
      total.push_back(static_cast<double>(t.sent_ns - st.mono) / 1e3);
      pub_kernel.push_back(static_cast<double>(t.kernel_rx_real_ns - st.real) / 1e3);
      kernel_handler.push_back(static_cast<double>(t.handler_ns - kernel_mono) / 1e3);
      handler_valid.push_back(static_cast<double>(t.validated_ns - t.handler_ns) / 1e3);
      valid_submit.push_back(static_cast<double>(t.submitted_ns - t.validated_ns) / 1e3);
      submit_sent.push_back(static_cast<double>(t.sent_ns - t.submitted_ns) / 1e3);
    }
    std::printf("  daemon, %s\n", names[k]);
    std::printf("    LCM publish -> frame handed to the bus : %s\n", stats(total).c_str());
    std::printf("      publish -> kernel rx (SO_TIMESTAMP)  : %s\n", stats(pub_kernel).c_str());
    std::printf("      kernel rx -> plan handler            : %s\n", stats(kernel_handler).c_str());
    std::printf("      handler -> validated                 : %s\n", stats(handler_valid).c_str());
    std::printf("      validated -> submitted               : %s\n", stats(valid_submit).c_str());
    std::printf("      submitted -> handed to the bus       : %s\n", stats(submit_sent).c_str());
  }
  auto ref = [&](RefSubscriber& r, int k, const char* name) {
    std::vector<double> tot, kh;
    std::lock_guard<std::mutex> lk(r.mu);
    for (const auto& [id, st] : published[k]) {
      auto it = r.got.find(id);
      if (it == r.got.end()) continue;
      const int64_t kernel_mono = it->second.second - real_minus_mono;
      tot.push_back(static_cast<double>(it->second.first - st.mono) / 1e3);
      kh.push_back(static_cast<double>(it->second.first - kernel_mono) / 1e3);
    }
    std::printf("  reference %s\n", name);
    std::printf("    LCM publish -> handler                 : %s\n", stats(tot).c_str());
    std::printf("      kernel rx -> handler                 : %s\n", stats(kh).c_str());
  };
  ref(plain, 1, "plain subscriber (SCHED_OTHER)");
  ref(rtsub, 3, "subscriber, handle thread SCHED_FIFO");
  std::fflush(stdout);
}

void throughput_bench(int64_t bitrate, double seconds, bool rt, bool qos) {
  SimBus bus(sim4x4(bitrate, 10, rt));
  SchedulerConfig sc;
  sc.mode = SchedMode::BusLimited;
  sc.realtime = rt;
  sc.cpu_latency_qos = qos;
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

// A plan running at T_msg = 1 ms while 4,096-item plans arrive over LCM at 20 Hz. Each arrival
// is decoded and validated (every item's fields checked, every frame encoded exactly) before it
// is recognised as a repeat of the running shared-start plan and dropped: on the plan worker
// (the default), or on the sending thread (plan_inline_bytes above the plan's size: how every
// plan was handled before the worker). The running plan's period error (|interval - T_msg|
// between its consecutive frames, from the sent hook) without arrivals, with them on the worker,
// and with them inline, alternated in one run.
void big_plans_bench(bool rt, bool qos, int rounds) {
  std::mt19937 rng(20261221);
  std::vector<pinarray::plan_item_t> items;
  for (int i = 0; i < 4096; ++i) {
    items.push_back(testing_pa::item(
        PA_K_T_RBF, 0,
        {static_cast<int32_t>(rng() % 8192) - 4096, static_cast<int32_t>(8192 + rng() % 8192),
         static_cast<int32_t>(rng() % 256), static_cast<int32_t>(rng() % 256)}));
  }
  enum Variant { kNone, kWorker, kInline };
  const char* names[] = {"no arrivals         ", "arrivals, worker    ", "arrivals, inline    "};
  std::vector<double> pooled[3];  // every round's errors, per variant
  for (int r = 1; r <= rounds; ++r) {
    for (const Variant v : {kNone, kWorker, kInline}) {
      Config cfg;
      cfg.bus = "sim";
      cfg.lcm_url =
          "udpm://239.255.76.67:" + std::to_string(20000 + (getpid() * 11 + r * 3 + v) % 40000) +
          "?ttl=0&recv_buf_size=2097152";
      cfg.realtime = rt;
      cfg.t_msg_s = 0.001;
      cfg.bitrate = 1000000;
      cfg.array_hz = 0;
      cfg.send_geometry = false;
      if (v == kInline) cfg.plan_inline_bytes = 1 << 20;
      finish_config(&cfg);
      Daemon d(cfg);
      d.set_cpu_latency_qos(qos);
      std::vector<int64_t> sent;  // the plan's frames, handed to the bus (sending thread)
      sent.reserve(8192);
      d.set_extra_sent_hook([&](const pa_frame&, int64_t id, int64_t t) {
        if (id == 77 && sent.size() < sent.capacity()) sent.push_back(t);
      });
      if (!d.start().empty()) {
        std::printf("big-plans: daemon did not start\n");
        return;
      }
      std::atomic<bool> stop{false};
      std::thread loop([&] { d.run(stop); });
      lcm::LCM pub(cfg.lcm_url);
      pinarray::plan_t p = testing_pa::plan(items, pinarray::plan_t::DISPLAY_RAW, false, 77);
      p.t_msg_s = 0.001;
      p.start_utime = real_ns() / 1000 + 300000;  // a shared start: repeats are recognised
      int published = 0;
      const int64_t t_end = mono_ns() + 30000000000LL;
      while (d.scheduler().counters().plans_completed < 1 && mono_ns() < t_end) {
        // Until the daemon has it (a 135 kB datagram can be dropped), then only with arrivals.
        if (v != kNone || d.counters().plans_received == 0) {
          pub.publish(cfg.plan_channel_name(), &p);
          ++published;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));  // 20 Hz
      }
      const SchedulerCounters sc = d.scheduler().counters();
      const DaemonCounters dc = d.counters();
      stop = true;
      loop.join();
      std::vector<double> err;
      for (size_t i = 1; i < sent.size(); ++i)
        err.push_back(std::fabs(static_cast<double>(sent[i] - sent[i - 1]) / 1e3 - 1000.0));
      std::printf(
          "big-plans round %d, %s: period |error| p50 %.1f p99 %.1f max %.1f us over %zu "
          "(T_msg 1000 us), misses %lld; 4096-item plans published %d, validated and dropped "
          "as repeats %lld (%lld on the worker); SCHED_FIFO %s; load %.1f\n",
          r, names[v], pct(err, 0.5), pct(err, 0.99),
          err.empty() ? 0.0 : *std::max_element(err.begin(), err.end()), err.size(),
          static_cast<long long>(sc.deadline_misses), published,
          static_cast<long long>(dc.plans_duplicate), static_cast<long long>(dc.plans_offloaded),
          sc.realtime ? "yes" : "no", load1());
      pooled[v].insert(pooled[v].end(), err.begin(), err.end());
    }
  }
  const double p99_none = pct(pooled[kNone], 0.99);
  for (const Variant v : {kNone, kWorker, kInline}) {
    std::printf(
        "big-plans, %d rounds pooled, %s: period |error| p50 %.1f p99 %.1f us; p99 / no "
        "arrivals' %.2f\n",
        rounds, names[v], pct(pooled[v], 0.5), pct(pooled[v], 0.99),
        p99_none > 0 ? pct(pooled[v], 0.99) / p99_none : 0.0);
  }
}

// What validating a plan costs before its first frame (decode, validate, encode, on the sending
// thread up to plan_inline_bytes, else on the plan worker), and what is never done there (the
// 16-module prediction, now on the status thread), by plan size.
void plan_cost_bench() {
  const Layout layout = Layout::raster(4, 4);
  for (int n : {1, 64, 512, 4096}) {
    std::vector<pinarray::plan_item_t> items;
    for (int i = 0; i < n; ++i)
      items.push_back(testing_pa::item(PA_K_T_RBF, 0, {1000 + i % 30000, 2000, 64, 64}));
    const std::vector<uint8_t> b = testing_pa::bytes(testing_pa::plan(items, 0, false, 1));
    std::vector<double> dv, pr;
    for (int k = 0; k < 31; ++k) {
      const int64_t t0 = mono_ns();
      const PlanResult r = plan_from_bytes(b.data(), b.size(), layout);
      const int64_t t1 = mono_ns();
      if (!r.ok) {
        std::printf("plan cost: rejected: %s\n", r.reason.c_str());
        return;
      }
      std::vector<pa_core> cores(layout.modules.size());
      for (size_t m = 0; m < cores.size(); ++m) pa_core_init(&cores[m], 0, layout.modules[m].node);
      const int64_t t2 = mono_ns();
      for (const pa_frame& f : r.plan.frames) {
        for (pa_core& c : cores) pa_core_handle(&c, &f);
      }
      const int64_t t3 = mono_ns();
      dv.push_back(static_cast<double>(t1 - t0) / 1e3);
      pr.push_back(static_cast<double>(t3 - t2) / 1e3);
    }
    std::printf(
        "plan cost, %4d items (%6zu bytes), hot: decode+validate+encode p50 %7.1f us; prediction "
        "on 16 modules p50 %7.1f us\n",
        n, b.size(), pct(dv, 0.5), pct(pr, 0.5));
  }
}

// The cost of waking a thread that sleeps in poll() on an eventfd (how the sending thread waits),
// from a thread on the other CPU, with and without the PM QoS CPU latency request.
void wake_bench(bool rt) {
  cpu_set_t cpus;
  if (sched_getaffinity(0, sizeof(cpus), &cpus) != 0 || CPU_COUNT(&cpus) < 2) {
    std::printf("wake: needs two CPUs\n");
    return;
  }
  int c0 = -1, c1 = -1;
  for (int c = 0; c < CPU_SETSIZE && c1 < 0; ++c) {
    if (!CPU_ISSET(c, &cpus)) continue;
    (c0 < 0 ? c0 : c1) = c;
  }
  auto pin = [](int c) {
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(c, &one);
    pthread_setaffinity_np(pthread_self(), sizeof(one), &one);
  };
  for (int with_qos = 0; with_qos < 2; ++with_qos) {
    CpuLatencyRequest qos;
    const bool held = with_qos && qos.acquire(0);
    if (with_qos && !held) {
      std::printf("wake: PM QoS request not permitted\n");
      return;
    }
    const int efd = eventfd(0, 0);
    std::atomic<int64_t> woke{0};
    std::atomic<bool> stop{false};
    std::thread t([&] {
      pin(c1);
      if (rt) {
        sched_param sp{};
        sp.sched_priority = 50;
        pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
      }
      while (!stop) {
        pollfd p{efd, POLLIN, 0};
        if (poll(&p, 1, -1) != 1) continue;
        const int64_t now = mono_ns();
        uint64_t v = 0;
        if (read(efd, &v, sizeof(v)) == sizeof(v)) woke = now;
      }
    });
    std::thread w([&] {
      pin(c0);
      std::vector<double> call, lat;
      for (int i = 0; i < 400; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));  // both CPUs go idle
        const int64_t t0 = mono_ns();
        const uint64_t one = 1;
        if (write(efd, &one, sizeof(one)) != sizeof(one)) break;
        const int64_t t1 = mono_ns();
        while (woke.load() < t0) std::this_thread::sleep_for(std::chrono::microseconds(50));
        call.push_back(static_cast<double>(t1 - t0) / 1e3);
        lat.push_back(static_cast<double>(woke.load() - t0) / 1e3);
      }
      std::printf(
          "wake (eventfd -> poll, CPU %d -> %d, wakee %s), PM QoS CPU latency 0 %s: write() %s; "
          "woken thread running %s\n",
          c0, c1, rt ? "SCHED_FIFO" : "SCHED_OTHER", held ? "held" : "not held",
          stats(call).c_str(), stats(lat).c_str());
      stop = true;
      const uint64_t one = 1;
      (void)!write(efd, &one, sizeof(one));
    });
    w.join();
    t.join();
    close(efd);
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"pinarrayd benchmarks (see docs/bench/daemon.md)"};
  bool no_rt = false;
  std::string only = "all";
  int plans = 500, runs = 1;
  app.add_flag("--no-realtime", no_rt, "no SCHED_FIFO / mlockall for the sending thread");
  bool no_qos = false;
  app.add_flag("--no-cpu-latency", no_qos, "do not hold the PM QoS CPU latency at 0 us");
  app.add_option("--only", only,
                 "period | latency | throughput | plan-cost | wake | big-plans | all")
      ->check(CLI::IsMember(
          {"period", "latency", "throughput", "plan-cost", "wake", "big-plans", "all"}));
  app.add_option("--plans", plans, "plans per latency run")->check(CLI::Range(10, 100000));
  app.add_option("--runs", runs, "latency runs")->check(CLI::Range(1, 100));
  int daemon_cpu = -1;
  app.add_option("--daemon-cpu", daemon_cpu, "latency: run the daemons' threads on this CPU")
      ->check(CLI::Range(0, CPU_SETSIZE - 1));
  std::string variants = "sender";
  app.add_option("--variants", variants,
                 "latency: sender (LCM on the sending thread), thread (LCM thread + hand-off), "
                 "both (side by side in one run)")
      ->check(CLI::IsMember({"sender", "thread", "both"}));
  CLI11_PARSE(app, argc, argv);
  const bool rt = !no_rt, qos = !no_qos;
  if (only == "all" || only == "period") {
    period_bench(0.005, 1000, rt, qos);
    period_bench(0.001, 5000, rt, qos);
  }
  if (only == "all" || only == "latency") {
    for (int r = 1; r <= runs; ++r) latency_bench(plans, rt, qos, r, variants, daemon_cpu);
  }
  if (only == "plan-cost") plan_cost_bench();
  if (only == "big-plans") big_plans_bench(rt, qos, runs);
  if (only == "wake") wake_bench(rt);
  if (only == "all" || only == "throughput") {
    throughput_bench(500000, 2.0, rt, qos);
    throughput_bench(1000000, 2.0, rt, qos);
  }
  return 0;
}
