// Float64 models of the atoms the modules evaluate (Gabor 1-D/2-D, RBF) and their frame fields.
#pragma once

#include <vector>  // std::vector

#include "pinarray/protocol.h"             // pa_msg
#include "pinarray/planners/quantize.hpp"  // kInf

namespace pinarray::planners {

// exp(-pi d^2 / s^2), cut to 0 where sqrt(pi) |d| / s >= 4 as the modules' table is; 1 for s = inf.
double gauss_pi(double d, double s);
// Half width beyond which gauss_pi is 0: 4 s / sqrt(pi).
inline double gauss_pi_radius(double s) {
  return 4.0 * s / 1.7724538509055159;
}

// Paper eq. 3 over the raster index n of N modules: a g_s(n - p) cos(2 pi (xi n + phi)), with
// the module's periodic envelope min(1, G(d) + G(N - d)), d the wrapped distance in [0, N/2].
struct Gabor1D {
  double a = 0, s = kInf, p = 0, xi = 0, phi = 0;  // strokes, modules, modules, turns/module, turns
};
double gabor1d_env(double s, double p, int n, int N);
// The raster range [n0, n0 + len) (wrapping) outside of which an envelope is 0.
struct Span {
  int n0 = 0, len = 0;
};
Span gabor1d_span(double s, double p, int N);
void gabor1d_eval(const Gabor1D& g, int N, const Span& sp, std::vector<double>& out);
// P, K, W and PHI of the frame (A left 0): K folds xi into [0, 1/2] (phase mirrored).
pa_msg gabor1d_fields(const Gabor1D& g, int N);
Gabor1D gabor1d_decoded(const pa_msg& m, int N);  // what a frame means, amplitude included

// 2-D atom over (x, y): a G(x - px) G(y - py) cos(2 pi (kx x + ky y + phi)), not periodic.
struct Gabor2D {
  double a = 0, s = kInf, px = 0, py = 0, kx = 0, ky = 0, phi = 0;
};
struct Rect {
  int x0 = 0, y0 = 0, w = 0, h = 0;
};
Rect gabor2d_rect(double s, double px, double py, int rows, int cols);
void gabor2d_eval(const Gabor2D& g, const Rect& r, std::vector<double>& out);  // row major
pa_msg gabor2d_fields(const Gabor2D& g);
Gabor2D gabor2d_decoded(const pa_msg& m);

// Paper eq. 4: a exp(-((x - dx)^2 + (y - dy)^2) / sigma^2), cut per axis where |d| / sigma >= 4.
struct Rbf {
  double a = 0, sigma = kInf, dx = 0, dy = 0;
};
double gauss_sigma(double d, double sigma);
Rect rbf_rect(double sigma, double dx, double dy, int rows, int cols);
void rbf_eval(const Rbf& g, const Rect& r, std::vector<double>& out);
pa_msg rbf_fields(const Rbf& g);
Rbf rbf_decoded(const pa_msg& m);

// Least squares of r on span{e cos(2 pi th), e sin(2 pi th)}: the best amplitude and phase of
// a e cos(2 pi (th + phi)), and the energy it removes (sum of squares).
struct PhaseFit {
  double a = 0, phi = 0, energy = 0;
};
PhaseFit fit_phase(const double* r, const double* env, const double* theta, int len);
// The same from the sums: qu = <r, u>, qv = <r, v>, uu = |u|^2, vv = |v|^2, uv = <u, v>.
PhaseFit solve_phase(double qu, double qv, double uu, double vv, double uv);
// solve_phase in two parts: the coefficients of u and v and the energy (what a pursuit's trial is
// compared by), then the amplitude and phase (a hypot and an atan2, for the trials that win).
// solve_phase(...) is phase_of(solve_ls(...)), bit for bit.
struct PhaseLs {
  double al = 0, be = 0, energy = 0;
};
PhaseLs solve_ls(double qu, double qv, double uu, double vv, double uv);
PhaseFit phase_of(const PhaseLs& l);

}  // namespace pinarray::planners
