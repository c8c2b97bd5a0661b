// Delay experiments of the demo, through the experiments library (firmware logic + motor model).
#include "delay_section.hpp"

#include <cmath>   // std::fabs
#include <cstdio>  // std::printf
#include <vector>  // std::vector

#include <nlohmann/json.hpp>  // nlohmann::json

#include "pinarray/experiments/delay.hpp"        // run_delay_experiment, to_table, to_json
#include "pinarray/experiments/report_file.hpp"  // write_report

namespace pinarray::demo {

namespace ex = pinarray::experiments;

namespace {

constexpr double kPidPeriod = 0.016;  // the modules' control period (62.5 Hz)

// Does one measured point agree with the paper's prediction?
bool agrees(const ex::DelayPoint& p) {
  if (!p.measured) return true;  // not measurable (documented in p.note), not a disagreement
  if (p.kind == ex::DelayKind::Binary) {
    if (p.method == ex::SendMethod::Broadcast) return std::fabs(p.tau_s) <= 0.001;
    // Daemons: each bus's LATCH at the shared slot, within its daemon's wake-up jitter.
    if (p.method == ex::SendMethod::Latched) return std::fabs(p.tau_s) <= 0.005;
    return std::fabs(p.tau_s - p.predicted_s) <= 0.05 * p.predicted_s + 0.001;
  }
  const double tau = p.tau_phase_s;
  if (p.method == ex::SendMethod::Broadcast) return std::fabs(tau - p.predicted_s) <= kPidPeriod;
  return std::fabs(tau - p.predicted_s) <= 0.05 * p.predicted_s;
}

}  // namespace

bool run_delay_section(const std::string& out, bool quick) {
  const ex::Progress progress = [](const std::string& what, int done, int total) {
    if (done >= total) return;  // the closing "done" call
    std::printf("      [%2d/%2d] %s\n", done + 1, total, what.c_str());
    std::fflush(stdout);
  };
  nlohmann::json all = nlohmann::json::array();
  bool ok = true;

  ex::DelayOptions b;
  b.kind = ex::DelayKind::Binary;
  b.n_list = quick ? std::vector<int>{1, 4, 16} : std::vector<int>{1, 2, 4, 6, 8, 10, 12, 14, 16};
  b.t_msg_s =
      quick ? std::vector<double>{0.005, 0.020} : std::vector<double>{0.005, 0.010, 0.015, 0.020};
  if (quick) b.cycles = 6;
  const ex::DelayResult rb = ex::run_delay_experiment(b, progress);
  std::printf("\n%s\n", ex::to_table(rb).c_str());
  all.push_back(ex::to_json(rb));

  ex::DelayOptions w;
  w.kind = ex::DelayKind::Wave;
  w.n_list = quick ? std::vector<int>{2, 16} : std::vector<int>{2, 4, 8, 16, 64, 256, 1024, 4096};
  w.t_msg_s = {0.005};
  if (quick) w.windows = 3;
  const ex::DelayResult rw = ex::run_delay_experiment(w, progress);
  std::printf("\n%s\n", ex::to_table(rw).c_str());
  all.push_back(ex::to_json(rw));

  // The array split over CAN buses of at most 110 modules, one pinarrayd each, all driven by
  // one plan over LCM with a shared start: 4,096 modules on 38 daemons, in real time.
  std::vector<ex::DelayResult> fleet;
  if (!quick) {
    ex::DelayOptions fw = w;
    fw.backend = ex::Backend::Daemons;
    fw.methods = {ex::SendMethod::Broadcast};
    fw.n_list = {16, 4096};
    fw.windows = 2;
    fleet.push_back(ex::run_delay_experiment(fw, progress));
    ex::DelayOptions fb = b;
    fb.backend = ex::Backend::Daemons;
    fb.methods = {ex::SendMethod::Latched, ex::SendMethod::Sequential};
    fb.n_list = {4096};
    fb.t_msg_s = {0.001};
    fb.cycles = 1;
    fleet.push_back(ex::run_delay_experiment(fb, progress));
    for (const ex::DelayResult& r : fleet) {
      std::printf("\n%s\n", ex::to_table(r).c_str());
      all.push_back(ex::to_json(r));
    }
  }
  std::vector<const ex::DelayResult*> results{&rb, &rw};
  for (const ex::DelayResult& r : fleet) results.push_back(&r);
  for (const ex::DelayResult* r : results) {
    for (const ex::DelayPoint& p : r->points) {
      if (!agrees(p)) {
        ok = false;
        std::printf("      differs: %s %s N=%d T_msg=%.0f ms tau %.4f s, predicted %.4f s\n",
                    ex::kind_name(p.kind), ex::method_name(p.method), p.n, p.t_msg_s * 1e3,
                    p.kind == ex::DelayKind::Wave ? p.tau_phase_s : p.tau_s, p.predicted_s);
      }
    }
  }
  const std::string js = out + "/delay.json";
  const std::string err = ex::write_report(all, js, out + "/delay.png", PINARRAY_DELAY_PLOT_SCRIPT);
  if (!err.empty()) std::printf("      (%s)\n", err.c_str());
  std::printf("  figures: %s/delay.png, data: %s\n", out.c_str(), js.c_str());
  return ok;
}

}  // namespace pinarray::demo
