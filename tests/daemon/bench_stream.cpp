// Benchmark: shape request -> the plan's first frame on the bus, the plan sent whole vs streamed
// (plan_t.more), through PlanService -> LCM UDP multicast -> pinarrayd on its simulated bus, at
// 64 x 64 (the daemon holds 110 modules of the array; every term is broadcast). Prints a
// Markdown table of medians over the repetitions, both modes interleaved in one run.
//   bench_stream [--reps N] [--terms K]
#include <CLI/CLI.hpp>  // CLI::App, CLI11_PARSE
#include <unistd.h>     // getpid

#include <algorithm>  // std::sort
#include <atomic>     // std::atomic
#include <chrono>     // std::chrono::milliseconds
#include <cstdio>     // std::printf
#include <fstream>    // std::ifstream (load average)
#include <string>     // std::string
#include <thread>     // std::thread
#include <vector>     // std::vector

#include "daemon.hpp"                     // Daemon
#include "pinarray/planners/mp.hpp"       // set_mp_threads, mp_threads
#include "pinarray/planners/plan_io.hpp"  // PlanService
#include "pinarray/planners/planner.hpp"  // plan, Options
#include "pinarray/planners/shape.hpp"    // named_heights
#include "pinarray/shape_request_t.hpp"   // pinarray::shape_request_t

using namespace pinarrayd;
namespace pp = pinarray::planners;

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  if (v.empty()) return 0;
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

bool wait_for(Daemon& d, int64_t id, int ms) {
  for (int i = 0; i < ms * 10; ++i) {
    if (d.counters().last_plan_id == id) return true;
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"request -> first frame on the bus: whole vs streamed plans (64x64)"};
  int reps = 15, terms = 200;
  bool realtime = false;
  app.add_option("--reps", reps, "repetitions per method and mode");
  app.add_option("--terms", terms, "terms per plan");
  app.add_flag("--realtime", realtime,
               "SCHED_FIFO for the daemon's sending thread (as pinarrayd runs), when permitted");
  CLI11_PARSE(app, argc, argv);

  Config cfg;
  cfg.bus = "sim";
  cfg.lcm_url = "udpm://239.255.76.67:" + std::to_string(24000 + getpid() % 30000) + "?ttl=0";
  cfg.realtime = realtime;
  cfg.t_msg_s = 0.0002;  // the shortest period: a plan drains quickly between repetitions
  cfg.bitrate = 1000000;
  cfg.sim_tau_s = 0.005;
  cfg.layout = Layout::window(64, 64, 1 + 32 * 64, 110);
  if (const std::string e = finish_config(&cfg); !e.empty()) {
    std::fprintf(stderr, "config: %s\n", e.c_str());
    return 1;
  }
  Daemon d(cfg);
  if (const std::string e = d.start(); !e.empty()) {
    std::fprintf(stderr, "daemon: %s\n", e.c_str());
    return 1;
  }
  std::atomic<bool> stop{false};
  std::thread loop([&] { d.run(stop); });
  lcm::LCM lc(cfg.lcm_url);
  pp::PlanService svc(lc, cfg.plan_channel_name(), "BENCH_STREAM_SHAPE_UNUSED");

  pinarray::shape_request_t r;
  r.utime = 0;
  r.version = pinarray::shape_request_t::VERSION;
  r.rows = 64;
  r.cols = 64;
  r.num_heights = 64 * 64;
  const Eigen::VectorXd z = pp::named_heights("parabola", 64, 64);
  r.heights.assign(z.data(), z.data() + z.size());
  r.normalization = pinarray::shape_request_t::NORM_PAPER;
  r.max_terms = static_cast<int16_t>(terms);
  r.target_error = 0;
  r.display = pinarray::plan_t::DISPLAY_PROGRESSIVE;

  std::string load;
  std::getline(std::ifstream("/proc/loadavg"), load);
  std::printf("load average at start: %s\n\n", load.c_str());
  std::printf("medians of %d repetitions, whole and streamed interleaved\n\n", reps);
  std::printf(
      "| method | mode | request -> first plan_t published | request -> first frame on "
      "the bus | request -> plan done | parts |\n|---|---|---|---|---|---|\n");
  int64_t id = 1000;
  for (const char* method : {"mp2d", "mp"}) {
    r.method = method;
    std::vector<double> first[2], done[2], pub[2];
    int parts[2] = {0, 0};
    for (int k = 0; k < reps; ++k) {
      for (int mode = 0; mode < 2; ++mode) {  // 0 whole, 1 streamed, interleaved
        svc.set_streaming(mode == 1);
        r.request_id = ++id;
        // Let the previous plan drain (the bus idles), so each first frame goes at once.
        while (d.scheduler().counters().queue_depth > 0)
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        const int64_t t0 = real_ns() / 1000;
        if (!svc.handle(r)) {
          std::fprintf(stderr, "plan failed: %s\n", svc.last_error().c_str());
          return 1;
        }
        const int64_t t1 = real_ns() / 1000;
        if (!wait_for(d, id, 3000)) {
          std::fprintf(stderr, "plan %lld never reached the bus (%s)\n", static_cast<long long>(id),
                       d.counters().last_reject_reason.c_str());
          return 1;
        }
        first[mode].push_back(static_cast<double>(d.counters().last_plan_first_frame_utime - t0));
        done[mode].push_back(static_cast<double>(t1 - t0));
        pub[mode].push_back(static_cast<double>(svc.last_first_publish_utime() - t0));
        parts[mode] = svc.last_parts();
      }
    }
    for (int mode = 0; mode < 2; ++mode) {
      std::printf("| %s | %s | %.2f ms | %.2f ms | %.1f ms | %d |\n", method,
                  mode ? "streamed" : "whole", median(pub[mode]) / 1000.0,
                  median(first[mode]) / 1000.0, median(done[mode]) / 1000.0, parts[mode]);
    }
    std::printf("| %s | whole / streamed | | %.0fx | | |\n", method,
                median(first[0]) / std::max(1.0, median(first[1])));
  }
  // Where the first frame's time goes in the planner alone (no LCM, no daemon): plan() with
  // Options::on_frame, from the call to the first frame, warm (the size's tables built).
  std::printf("\nplanner alone, plan() -> first frame (median of %d):\n\n", reps);
  std::printf(
      "| method | pursuit, %d threads | no pursuit | pursuit, 1 thread |\n|---|---|---|---|\n",
      pp::mp_threads());
  const pp::Shape shape = pp::normalize(z, 64, 64, pp::Normalization::Paper, "parabola");
  const int threads = pp::mp_threads();
  for (pp::Method m : {pp::Method::Mp2d, pp::Method::Mp}) {
    double col[3];
    for (int variant = 0; variant < 3; ++variant) {
      pp::set_mp_threads(variant == 2 ? 1 : threads);
      pp::Options o;
      o.max_terms = terms;
      o.pursuit = variant != 1;
      std::vector<double> t;
      for (int k = 0; k < reps; ++k) {
        const auto t0 = std::chrono::steady_clock::now();
        std::chrono::steady_clock::time_point first{};
        bool seen = false;
        o.on_frame = [&](const pa_msg&) {
          if (!seen) first = std::chrono::steady_clock::now();
          seen = true;
        };
        (void)pp::plan(shape, m, o);
        t.push_back(std::chrono::duration<double, std::micro>(first - t0).count());
      }
      col[variant] = median(t);
    }
    pp::set_mp_threads(threads);
    std::printf("| %s | %.0f us | %.0f us | %.0f us |\n", pp::method_name(m), col[0], col[1],
                col[2]);
  }
  std::getline(std::ifstream("/proc/loadavg"), load);
  std::printf("\nload average at end: %s\n", load.c_str());
  std::printf("daemon sending thread: %s\n",
              realtime ? (d.scheduler().counters().realtime ? "SCHED_FIFO" : "SCHED_FIFO refused")
                       : "SCHED_OTHER");

  stop = true;
  loop.join();
  return 0;
}
