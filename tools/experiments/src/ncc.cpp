// Normalized cross-correlation on FFTW (real-to-complex), local energies from prefix sums.
#include "pinarray/experiments/ncc.hpp"

#include <fftw3.h>  // fftw_plan_dft_r2c_1d, fftw_plan_dft_c2r_1d, fftw_execute

#include <cmath>      // std::sqrt, std::lround
#include <complex>    // std::complex
#include <mutex>      // std::mutex (FFTW's planner is not thread safe)
#include <stdexcept>  // std::invalid_argument

namespace pinarray::experiments {

namespace {
std::mutex g_fftw_mu;

size_t fft_size(size_t n) {
  size_t p = 1;
  while (p < n) p <<= 1;
  return p;
}
}  // namespace

NccResult ncc_delay(const std::vector<double>& x, const std::vector<double>& y, double dt,
                    double lag_min, double lag_max) {
  NccResult r;
  if (dt <= 0 || lag_max < lag_min || x.size() < 2) {
    throw std::invalid_argument("ncc_delay: bad dt, lag range or signal");
  }
  const size_t nx = x.size();
  const auto nlag = static_cast<size_t>(std::lround((lag_max - lag_min) / dt)) + 1;
  if (y.size() < nx + nlag - 1) throw std::invalid_argument("ncc_delay: y too short");
  double mx = 0;
  for (double v : x) mx += v;
  mx /= static_cast<double>(nx);
  double ex = 0;
  for (double v : x) ex += (v - mx) * (v - mx);
  if (ex <= 0) return r;

  const size_t ny = nx + nlag - 1;
  const size_t n = fft_size(ny + nx);
  std::vector<double> a(n, 0.0), b(n, 0.0), c(n);
  for (size_t i = 0; i < nx; ++i) a[i] = x[i] - mx;
  for (size_t i = 0; i < ny; ++i) b[i] = y[i];
  std::vector<std::complex<double>> fa(n / 2 + 1), fb(n / 2 + 1);
  fftw_plan pa, pb, pc;
  {
    std::lock_guard<std::mutex> lk(g_fftw_mu);
    pa = fftw_plan_dft_r2c_1d(static_cast<int>(n), a.data(),
                              reinterpret_cast<fftw_complex*>(fa.data()), FFTW_ESTIMATE);
    pb = fftw_plan_dft_r2c_1d(static_cast<int>(n), b.data(),
                              reinterpret_cast<fftw_complex*>(fb.data()), FFTW_ESTIMATE);
    pc = fftw_plan_dft_c2r_1d(static_cast<int>(n), reinterpret_cast<fftw_complex*>(fa.data()),
                              c.data(), FFTW_ESTIMATE);
  }
  fftw_execute(pa);
  fftw_execute(pb);
  // corr[k] = sum_i a[i] b[i + k]: the spectrum conj(A) B.
  for (size_t k = 0; k < fa.size(); ++k) fa[k] = std::conj(fa[k]) * fb[k];
  fftw_execute(pc);
  {
    std::lock_guard<std::mutex> lk(g_fftw_mu);
    fftw_destroy_plan(pa);
    fftw_destroy_plan(pb);
    fftw_destroy_plan(pc);
  }
  // Local mean and energy of y over each window [k, k + nx).
  std::vector<double> s1(ny + 1, 0.0), s2(ny + 1, 0.0);
  for (size_t i = 0; i < ny; ++i) {
    s1[i + 1] = s1[i] + y[i];
    s2[i + 1] = s2[i] + y[i] * y[i];
  }
  std::vector<double> rho(nlag, 0.0);
  size_t best = 0;
  bool any = false;
  for (size_t k = 0; k < nlag; ++k) {
    const double sum = s1[k + nx] - s1[k];
    const double ey = (s2[k + nx] - s2[k]) - sum * sum / static_cast<double>(nx);
    if (ey <= 1e-12 * (1.0 + s2[k + nx] - s2[k])) continue;
    // sum_i (x_i - mx)(y_i+k - my_k) = sum_i (x_i - mx) y_i+k, since sum_i (x_i - mx) = 0.
    rho[k] = c[k] / static_cast<double>(n) / std::sqrt(ex * ey);
    if (!any || rho[k] > rho[best]) best = k;
    any = true;
  }
  if (!any) return r;
  double frac = 0;
  if (best > 0 && best + 1 < nlag) {
    const double ym = rho[best - 1], y0 = rho[best], yp = rho[best + 1];
    const double den = ym - 2 * y0 + yp;
    if (den < 0) frac = 0.5 * (ym - yp) / den;
  }
  r.lag_s = lag_min + (static_cast<double>(best) + frac) * dt;
  r.peak = rho[best];
  r.ok = true;
  return r;
}

}  // namespace pinarray::experiments
