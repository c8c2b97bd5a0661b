// Time delay between two sampled signals by normalized cross-correlation (as the paper measures).
#pragma once

#include <vector>  // std::vector

namespace pinarray::experiments {

struct NccResult {
  double lag_s = 0;  // y(t) ~ x(t - lag): y lags x by lag_s
  double peak = 0;   // normalized correlation at the peak, -1..1
  bool ok = false;   // false: a signal is flat (no delay can be measured)
};

// x[i] = x(t0 + i dt) for i < nx; y[j] = y(t0 + lag_min + j dt) and must cover
// [t0 + lag_min, t0 + (nx - 1) dt + lag_max]. For every lag in [lag_min, lag_max] (a multiple of
// dt), the normalized correlation of x with the overlapping piece of y (each with its own mean
// and energy); the best lag is refined by a parabola through the peak and its neighbours.
// Throws std::invalid_argument when y is too short. O((nx + ny) log) through FFTW.
NccResult ncc_delay(const std::vector<double>& x, const std::vector<double>& y, double dt,
                    double lag_min, double lag_max);

}  // namespace pinarray::experiments
