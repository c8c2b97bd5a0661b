// pinarray-delay: the paper's delay experiments (binary refresh, traveling wave) on the simulator.
#include <CLI/CLI.hpp>  // CLI::App, CLI11_PARSE

#include <cstdio>    // std::fprintf
#include <cstdlib>   // std::getenv
#include <iostream>  // std::cout
#include <string>    // std::string
#include <vector>    // std::vector

#include "pinarray/experiments/report_file.hpp"  // write_report
#include "pinarray/experiments/delay.hpp"        // run_delay_experiment, to_json, to_table

using namespace pinarray::experiments;

int main(int argc, char** argv) {
  CLI::App app{"The paper's delay experiments (Fig. 4(c), Fig. 6(c)) on the simulated array"};
  std::string experiment = "both", report = "table", json_path, plot_path;
  std::vector<int> n_binary{1, 2, 4, 6, 8, 10, 12, 14, 16};
  std::vector<int> n_wave{2, 4, 8, 16};
  std::vector<double> t_msg_ms{5, 10, 15, 20};
  std::vector<std::string> methods{"sequential", "broadcast"};
  DelayOptions o;
  bool scale = false, quiet = false;
  app.add_option("--experiment", experiment, "binary, wave or both")
      ->check(CLI::IsMember({"binary", "wave", "both"}));
  app.add_option("--n-binary", n_binary, "array sizes for the binary refresh");
  app.add_option("--n-wave", n_wave, "array sizes for the traveling wave");
  app.add_option("--t-msg-ms", t_msg_ms, "message periods of the binary refresh (the wave uses 5)");
  app.add_option("--methods", methods,
                 "sequential, broadcast, latched (binary: setpoints, then one LATCH on all buses)")
      ->check(CLI::IsMember({"sequential", "broadcast", "latched"}));
  std::string backend = "sim";
  app.add_option("--backend", backend,
                 "sim: the in-process simulator (N20 motors, simulated time); daemons: one "
                 "pinarrayd per bus, one plan with a shared start, real time")
      ->check(CLI::IsMember({"sim", "daemons"}));
  app.add_option("--pinarrayd", o.pinarrayd, "daemons: the pinarrayd binary");
  bool daemons_no_rt = false;
  app.add_flag("--daemons-no-realtime", daemons_no_rt,
               "daemons: no SCHED_FIFO in the daemons (they catch up after misses)");
  app.add_flag("--scale", scale,
               "wave up to 4,096 modules over up to 38 buses (sequential while tau < 0.8 T)");
  app.add_option("--cycles", o.cycles, "binary: 0 -> 1 -> 0 refresh cycles per point");
  app.add_option("--windows", o.windows, "wave: periods measured per point (one delay each)");
  app.add_option("--period-s", o.wave_period_s, "wave period T");
  app.add_option("--max-per-bus", o.max_per_bus, "modules per CAN bus")->check(CLI::Range(1, 127));
  app.add_option("--seed", o.seed, "power-up positions and control-loop phases");
  app.add_option("--report", report, "table or json on stdout")
      ->check(CLI::IsMember({"table", "json"}));
  app.add_option("--json", json_path, "also write the JSON report here");
  app.add_option("--plot", plot_path, "write a PNG plot (measured points, predicted lines)");
  app.add_flag("-q,--quiet", quiet, "no progress on stderr");
  CLI11_PARSE(app, argc, argv);
  if (scale) n_wave = {2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096};

  std::vector<SendMethod> ms;
  for (const std::string& m : methods) {
    ms.push_back(m == "broadcast" ? SendMethod::Broadcast
                 : m == "latched" ? SendMethod::Latched
                                  : SendMethod::Sequential);
  }
  o.backend = backend == "daemons" ? Backend::Daemons : Backend::InProcess;
  if (daemons_no_rt) o.daemons_realtime = false;
  o.methods = ms;
  const Progress prog = [&](const std::string& what, int done, int total) {
    if (!quiet) std::fprintf(stderr, "[%3d/%3d] %s\n", done, total, what.c_str());
  };
  nlohmann::json all = nlohmann::json::array();
  std::string tables;
  try {
    if (experiment != "wave") {
      DelayOptions b = o;
      b.kind = DelayKind::Binary;
      b.n_list = n_binary;
      b.t_msg_s.clear();
      for (double t : t_msg_ms) b.t_msg_s.push_back(t * 1e-3);
      const DelayResult r = run_delay_experiment(b, prog);
      all.push_back(to_json(r));
      tables += to_table(r) + "\n";
    }
    if (experiment != "binary") {
      DelayOptions w = o;
      w.kind = DelayKind::Wave;
      w.n_list = n_wave;
      w.t_msg_s = {0.005};
      const DelayResult r = run_delay_experiment(w, prog);
      all.push_back(to_json(r));
      tables += to_table(r);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pinarray-delay: %s\n", e.what());
    return 1;
  }
  if (report == "json") {
    std::cout << all.dump(2) << "\n";
  } else {
    std::cout << tables;
  }
  if (!json_path.empty() || !plot_path.empty()) {
    const char* sc = std::getenv("PINARRAY_DELAY_PLOT_SCRIPT");
    const std::string err = write_report(all, json_path.empty() ? plot_path + ".json" : json_path,
                                         plot_path, sc ? sc : PINARRAY_DELAY_PLOT_DEFAULT);
    if (!err.empty()) {
      std::fprintf(stderr, "pinarray-delay: %s\n", err.c_str());
      return 1;
    }
  }
  return 0;
}
