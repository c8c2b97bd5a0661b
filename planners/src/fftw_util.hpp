// Internal: FFTW plans for the matching pursuit windows (one per transform size) and the lock
// that FFTW's planner needs (execution is thread safe, planning is not).
#pragma once

#include <complex>  // std::complex
#include <map>      // std::map
#include <mutex>    // std::mutex

#include <fftw3.h>  // fftw_plan

namespace pinarray::planners::detail {

std::mutex& fftw_lock();

// A real-to-complex transform of one size (1-D, or 2-D ny x nx) with its own buffers.
struct R2C {
  int nx = 0, ny = 1;
  double* in = nullptr;
  std::complex<double>* out = nullptr;
  fftw_plan plan = nullptr;
  R2C(int nx_, int ny_ = 1);
  ~R2C();
  R2C(const R2C&) = delete;
  R2C& operator=(const R2C&) = delete;
  void run() const { fftw_execute(plan); }
  int out_cols() const { return nx / 2 + 1; }
};

}  // namespace pinarray::planners::detail
