// pinarray-demo: the README's main job — the paper's results regenerated end to end on the
// daemon's embedded simulated array (shape characterization) and the array simulator (delays).
#include <CLI/CLI.hpp>  // CLI::App, CLI11_PARSE

#include <sys/stat.h>  // mkdir

#include <cmath>      // std::sqrt, std::isnan
#include <cstdio>     // std::printf, std::fflush
#include <exception>  // std::exception
#include <string>     // std::string
#include <vector>     // std::vector

#include <nlohmann/json.hpp>  // nlohmann::json

#include "daemon_session.hpp"                    // DaemonSession
#include "delay_section.hpp"                     // run_delay_section
#include "pinarray/experiments/report_file.hpp"  // write_report
#include "pinarray/planners/planner.hpp"         // plan, Method, messages_to
#include "pinarray/planners/report.hpp"          // report_json
#include "pinarray/planners/shape.hpp"           // named_heights, normalize
#include "pinarray/protocol.h"                   // PA_LAYOUT_HASH

namespace pp = pinarray::planners;

namespace {

// One shape x method run on the daemon: what the planner predicted and what the array did.
struct ShapeRun {
  std::string shape, method;
  int frames = 0;
  int to20 = -1, to5 = -1;  // messages to 20 % / 5 % displayed error (prediction)
  double predicted = 0;     // displayed relative error after all messages (prediction)
  double measured = 0;      // from the simulated actuators' positions after settling
  bool exact = false;       // every module's target == the planner's prediction, bit for bit
  bool settled = false;
};

pinarray::plan_t to_lcm(const pp::Plan& p, int64_t id) {
  pinarray::plan_t m{};
  m.version = pinarray::plan_t::VERSION;
  m.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
  m.first_item = 0;  // a whole plan, not a streamed part
  m.more = false;
  m.plan_id = id;
  m.source = std::string("pinarray-demo ") + pp::method_name(p.method);
  m.display = pinarray::plan_t::DISPLAY_PROGRESSIVE;
  m.clear_first = true;  // every run starts from the level array, as in the paper
  m.rows = static_cast<int16_t>(p.rows);
  m.cols = static_cast<int16_t>(p.cols);
  m.t_msg_s = 0;
  for (const pa_msg& it : p.items) {
    pinarray::plan_item_t item{};
    item.kind = it.kind;
    item.node = it.node;
    item.replace = it.replace != 0;
    for (int i = 0; i < PA_MAX_FIELDS; ++i) item.field[i] = it.f[i];
    m.items.push_back(item);
  }
  m.num_items = static_cast<int32_t>(m.items.size());
  return m;
}

ShapeRun run_one(pinarray::demo::DaemonSession& d, const pp::Shape& s, pp::Method method,
                 int64_t id) {
  ShapeRun r;
  r.shape = s.name;
  r.method = pp::method_name(method);
  pp::Options o;
  o.max_terms = s.size();
  const pp::Plan p = pp::plan(s, method, o);
  r.frames = static_cast<int>(p.items.size());
  r.to20 = pp::messages_to(p.errors_quantized, 0.20);
  r.to5 = pp::messages_to(p.errors_quantized, 0.05);
  r.predicted = p.errors_quantized.back();
  d.send(to_lcm(p, id));
  r.settled = d.wait_settled(id, 2e-4, 20.0);
  const auto& a = d.array();
  double num = 0, den = 0;
  r.exact = true;
  for (int i = 0; i < s.size(); ++i) {
    // The module shows level + accumulator, clamped to the stroke: the planner's prediction.
    int32_t t = 32768 + p.displayed_hu[static_cast<size_t>(i)];
    t = t < 0 ? 0 : (t > 65535 ? 65535 : t);
    if (static_cast<float>(t / 65536.0) != a->target[static_cast<size_t>(i)]) r.exact = false;
    const double shown = a->position[static_cast<size_t>(i)] - 0.5;
    num += (s.f[i] - shown) * (s.f[i] - shown);
    den += s.f[i] * s.f[i];
  }
  r.measured = den > 0 ? std::sqrt(num / den) : 0;
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "pinarray demo: the paper's shape characterization on pinarrayd's simulated array, "
      "and its delay experiments on the array simulator"};
  int rows = 4, cols = 4;
  std::string out = "out", daemon = PINARRAY_DAEMON_PATH;
  double t_msg = 0.005;
  bool quick = false, check = false;
  app.add_option("--rows", rows, "array rows")->check(CLI::Range(1, 11));
  app.add_option("--cols", cols, "array columns")->check(CLI::Range(1, 11));
  app.add_option("--out", out, "folder for the JSON reports and PNG figures");
  app.add_option("--daemon", daemon, "pinarrayd to start");
  app.add_option("--t-msg", t_msg, "frame period T_msg in seconds");
  app.add_flag("--quick", quick, "fewer delay points (for tests)");
  app.add_flag("--check", check,
               "exit 1 unless every displayed shape equals the prediction bit for bit and "
               "the delay results agree with the paper's predictions");
  CLI11_PARSE(app, argc, argv);
  mkdir(out.c_str(), 0755);

  const std::vector<std::string> shapes = {"identity", "plane", "parabola",
                                           "checkers", "peak",  "random"};
  const std::vector<pp::Method> methods = {
      pp::Method::Sequential, pp::Method::Dct1d, pp::Method::Dct2d, pp::Method::Mp,
      pp::Method::Mp2d,       pp::Method::Omp,   pp::Method::Rbf};
  bool ok = true;
  std::printf("pinarray demo: %dx%d array, T_msg %.0f ms\n\n", rows, cols, t_msg * 1e3);
  std::printf("[1/2] shape characterization (paper Fig. 5) on pinarrayd --bus sim\n");
  std::fflush(stdout);
  std::vector<ShapeRun> runs;
  nlohmann::json report;
  try {
    pinarray::demo::DaemonSession d(daemon, rows, cols, t_msg);
    std::printf("      daemon up on %s\n", d.url().c_str());
    int64_t id = 1;
    for (const std::string& name : shapes) {
      const pp::Shape s = pp::normalize(pp::named_heights(name, rows, cols), rows, cols,
                                        pp::Normalization::Paper, name);
      std::vector<pp::Plan> plans;
      for (pp::Method m : methods) {
        std::printf("      %-9s %-10s ...", name.c_str(), pp::method_name(m));
        std::fflush(stdout);
        runs.push_back(run_one(d, s, m, id++));
        const ShapeRun& r = runs.back();
        std::printf(" %2d frames, measured %.4f%s\n", r.frames, r.measured,
                    r.exact ? "" : "  (display differs from the prediction!)");
        pp::Options o;
        o.max_terms = s.size();
        plans.push_back(pp::plan(s, m, o));
        ok = ok && r.exact && r.settled;
      }
      report[name] = pp::report_json(s, "paper", plans);
      const std::string err =
          pinarray::experiments::write_report(report[name], out + "/shape-" + name + ".json",
                                              out + "/fig5-" + name + ".png", PINARRAY_PLOT_SCRIPT);
      if (!err.empty()) std::printf("      (%s)\n", err.c_str());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pinarray-demo: %s\n", e.what());
    return 2;
  }

  std::printf(
      "\n  messages to 20 %% / 5 %% relative error (displayed, predicted bit-exact), "
      "final error predicted vs measured on the simulated actuators\n\n");
  std::printf("  %-9s", "shape");
  for (pp::Method m : methods) std::printf(" %-12s", pp::method_name(m));
  std::printf("\n");
  for (const std::string& name : shapes) {
    std::printf("  %-9s", name.c_str());
    for (const ShapeRun& r : runs)
      if (r.shape == name) std::printf(" %3d / %-6d", r.to20, r.to5);
    std::printf("\n  %-9s", "  final");
    for (const ShapeRun& r : runs)
      if (r.shape == name) std::printf(" %.3f %.3f ", r.predicted, r.measured);
    std::printf("\n");
  }
  int exact = 0;
  for (const ShapeRun& r : runs) exact += r.exact ? 1 : 0;
  std::printf(
      "\n  displayed targets equal to the planners' prediction bit for bit: %d of %zu "
      "runs\n  figures: %s/fig5-<shape>.png\n\n",
      exact, runs.size(), out.c_str());

  std::printf(
      "[2/2] delay experiments (paper Fig. 4 and 6) on the array simulator, then on one "
      "pinarrayd per bus\n");
  std::fflush(stdout);
  ok = pinarray::demo::run_delay_section(out, quick) && ok;
  std::printf("\npinarray demo: %s\n", ok ? "done" : "done, with differences (see above)");
  return (check && !ok) ? 1 : 0;
}
