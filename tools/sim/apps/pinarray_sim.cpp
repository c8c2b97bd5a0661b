// pinarray-sim: simulated modules (firmware logic + motor model) on in-process buses or SocketCAN.
//
//   --bus sim        N modules on ceil(N / 110) simulated buses; plans arrive over LCM (plan_t on
//                    PINARRAY_PLAN, like pinarrayd) and go out one frame per T_msg on every bus;
//                    real time (--speed 1), faster (--speed 10) or as fast as possible (0).
//   --bus socketcan  the modules sit on real interfaces (-i vcan0[,vcan1,...], one bus each): a
//                    hardware-in-the-loop stand-in for missing modules, driven by pinarrayd
//                    or anything else on the bus, in real time.
// Either way the array state goes out as array_state_t on PINARRAY_ARRAY at --rate Hz.
#include <CLI/CLI.hpp>      // CLI::App, CLI11_PARSE
#include <lcm/lcm-cpp.hpp>  // lcm::LCM

#include <atomic>    // std::atomic
#include <chrono>    // std::chrono
#include <csignal>   // std::signal
#include <cstdio>    // std::fprintf
#include <memory>    // std::unique_ptr
#include <mutex>     // std::mutex
#include <optional>  // std::optional
#include <sstream>   // std::stringstream
#include <string>    // std::string
#include <thread>    // std::this_thread::sleep_until
#include <vector>    // std::vector

#include "pinarray/plan_t.hpp"              // pinarray::plan_t
#include "pinarray/sim/array.hpp"           // SimArray
#include "pinarray/sim/lcm_state.hpp"       // make_array_state
#include "pinarray/sim/plan_runner.hpp"     // schedule_plan
#include "pinarray/sim/socketcan_port.hpp"  // SocketCanPort

using namespace pinarray::sim;

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) {
  g_stop = true;
}

int64_t wall_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

struct PlanInbox {
  void handle(const lcm::ReceiveBuffer*, const std::string&, const pinarray::plan_t* p) {
    latest = *p;
  }
  std::optional<pinarray::plan_t> latest;
};
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Simulated pinarray modules: Nano firmware logic + N20 motor model"};
  std::string bus = "sim", ifaces, url, prefix = "PINARRAY_";
  ArrayConfig cfg;
  double speed = 1.0, rate = 30.0, t_msg = 0.005, duration = 0.0;
  bool auto_home = false, verbose = false;
  app.add_option("--bus", bus, "sim (in-process buses) or socketcan")
      ->check(CLI::IsMember({"sim", "socketcan"}));
  app.add_option("-i,--interface", ifaces, "SocketCAN interfaces, comma separated (one bus each)");
  app.add_option("--rows", cfg.rows, "array rows")->check(CLI::Range(1, 256));
  app.add_option("--cols", cfg.cols, "array columns")->check(CLI::Range(1, 256));
  app.add_option("--buses", cfg.buses, "number of buses (0: as few as --max-per-bus allows)");
  app.add_option("--max-per-bus", cfg.max_per_bus, "modules per bus")->check(CLI::Range(1, 127));
  app.add_option("--bitrate", cfg.bitrate, "simulated bus bitrate");
  app.add_option("--seed", cfg.seed, "power-up positions and control-loop phases");
  app.add_option("--speed", speed, "simulated / wall time (sim bus; 0 = as fast as possible)");
  app.add_option("--t-msg", t_msg, "frame period for plans without their own (s)");
  app.add_option("--rate", rate, "array_state_t rate (Hz of simulated time; 0 = off)");
  app.add_option("--duration", duration, "stop after this many simulated seconds (0 = never)");
  app.add_option("--lcm-url", url, "LCM URL (default: LCM's own, honours LCM_DEFAULT_URL)");
  app.add_option("--prefix", prefix, "LCM channel prefix");
  app.add_flag("--auto-home", auto_home,
               "socketcan: enable and home the modules at start (as a previous host session "
               "would have); the sim bus always does");
  app.add_flag("-v,--verbose", verbose, "a status line every simulated second");
  CLI11_PARSE(app, argc, argv);

  std::vector<std::string> names;
  if (bus == "socketcan") {
    std::stringstream ss(ifaces);
    for (std::string s; std::getline(ss, s, ',');) {
      if (!s.empty()) names.push_back(s);
    }
    if (names.empty()) {
      std::fprintf(stderr, "pinarray-sim: --bus socketcan needs -i <interface>[,...]\n");
      return 2;
    }
    cfg.buses = static_cast<int>(names.size());
    speed = 1.0;
  }
  std::unique_ptr<SimArray> a;
  std::vector<std::unique_ptr<SocketCanPort>> ports;
  try {
    a = std::make_unique<SimArray>(cfg);
    if (bus == "socketcan" && a->buses() != static_cast<int>(names.size())) {
      throw std::runtime_error("N = " + std::to_string(a->size()) + " modules fill only " +
                               std::to_string(a->buses()) + " of the interfaces");
    }
    for (const std::string& n : names) ports.push_back(std::make_unique<SocketCanPort>(n));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pinarray-sim: %s\n", e.what());
    return 1;
  }
  lcm::LCM lc(url);
  if (!lc.good()) {
    std::fprintf(stderr, "pinarray-sim: LCM is not available (%s)\n", url.c_str());
    return 1;
  }
  PlanInbox inbox;
  if (bus == "sim") lc.subscribe(prefix + "PLAN", &PlanInbox::handle, &inbox);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::vector<SocketCanPort*> raw;
  for (auto& p : ports) raw.push_back(p.get());
  if (!raw.empty()) attach(*a, raw);
  std::fprintf(stderr, "pinarray-sim: %d modules (%dx%d) on %d %s bus(es)\n", a->size(), cfg.rows,
               cfg.cols, a->buses(), bus.c_str());
  if (bus == "sim" || auto_home) {
    pa_msg m{};
    m.node = PA_NODE_ALL;
    for (uint8_t k : {uint8_t{PA_K_CTL_ENABLE}, uint8_t{PA_K_CTL_HOME}}) {
      m.kind = k;
      pa_frame f;
      pa_encode(&m, &f, nullptr);
      for (int b = 0; b < a->buses(); ++b) a->inject(b, f);
    }
  }

  const int64_t dt = static_cast<int64_t>(cfg.dt_s * 1e9);
  const int64_t pub_every = rate > 0 ? static_cast<int64_t>(1e9 / rate) : 0;
  int64_t next_pub = 0, next_log = 1000 * kMs;
  const auto w0 = std::chrono::steady_clock::now();
  int64_t plans = 0, rejected = 0;
  while (!g_stop && (duration <= 0 || a->now_ns() < static_cast<int64_t>(duration * 1e9))) {
    lc.handleTimeout(0);
    if (inbox.latest) {
      try {
        a->cancel_pending();  // latest plan wins
        const PlanSchedule s = schedule_plan(*a, *inbox.latest, a->now_ns() + dt, t_msg);
        ++plans;
        if (verbose)
          std::fprintf(stderr, "plan %lld: %d frames\n",
                       static_cast<long long>(inbox.latest->plan_id), s.frames);
      } catch (const std::exception& e) {
        ++rejected;
        std::fprintf(stderr, "pinarray-sim: plan %lld rejected: %s\n",
                     static_cast<long long>(inbox.latest->plan_id), e.what());
      }
      inbox.latest.reset();
    }
    // Frames from the real bus(es) reach the modules before the step (<= 1 ms late).
    if (!raw.empty()) {
      hil_step(*a, raw);
    } else {
      a->run_until(a->now_ns() + dt);
    }
    if (pub_every && a->now_ns() >= next_pub) {
      const pinarray::array_state_t s = make_array_state(*a, wall_us());
      lc.publish(prefix + "ARRAY", &s);
      next_pub = a->now_ns() + pub_every;
    }
    if (verbose && a->now_ns() >= next_log) {
      int homed = 0;
      for (int n = 0; n < a->size(); ++n) homed += a->module(n).homed() ? 1 : 0;
      std::fprintf(stderr, "t=%.1f s homed %d/%d plans %lld rejected %lld frames %lld\n",
                   static_cast<double>(a->now_ns()) / 1e9, homed, a->size(),
                   static_cast<long long>(plans), static_cast<long long>(rejected),
                   static_cast<long long>(a->frames_delivered()));
      next_log += 1000 * kMs;
    }
    if (speed > 0) {
      std::this_thread::sleep_until(w0 + std::chrono::nanoseconds(static_cast<int64_t>(
                                             static_cast<double>(a->now_ns()) / speed)));
    }
  }
  long long fails = 0;
  for (auto& p : ports) fails += p->send_failures();
  std::fprintf(stderr,
               "pinarray-sim: stopped at t=%.3f s, %lld plans, %lld rejected, %lld send failures\n",
               static_cast<double>(a->now_ns()) / 1e9, static_cast<long long>(plans),
               static_cast<long long>(rejected), fails);
  return 0;
}
