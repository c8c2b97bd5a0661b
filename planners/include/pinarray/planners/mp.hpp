// Matching pursuit engines (Mallat & Zhang) over the modules' Gabor atoms, with MPTK-style local
// correlation updates: after each atom only the windows that overlap it are recomputed.
#pragma once

#include <memory>  // std::unique_ptr
#include <vector>  // std::vector

#include <Eigen/Core>  // Eigen::VectorXd

#include "pinarray/planners/gabor.hpp"  // Gabor1D, Gabor2D

namespace pinarray::planners {

// The discrete dictionary of the matching step, organised as MPTK's: one block per scale
// s = min_scale * 2^j up to max_scale (0: a quarter of the array, at most 64 modules in 1-D and 8
// in 2-D), plus the pure cosines (no envelope). Positions are max(1, round(hop * s)) apart.
// 1-D (Mp1D): a block is a short-time Fourier transform whose window is the envelope's support
// (|n - p| < 4 s / sqrt(pi)); its frequencies are the bins j / Lf, Lf the power of two
// >= max(bins * s, min_bins), so every atom's frequency field is exact; an envelope reaching
// around the raster makes a full-length block (Lf = N / fold when that is >= 16). Bins 1 / (2 s)
// apart keep the 4x4 and 16x16 message counts of the earlier, 2x denser dictionary (bins
// 1 / (4.5 s)) with half its atoms; positions one scale apart (hop 1) would halve them again but
// lose OMP's 4x4 parabola (6 -> 12 messages to 20 %). 2-D (Mp2D): per axis the same support
// window, clipped to the array, positions max(1, round(hop_2d * s)) apart and bins j / Lf, Lf the
// power of two >= max(bins_2d * s, min_bins_2d) (see mp2d.cpp for why this lean grid).
struct MpDictionary {
  double min_scale = 0.5;
  double max_scale = 0.0;
  double hop = 0.5;
  int fold = 2;
  double bins = 2.0;
  int min_bins = 1;
  double hop_2d = 1.0;
  double bins_2d = 2.0;
  int min_bins_2d = 1;
  bool cosines = true;
};

// One atom found by the matching step (before any pursuit refinement).
struct MpMatch {
  Gabor1D atom;
  double energy = 0.0;  // squared norm it removes from the residual
};

// Threads an engine uses to compute a residual's correlations from scratch (a new shape, reset):
// its blocks are spread over them, the caller being one. Default: the cores, at most 4; 1 = all
// on the caller. Process-wide.
void set_mp_threads(int n);
int mp_threads();

class Mp1D {
 public:
  Mp1D(const Eigen::VectorXd& signal, const MpDictionary& dict = {});
  ~Mp1D();
  Mp1D(const Mp1D&) = delete;
  Mp1D& operator=(const Mp1D&) = delete;

  int size() const;
  long atoms() const;  // discrete dictionary size (real atoms up to phase)
  // Matching step: the dictionary atom removing the most energy, phase and amplitude in closed
  // form.
  MpMatch match() const;
  // Best phase and amplitude for given scale, position and frequency on the residual.
  MpMatch fit(double s, double p, double xi) const;
  // Pursuit step: continuous refinement of scale, position and frequency from a match.
  MpMatch refine(const MpMatch& m) const;
  // residual[n0 + i] -= delta[i] (wrapping); recomputes only the windows it touches.
  void subtract(int n0, const double* delta, int len);
  void reset(const Eigen::VectorXd& residual);  // full recomputation
  const Eigen::VectorXd& residual() const;
  // The dictionary's tables (windows, phase classes) are built once per (N, dictionary) and kept
  // for the process; this drops them (the next engine builds its own again).
  static void drop_cached_layouts();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct Mp2DMatch {
  Gabor2D atom;
  double energy = 0.0;
};

// The same over (x, y) with separable, isotropic, non-periodic windows; frequencies (kx >= 0, ky).
class Mp2D {
 public:
  Mp2D(const Eigen::VectorXd& signal, int rows, int cols, const MpDictionary& dict = {});
  ~Mp2D();
  Mp2D(const Mp2D&) = delete;
  Mp2D& operator=(const Mp2D&) = delete;

  long atoms() const;
  Mp2DMatch match() const;
  Mp2DMatch fit(double s, double px, double py, double kx, double ky) const;
  Mp2DMatch refine(const Mp2DMatch& m) const;
  // residual over the rectangle (row major) -= delta
  void subtract(const Rect& r, const double* delta);
  void reset(const Eigen::VectorXd& residual);
  const Eigen::VectorXd& residual() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pinarray::planners
