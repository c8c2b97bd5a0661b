// Float term parameters <-> raw frame fields, exactly within protocol.h's ranges.
#pragma once

#include <cstdint>     // int32_t
#include <functional>  // std::function
#include <limits>      // std::numeric_limits
#include <vector>      // std::vector

#include "pinarray/protocol.h"  // pa_msg, PA_K_*

namespace pinarray::planners {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;
// One stroke of amplitude in raw amplitude units (4 hu each).
constexpr int32_t kAmpPerStroke = 16384;

pa_msg make_msg(uint8_t kind);
// Amplitude in strokes -> raw (rounded, clamped to int16).
int32_t amp_raw(double strokes);

// Gabor1D envelope code W for scale s (modules) on N modules: sqrt(pi) N / s = M; 0 = none
// (s infinite). Scales too wide for the code get the widest code, too narrow the narrowest.
int32_t gabor1d_w(double s, int N);
double gabor1d_scale(int32_t w, int N);  // the scale a code means (kInf for 0)
// Gabor2D envelope code: 65536 sqrt(pi) / (2 s) = M.
int32_t gabor2d_w(double s);
double gabor2d_scale(int32_t w);
// RBF inverse width: sigma = 16384 / W modules; 0 = flat.
int32_t rbf_w(double sigma);
double rbf_sigma(int32_t w);

// Proof that a planned frame is exactly what goes on the bus: pa_encode must not clamp or fail
// and pa_decode must give back the same fields. Throws std::logic_error otherwise.
void check_frame(const pa_msg& m);

// Choose the raw amplitude field (index amp_field) minimising the squared error between the
// residual (hu, over some support) and the exact contribution eval(m) computed by pa_eval over the
// same support. Leaves the best amplitude in m and its contribution in contrib; returns that
// squared error (hu^2).
using EvalFn = std::function<void(const pa_msg&, std::vector<int32_t>&)>;
double fit_amplitude(pa_msg& m, int amp_field, const std::vector<double>& residual_hu,
                     const EvalFn& eval, std::vector<int32_t>& contrib);

}  // namespace pinarray::planners
