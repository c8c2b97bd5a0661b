// Public API of the planners: a target shape in, the ordered frames out, with both error curves.
#pragma once

#include <cstdint>     // int32_t
#include <functional>  // std::function
#include <string>      // std::string
#include <vector>      // std::vector

#include <Eigen/Core>  // Eigen::VectorXd

#include "pinarray/protocol.h"          // pa_msg
#include "pinarray/planners/shape.hpp"  // Shape

namespace pinarray::planners {

enum class Method { Sequential, Dct1d, Dct2d, Mp, Mp2d, Omp, Rbf, Wave };

// "sequential", "dct1d", ... and back; parse_method throws std::invalid_argument on a bad name.
const char* method_name(Method m);
Method parse_method(const std::string& name);
const std::vector<Method>& all_methods();

struct Options {
  int max_terms = 0;  // messages to plan; 0 = the method's default (N modules, wave: 1 period)
  double target_error = 0.0;  // stop once the displayed relative error is <= this (0 = off)
  bool pursuit = true;        // mp, mp2d, omp, rbf: continuous refinement after the matching step
  // Traveling wave (paper eq. 6): f_n = amplitude * sin(k_N n - v t), v = 2 pi / period.
  double wave_period_s = 3.0;
  double t_msg_s = 0.005;
  double wave_amplitude = 0.5;  // strokes
  // Methods with streams_frames(method): called with each frame of the quantized run as soon
  // as it is final, in plan order, on the thread that runs that run (a pool thread): lets a
  // caller stream a plan out while it is planned (PlanStreamer). The frames are exactly
  // Plan::items. The planner waits for it: keep it short. Other methods never call it.
  std::function<void(const pa_msg&)> on_frame;
};

// True for the greedy methods (mp, mp2d, rbf): each frame is final once chosen, so a plan can
// go out while it is planned (Options::on_frame). The others fix their frames only at the end
// (dct: all coefficients, then sorted; omp: every amplitude re-fitted after the last atom;
// sequential: sorted setpoints; wave: a stream of whole plans already).
bool streams_frames(Method m);

// One term of the float64 approximation, before quantization. Values by kind:
// SETPOINT {module, value}; T_DCT1D {t, a}; T_DCT2D {u, v, a}; T_GABOR1D {a, s, p, xi, phi};
// T_GABOR2D {a, s, px, py, kx, ky, phi}; T_RBF {a, sigma, dx, dy}; T_WAVE {k, a, b}
// (strokes, modules, turns/module, turns; s or sigma = inf: no envelope).
struct FloatTerm {
  uint8_t kind = 0;
  std::vector<double> v;
};
const std::vector<const char*>& float_term_names(uint8_t kind);

// A plan: the frames in send order (raw fields, exactly what goes on the bus) and what they do.
struct Plan {
  Method method = Method::Sequential;
  int rows = 0, cols = 0;
  std::vector<pa_msg> items;
  // Sequential: the raster module each SETPOINT is for (node = module + 1 while <= 127).
  std::vector<int> item_module;
  // Empty, or why the plan cannot go to one bus as it is (sequential beyond 127 modules).
  std::string unsendable;
  // Relative error ||f - f_K|| / ||f|| after K = 0 .. items.size() messages: of the float64
  // approximation (the paper's dashed lines) and of what the modules display (bit exact).
  std::vector<double> errors;
  std::vector<double> errors_quantized;
  std::vector<FloatTerm> float_terms;  // the float64 run's terms (errors[K] is after K of them)
  Eigen::VectorXd approx;              // float64 approximation after all messages, strokes
  std::vector<int32_t> displayed_hu;   // every module's accumulator after all messages, hu
  // Wave only: the target of each frame (the wave at t_K), raster order, strokes.
  std::vector<Eigen::VectorXd> frame_targets;
};

// Plan the messages for a shape. Throws std::invalid_argument on a bad shape or option.
Plan plan(const Shape& shape, Method method, const Options& options = {});

// Smallest K with errors[K] <= threshold (+1e-12), or -1 if never.
int messages_to(const std::vector<double>& errors, double threshold);

}  // namespace pinarray::planners
