// Shape characterization: plan with pinarray_planners, display on SimArray, scan after each term.
#include "pinarray/experiments/shape_char.hpp"

#include <algorithm>  // std::max, std::clamp
#include <chrono>     // std::chrono::steady_clock
#include <cmath>      // std::abs, std::sqrt, std::llround
#include <cstdio>     // std::snprintf
#include <sstream>    // std::ostringstream

#include "pinarray/planners/planner.hpp"  // plan, parse_method, Plan
#include "pinarray/planners/predict.hpp"  // Predictor
#include "pinarray/planners/shape.hpp"    // named_heights, normalize
#include "pinarray/sim/array.hpp"         // SimArray

namespace pinarray::experiments {

namespace pl = pinarray::planners;

namespace {
double rel_error(const Eigen::VectorXd& f, const Eigen::VectorXd& h) {
  const double nf = f.norm();
  return nf > 0 ? (f - h).norm() / nf : 0.0;
}
}  // namespace

ShapeRun run_shape(const ShapeOptions& o, const std::string& shape, const std::string& method) {
  const auto w0 = std::chrono::steady_clock::now();
  ShapeRun r;
  r.shape = shape;
  r.method = method;
  const pl::Shape s = pl::normalize(pl::named_heights(shape, o.rows, o.cols, o.seed), o.rows,
                                    o.cols, pl::parse_normalization(o.normalization), shape);
  pl::Options po;
  po.max_terms = o.max_terms;
  po.t_msg_s = o.t_msg_s;
  const pl::Plan p = pl::plan(s, pl::parse_method(method), po);
  r.messages = static_cast<int>(p.items.size());
  r.err_float = p.errors;
  r.err_quantized = p.errors_quantized;

  sim::ArrayConfig cfg;
  cfg.rows = o.rows;
  cfg.cols = o.cols;
  cfg.seed = o.seed;
  cfg.max_per_bus = o.max_per_bus;
  sim::SimArray a(cfg);
  a.boot(1.0);
  const int n = a.size();
  const double stroke = cfg.motor.stroke_mm;
  Eigen::VectorXd base(n), h(n);
  for (int i = 0; i < n; ++i) base(i) = a.module(i).actuator().position_mm();
  auto scan = [&]() {
    for (int i = 0; i < n; ++i) h(i) = (a.module(i).actuator().position_mm() - base(i)) / stroke;
    return rel_error(s.f, h);
  };
  r.err_measured.push_back(scan());
  pl::Predictor pred(o.rows, o.cols);
  const int64_t settle = static_cast<int64_t>(std::llround(o.settle_s * 1000.0)) * sim::kMs;
  for (size_t k = 0; k < p.items.size(); ++k) {
    pa_msg m = p.items[k];
    int bus = -1;
    if (m.kind == PA_K_SETPOINT) {
      // The planner addresses raster module item_module[k]; the array places it on a bus.
      const int mod = k < p.item_module.size() ? p.item_module[k] : static_cast<int>(m.node) - 1;
      const sim::Placement place = a.placement(mod);
      bus = place.bus;
      m.node = place.node;
    }
    a.send(bus, m, a.now_ns());
    pred.apply(p.items[k]);
    a.run_until(a.now_ns() + settle);
    r.err_measured.push_back(scan());
  }
  // The module shows level + accumulator clamped to its limits (pa_core_target).
  double dev = 0;
  for (int i = 0; i < n; ++i) {
    const int32_t level = a.module(i).logic().core.level;
    const int64_t target =
        std::clamp<int64_t>(int64_t{level} + pred.acc()[static_cast<size_t>(i)], 0, 65535);
    const double shown = static_cast<double>(target - level) / 65536.0;
    dev = std::max(dev, std::abs(h(i) - shown));
  }
  r.final_max_dev = dev;
  r.final_err_gap =
      r.err_quantized.empty() ? 0.0 : std::abs(r.err_measured.back() - r.err_quantized.back());
  r.sim_s = static_cast<double>(a.now_ns()) / 1e9;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  return r;
}

ShapeResult run_shape_characterization(const ShapeOptions& o, const Progress& progress) {
  ShapeResult res;
  res.options = o;
  const int total = static_cast<int>(o.shapes.size() * o.methods.size());
  int done = 0;
  for (const std::string& s : o.shapes) {
    for (const std::string& m : o.methods) {
      if (progress) progress("shape " + s + " method " + m, done, total);
      res.runs.push_back(run_shape(o, s, m));
      ++done;
    }
  }
  if (progress) progress("done", done, total);
  return res;
}

nlohmann::json to_json(const ShapeResult& r) {
  nlohmann::json j;
  j["experiment"] = "shapes";
  j["options"] = {{"rows", r.options.rows},
                  {"cols", r.options.cols},
                  {"settle_s", r.options.settle_s},
                  {"t_msg_s", r.options.t_msg_s},
                  {"seed", r.options.seed},
                  {"max_terms", r.options.max_terms},
                  {"normalization", r.options.normalization}};
  j["runs"] = nlohmann::json::array();
  for (const ShapeRun& s : r.runs) {
    j["runs"].push_back({{"shape", s.shape},
                         {"method", s.method},
                         {"messages", s.messages},
                         {"err_float", s.err_float},
                         {"err_quantized", s.err_quantized},
                         {"err_measured", s.err_measured},
                         {"final_max_dev_stroke", s.final_max_dev},
                         {"final_err_gap", s.final_err_gap},
                         {"sim_s", s.sim_s},
                         {"wall_s", s.wall_s}});
  }
  return j;
}

std::string to_table(const ShapeResult& r) {
  std::ostringstream os;
  char buf[200];
  std::snprintf(buf, sizeof buf, "%-9s %-10s %5s %9s %9s %9s %12s %9s %6s %6s\n", "shape", "method",
                "msgs", "float", "quant", "measured", "max dev[mm]", "gap", "K20q", "K20m");
  os << "shape characterization (" << r.options.rows << "x" << r.options.cols
     << ", relative error after the last message; K20: messages to 20 % error)\n"
     << buf;
  const double stroke = sim::MotorParams{}.stroke_mm;
  for (const ShapeRun& s : r.runs) {
    auto k20 = [](const std::vector<double>& e) {
      for (size_t k = 0; k < e.size(); ++k)
        if (e[k] <= 0.2 + 1e-12) return static_cast<int>(k);
      return -1;
    };
    std::snprintf(
        buf, sizeof buf, "%-9s %-10s %5d %9.4f %9.4f %9.4f %12.3f %9.4f %6d %6d\n", s.shape.c_str(),
        s.method.c_str(), s.messages, s.err_float.empty() ? 0.0 : s.err_float.back(),
        s.err_quantized.empty() ? 0.0 : s.err_quantized.back(), s.err_measured.back(),
        s.final_max_dev * stroke, s.final_err_gap, k20(s.err_quantized), k20(s.err_measured));
    os << buf;
  }
  return os.str();
}

}  // namespace pinarray::experiments
