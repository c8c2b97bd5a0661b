// DCT-II (scipy's type 2, unnormalized) over the raster vector or separably over (x, y), on FFTW.
#pragma once

#include <memory>  // std::unique_ptr

namespace pinarray::planners {

class Dct {
 public:
  // two_d: out[v * cols + u] = 4 sum_y sum_x in[y*cols+x] cos(pi u (2x+1)/2C) cos(pi v (2y+1)/2R)
  // (scipy.fft.dctn(type=2)); else out[t] = 2 sum_n in[n] cos(pi t (2n+1) / 2N) over N = R C.
  // measure: let FFTW time its algorithms once (slower to construct, faster to run).
  Dct(int rows, int cols, bool two_d, bool measure = false);
  ~Dct();
  Dct(const Dct&) = delete;
  Dct& operator=(const Dct&) = delete;
  void forward(const double* in, double* out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pinarray::planners
