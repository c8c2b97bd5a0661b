// Matching pursuit with 2-D Gabor atoms over (x, y): separable windowed transforms (a short-time
// transform along x per row, then one along y per (x position, kx) column), local updates after
// each atom, and the mp2d planner on top of it.
//
// The atom g(x - px) g(y - py) e^{2 pi i (kx x + ky y)} is separable, so its correlation is a
// windowed transform along x of every row (A[y][ix, kx]), then one along y of every column of A
// at each y position. Both fold the window onto Lf bins by the index inside it and take an FFT
// of length Lf in SIMD registers, four rows (x) or four columns (y) at a time; the y kernel
// turns its bins into energies and keeps their maximum before anything is stored, so a
// recomputation writes A and one energy per window and nothing else (with FFTW batches through
// memory, gathered back into A, a 64x64 first term took 190 us on one core; ~118 us now, the
// arrays reused between engines included). The energy of the best phase is a quadratic form of the
// correlation whose coefficients (the Gram inverse, exact) depend only on the window's clipping
// class and the bins, tabulated once per size. After an atom, only the changed rows' x transforms
// at the positions whose window meets it are redone, then those columns' y transforms at the window
// rows that meet it.
//
// The dictionary (MpDictionary's 2-D defaults): positions one scale apart (hop_2d 1) and bins
// 1 / (2 s) (bins_2d 2, no 8-bin floor). The one before (positions half a scale apart, at least 8
// bins even for a 3-module window) had ~32 atoms per module and scale, 780,352 at 64x64, far more
// redundant than the 1-D one (~2); this one has 54,336 there. The 4x4 and 16x16 message counts
// stay within a few messages (docs/bench/planners.md), the peak still reaches 0 in 2 messages.
#include <algorithm>  // std::clamp, std::fill, std::max, std::min, std::stable_sort
#include <cmath>      // std::cos, std::sin, std::exp2, std::ceil, std::lround
#include <complex>    // std::complex
#include <cstdint>    // uint64_t
#include <cstring>    // std::memcpy
#include <map>        // std::map
#include <memory>     // std::shared_ptr, std::unique_ptr
#include <mutex>      // std::mutex, std::lock_guard
#include <tuple>      // std::tuple
#include <utility>    // std::swap

#include "fork_join.hpp"  // fork_join
#include "greedy.hpp"     // greedy_plan, Support
#include "internal.hpp"   // plan_mp2d, QuantRun
#include "simd.hpp"       // PA_CLONES
#include "pinarray/planners/mp.hpp"

// Hot loops: AVX2 where the CPU has it, the baseline elsewhere (simd.hpp: x86-64 only, not under
// sanitizers; no FMA, so the plans do not depend on the machine).
#define PA_MP2D_HOT PA_CLONES("default", "avx2")

namespace pinarray::planners {

using cd = std::complex<double>;

namespace {

// One axis of a block: per position the window (the envelope's support clipped to the array,
// or the whole axis for the cosines), folded onto Lf bins by the index inside the window, so
// bin j is the correlation with e^{-2 pi i j (x - o0) / Lf}.
struct Axis {
  int extent = 0, L = 0, Lf = 1, h = 0, step = 1, npos = 0;
  bool full = false;
  std::vector<int> pos, o0, m0, m1;  // position, window origin, valid m range [m0, m1)
  std::vector<double> g;             // npos x L envelope (0 outside the array)
  std::vector<double> gw;            // the unclipped envelope g(m - h) over the window (kernels)
  std::vector<int> cls;              // clipping class of each position
  std::vector<double> S;             // per class: sum g^2
  std::vector<cd> Z;                 // per class x Lf: sum g^2 e^{i 4 pi j m / Lf}
  // Positions whose window touches [c0, c0 + len): [first, last).
  std::pair<int, int> touched(int c0, int len) const {
    if (full) return {0, 1};
    int a = npos, b = 0;
    for (int i = 0; i < npos; ++i)
      if (o0[static_cast<size_t>(i)] < c0 + len && c0 < o0[static_cast<size_t>(i)] + L) {
        a = std::min(a, i);
        b = i + 1;
      }
    return {a, std::max(a, b)};
  }
  // Samples a window reaches before the axis' first and after its last (zeros in the kernels'
  // arrays, so a clipped window runs the same code as an inner one).
  int before() const { return npos ? std::max(0, -o0.front()) : 0; }
  int after() const { return npos ? std::max(0, o0.back() + L - extent) : 0; }
};

// Per block: s, both axes and the quadratic form of every atom's energy, per y class, y bin and
// column c = jx * npx + ix: E = qa qu^2 + qb qu qv + qc qv^2 (qu + i qv the conjugate
// correlation) is the energy of the best phase (the Gram inverse, or the 1-D fit where the cosine
// and sine parts are collinear).
struct BlockLayout {
  double s = kInf;
  Axis ax, ay;
  int ncx = 1, ncols = 0;
  int ncs = 0;    // row stride of A and of the forms: ncols rounded up to the kernels' 4 lanes
  int top = 0;    // A's zero rows above y = 0 (ay.before())
  int arows = 0;  // A's rows: top, the array rounded up to 4 rows, the zero rows below
  // Lf <= 2 on both axes (s <= 1): the bins are 0 and 1/2, the window's carriers +-1, so every
  // correlation is real: A has no imaginary part.
  bool real = false;
  std::vector<double> qa, qb, qc;  // [cls_y][jy][c], c < ncs (0 past ncols)
};

// The dictionary's tables for one (rows, cols, dictionary), shared by every engine of that size.
struct Layout {
  int rows = 0, cols = 0;
  int xl = 0, xr = 0;  // zero columns of the x-major residual left and right of the array
  std::vector<BlockLayout> blocks;
  std::vector<size_t> order;  // blocks by decreasing work (full recomputation)
};

// Rows of the x-major residual are padded to an odd multiple of 8: columns a power of two apart
// would share cache sets.
int pad(int count) {
  const int n = (count + 7) / 8;
  return 8 * (n % 2 ? n : n + 1);
}

int round4(int n) {
  return (n + 3) & ~3;
}

int pow2_at_least(double v) {
  int n = 1;
  while (n < v && n < 256) n *= 2;
  return n;
}

void make_axis(Axis& a, double s, int extent, const MpDictionary& d) {
  a.extent = extent;
  if (!(s < kInf)) {
    a.full = true;
    a.L = extent;
    a.Lf = 1;
    while (a.Lf < extent) a.Lf *= 2;
    if (a.Lf < 16) a.Lf *= 2;  // small arrays: twice the frequencies (zero padding)
    a.h = 0;
    a.step = extent;
  } else {
    // The window is the envelope's support |x - p| < 4 s / sqrt(pi) (clipped to the array), so
    // an atom touches only the windows it overlaps; bins 1 / Lf apart, Lf the power of two
    // >= max(bins_2d * s, min_bins_2d), at most 256 (KX, KY are in 1/256 turn).
    int h = std::max(0, static_cast<int>(std::ceil(gauss_pi_radius(s))) - 1);
    while (gauss_pi(h + 1, s) > 0) ++h;
    while (h > 0 && !(gauss_pi(h, s) > 0)) --h;
    a.L = 2 * h + 1;
    a.h = h;
    a.Lf = pow2_at_least(std::max(d.bins_2d * s, static_cast<double>(d.min_bins_2d)));
    a.step = std::max(1, static_cast<int>(std::lround(d.hop_2d * s)));
  }
  for (int p = 0; p < extent; p += a.step) a.pos.push_back(a.full ? 0 : p);
  a.npos = static_cast<int>(a.pos.size());
  a.g.assign(static_cast<size_t>(a.npos) * static_cast<size_t>(a.L), 0.0);
  for (int m = 0; m < a.L; ++m) a.gw.push_back(gauss_pi(m - a.h, s));
  std::map<std::pair<int, int>, int> classes;  // (clipped left, clipped right) -> class
  for (int i = 0; i < a.npos; ++i) {
    const int p = a.pos[static_cast<size_t>(i)];
    const int o0 = a.full ? 0 : p - a.h;
    const int m0 = std::max(0, -o0), m1 = std::min(a.L, extent - o0);
    a.o0.push_back(o0);
    a.m0.push_back(m0);
    a.m1.push_back(m1);
    double* g = a.g.data() + static_cast<size_t>(i) * static_cast<size_t>(a.L);
    for (int m = m0; m < m1; ++m) g[m] = gauss_pi(o0 + m - p, s);
    const auto key = std::make_pair(m0, a.L - m1);
    auto it = classes.find(key);
    if (it == classes.end()) {
      it = classes.emplace(key, static_cast<int>(a.S.size())).first;
      double S = 0;
      for (int m = m0; m < m1; ++m) S += g[m] * g[m];
      a.S.push_back(S);
      for (int j = 0; j < a.Lf; ++j) {
        cd z = 0;
        for (int m = m0; m < m1; ++m)
          if (g[m] != 0) z += g[m] * g[m] * std::polar(1.0, 4 * kPi * double(j) * m / a.Lf);
        a.Z.push_back(z);
      }
    }
    a.cls.push_back(it->second);
  }
}

void make_forms(BlockLayout& b) {
  const Axis &ax = b.ax, &ay = b.ay;
  b.ncx = ax.Lf / 2 + 1;
  b.ncols = b.ncx * ax.npos;
  b.ncs = round4(b.ncols);
  b.real = ax.Lf <= 2 && ay.Lf <= 2;
  b.top = ay.before();
  b.arows = b.top + std::max(round4(ay.extent), ay.extent + ay.after());
  const size_t n = ay.S.size() * static_cast<size_t>(ay.Lf) * static_cast<size_t>(b.ncs);
  b.qa.assign(n, 0.0);
  b.qb.assign(n, 0.0);
  b.qc.assign(n, 0.0);
  for (size_t cy = 0; cy < ay.S.size(); ++cy)
    for (int jy = 0; jy < ay.Lf; ++jy)
      for (int jx = 0; jx < b.ncx; ++jx)
        for (int ix = 0; ix < ax.npos; ++ix) {
          const int cx = ax.cls[static_cast<size_t>(ix)];
          const double S0 = ax.S[static_cast<size_t>(cx)] * ay.S[cy];
          const cd Z = ax.Z[static_cast<size_t>(cx * ax.Lf + jx)] * ay.Z[cy * ay.Lf + jy];
          const double uu = 0.5 * (S0 + Z.real()), vv = 0.5 * (S0 - Z.real()), uv = 0.5 * Z.imag();
          const double det = uu * vv - uv * uv;
          const size_t k = (cy * ay.Lf + jy) * b.ncs + jx * ax.npos + ix;
          if (det > 1e-12 * S0 * S0) {
            b.qa[k] = vv / det;
            b.qb[k] = -2.0 * uv / det;
            b.qc[k] = uu / det;
          } else if (uu >= vv) {
            b.qa[k] = uu > 0 ? 1.0 / uu : 0.0;
          } else {
            b.qc[k] = 1.0 / vv;
          }
        }
}

std::shared_ptr<const Layout> build_layout(int rows, int cols, const MpDictionary& d) {
  auto L = std::make_shared<Layout>();
  L->rows = rows;
  L->cols = cols;
  std::vector<double> scales;
  // Default widest scale: a quarter of the array, at most 8 modules (then the cosines).
  const double smax = d.max_scale > 0
                          ? d.max_scale
                          : std::max(d.min_scale, std::min(std::max(rows, cols) / 4.0, 8.0));
  for (double s = d.min_scale; s <= smax * (1 + 1e-9); s *= 2) scales.push_back(s);
  if (d.cosines) scales.push_back(kInf);
  for (double s : scales) {
    BlockLayout b;
    b.s = s;
    make_axis(b.ax, s, cols, d);
    make_axis(b.ay, s, rows, d);
    make_forms(b);
    L->xl = std::max(L->xl, b.ax.before());
    L->xr = std::max(L->xr, b.ax.after());
    L->blocks.push_back(std::move(b));
  }
  // Work of a full pass ~ fold lengths x columns of both steps.
  std::vector<double> work;
  for (const BlockLayout& b : L->blocks)
    work.push_back(double(b.ax.npos) * b.ax.L * rows + 2.0 * b.ay.npos * b.ay.L * b.ncols);
  for (size_t i = 0; i < L->blocks.size(); ++i) L->order.push_back(i);
  std::stable_sort(L->order.begin(), L->order.end(),
                   [&](size_t a, size_t c) { return work[a] > work[c]; });
  return L;
}

// Process-wide: the first engine of a size builds the tables, the next ones share them.
std::shared_ptr<const Layout> layout_for(int rows, int cols, const MpDictionary& d) {
  using Key = std::tuple<int, int, double, double, double, double, int, bool>;
  static std::mutex mu;
  static std::map<Key, std::shared_ptr<const Layout>> cache;
  const Key k{rows, cols, d.min_scale, d.max_scale, d.hop_2d, d.bins_2d, d.min_bins_2d, d.cosines};
  {
    std::lock_guard<std::mutex> g(mu);
    auto it = cache.find(k);
    if (it != cache.end()) return it->second;
  }
  auto L = build_layout(rows, cols, d);
  std::lock_guard<std::mutex> g(mu);
  return cache.emplace(k, L).first->second;
}

// ---- The kernels: GCC vector extensions, four rows or columns per register. ----

typedef double v4d __attribute__((vector_size(32)));
__attribute__((always_inline)) inline v4d ld4(const double* p) {
  v4d v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
__attribute__((always_inline)) inline void st4(double* p, v4d v) {
  std::memcpy(p, &v, sizeof v);
}

// e^{-2 pi i k / N} at [N + k] for N = 1, 2, ..., 256 and k < N; exact at the quarter turns (the
// cosines' and the real blocks' bins stay exactly real).
struct Twiddles {
  double c[512], s[512];
  Twiddles() {
    for (int N = 1; N <= 256; N *= 2)
      for (int k = 0; k < N; ++k) {
        double cv = std::cos(2 * kPi * k / N), sv = -std::sin(2 * kPi * k / N);
        if (4 * k % N == 0) {
          const int q = 4 * k / N;
          cv = q == 0 ? 1.0 : q == 2 ? -1.0 : 0.0;
          sv = q == 1 ? -1.0 : q == 3 ? 1.0 : 0.0;
        }
        c[N + k] = cv;
        s[N + k] = sv;
      }
  }
};
const Twiddles kTw;

// Bit reversal of k < N: the folds write their bins in this order, so the FFT needs no
// permutation pass.
template <int N>
struct BitRev {
  int v[N];
  constexpr BitRev() : v() {
    for (int k = 0; k < N; ++k) {
      int r = 0;
      for (int b = 1, t = k; b < N; b *= 2, t /= 2) r = 2 * r + (t & 1);
      v[k] = r;
    }
  }
};

// One radix-2 butterfly: (a, b) <- (a + w b, a - w b).
__attribute__((always_inline)) inline void bfly(v4d* re, v4d* im, int a, int b, int N, int k) {
  v4d tr, ti;
  if (k == 0) {  // w = 1
    tr = re[b];
    ti = im[b];
  } else if (4 * k == N) {  // w = -i
    tr = im[b];
    ti = -re[b];
  } else {
    const double wr = kTw.c[N + k], wi = kTw.s[N + k];
    tr = wr * re[b] - wi * im[b];
    ti = wr * im[b] + wi * re[b];
  }
  re[b] = re[a] - tr;
  im[b] = im[a] - ti;
  re[a] = re[a] + tr;
  im[a] = im[a] + ti;
}

// In-place decimation-in-time FFT (forward, unnormalized, as FFTW's) of N complex lanes given in
// bit-reversed order. Up to 32 points unrolled whole (the twiddles and indices constant, the
// data in registers); longer ones (only the cosines at 64 modules and more) by loops.
template <int N>
__attribute__((always_inline)) inline void fft_br(v4d* re, v4d* im) {
  if constexpr (N >= 2 && N <= 32) {
    fft_br<N / 2>(re, im);
    fft_br<N / 2>(re + N / 2, im + N / 2);
#pragma GCC unroll 16
    for (int k = 0; k < N / 2; ++k) bfly(re, im, k, k + N / 2, N, k);
  } else if constexpr (N > 32) {
    for (int len = 2; len <= N; len *= 2)
      for (int i = 0; i < N; i += len)
        for (int k = 0; k < len / 2; ++k) bfly(re, im, i + k, i + k + len / 2, len, k);
  }
}

// Fold of one window onto LF bins, four lanes at a time: F[k] = sum_t g[k + t LF] x[k + t LF]
// (x at p + (k + t LF) * stride), written at bit-reversed index br[k] when Rev. LC > 0 is the
// window's length L known at compile time (known_L, cosine_L): the runs and the last partial one
// unroll whole with no test per bin, and the first run is stored rather than added to zeros (the
// same sums). A 64x64 mp2d plan: 56 M instructions fewer of 680 M (callgrind).
__attribute__((always_inline)) inline v4d gx(const double* g, const double* p, size_t stride,
                                             int m) {
  return g[m] * ld4(p + static_cast<size_t>(m) * stride);
}
template <int LF, bool Rev, int LC = 0>
__attribute__((always_inline)) inline void fold(const double* g, [[maybe_unused]] int L,
                                                const double* p, size_t stride, v4d* F) {
  static constexpr BitRev<LF> br{};
  if constexpr (LC > 0) {
    // The whole runs and the partial one's length as constants (a loop bound by LC left GCC
    // with out-of-range paths under the sanitizers: -Warray-bounds).
    constexpr int runs = LC / LF, tail = LC >= LF ? LC - runs * LF : 0;
#pragma GCC unroll 32
    for (int k = 0; k < LF; ++k) F[Rev ? br.v[k] : k] = k < LC ? gx(g, p, stride, k) : v4d{};
#pragma GCC unroll 4
    for (int t = 1; t < runs; ++t) {
#pragma GCC unroll 32
      for (int k = 0; k < LF; ++k) F[Rev ? br.v[k] : k] += gx(g, p, stride, t * LF + k);
    }
#pragma GCC unroll 32
    for (int k = 0; k < tail; ++k) F[Rev ? br.v[k] : k] += gx(g, p, stride, runs * LF + k);
  } else {
#pragma GCC unroll 32
    for (int k = 0; k < LF; ++k) F[k] = v4d{};
    // Whole runs of LF samples, then the last partial one (the same order of sums as by bin).
    int m0 = 0;
    for (; m0 + LF <= L; m0 += LF) {
#pragma GCC unroll 32
      for (int k = 0; k < LF; ++k) F[Rev ? br.v[k] : k] += gx(g, p, stride, m0 + k);
    }
#pragma GCC unroll 32
    for (int k = 0; k < LF; ++k)
      if (m0 + k < L) F[Rev ? br.v[k] : k] += gx(g, p, stride, m0 + k);
  }
}

// The window lengths with kernels of their own, per fold length LF: the default dictionary's
// (s = 0.5 * 2^j: L = 3, 5, 9, 19, 37 at LF = 1, 2, 4, 8, 16; known_L) and the cosines' L = LF
// (axes of 16 to 128 modules, a power of two; cosine_L). Any other length is read at run time.
constexpr int known_L(int LF) {
  return LF == 1 ? 3 : LF == 2 ? 5 : LF == 4 ? 9 : LF == 8 ? 19 : LF == 16 ? 37 : 0;
}
constexpr int cosine_L(int LF) {
  return LF >= 16 && LF <= 128 ? LF : 0;
}

// Four lanes of four vectors transposed: out[l][i] = in[i][l].
__attribute__((always_inline)) inline void transpose4(const v4d* in, v4d* out) {
  typedef long long v4l __attribute__((vector_size(32)));
  const v4d t0 = __builtin_shuffle(in[0], in[1], v4l{0, 4, 2, 6});
  const v4d t1 = __builtin_shuffle(in[0], in[1], v4l{1, 5, 3, 7});
  const v4d t2 = __builtin_shuffle(in[2], in[3], v4l{0, 4, 2, 6});
  const v4d t3 = __builtin_shuffle(in[2], in[3], v4l{1, 5, 3, 7});
  out[0] = __builtin_shuffle(t0, t2, v4l{0, 1, 4, 5});
  out[1] = __builtin_shuffle(t1, t3, v4l{0, 1, 4, 5});
  out[2] = __builtin_shuffle(t0, t2, v4l{2, 3, 6, 7});
  out[3] = __builtin_shuffle(t1, t3, v4l{2, 3, 6, 7});
}

// The x transforms of P positions from ix for rows [y0, y1) (multiples of 4), from the x-major
// residual (column x at rT + (x + xl) * rs): bins jx = 0 .. LF/2 of the real input into
// A[top + y][jx * npx + ix], re and im planes (im left alone when LF <= 2: those bins are real).
// The lanes are rows; with P = 4 positions a 4x4 transpose turns them into four stores along a
// row of A (element by element, the stores cost more than the transform).
template <int LF, int P, int LC>
__attribute__((always_inline)) inline void x_group(const BlockLayout& b, int ix, int y,
                                                   const double* rT, int rs, int xl, double* Are,
                                                   double* Aim) {
  constexpr int nb = LF / 2 + 1;
  const Axis& a = b.ax;
  const size_t ncs = static_cast<size_t>(b.ncs), npx = static_cast<size_t>(a.npos);
  {
    v4d Xr[P][nb], Xi[P][nb];
    for (int q = 0; q < P; ++q) {
      const double* col = rT + static_cast<size_t>(a.o0[static_cast<size_t>(ix + q)] + xl) * rs + y;
      v4d F[LF];
      fold<LF, false, LC>(a.gw.data(), a.L, col, static_cast<size_t>(rs), F);
      if constexpr (LF == 1) {
        Xr[q][0] = F[0];
      } else if constexpr (LF == 2) {
        Xr[q][0] = F[0] + F[1];
        Xr[q][1] = F[0] - F[1];
      } else {
        // The real FFT as a complex one of half the length over z_k = x_2k + i x_2k+1, then the
        // split X_j = E_j + w^j O_j (E, O the transforms of the even and odd samples).
        constexpr int H = LF / 2;
        static constexpr BitRev<H> br{};
        v4d zr[H], zi[H];
        for (int k = 0; k < H; ++k) {
          zr[br.v[k]] = F[2 * k];
          zi[br.v[k]] = F[2 * k + 1];
        }
        fft_br<H>(zr, zi);
#pragma GCC unroll 17
        for (int j = 0; j <= H; ++j) {
          const v4d Zr = zr[j % H], Zi = zi[j % H], Cr = zr[(H - j) % H], Ci = -zi[(H - j) % H];
          const v4d Er = 0.5 * (Zr + Cr), Ei = 0.5 * (Zi + Ci);
          const v4d Or = 0.5 * (Zi - Ci), Oi = -0.5 * (Zr - Cr);
          const double wr = kTw.c[LF + j], wi = kTw.s[LF + j];
          Xr[q][j] = Er + (wr * Or - wi * Oi);
          Xi[q][j] = Ei + (wr * Oi + wi * Or);
        }
      }
    }
    const size_t at = static_cast<size_t>(b.top + y) * ncs + static_cast<size_t>(ix);
    auto put = [&](double* plane, const v4d(*X)[nb]) {
      for (int j = 0; j < nb; ++j) {
        double* d = plane + at + static_cast<size_t>(j) * npx;
        if constexpr (P == 4) {
          const v4d in[4] = {X[0][j], X[1][j], X[2][j], X[3][j]};
          v4d out[4];
          transpose4(in, out);
          for (size_t l = 0; l < 4; ++l) st4(d + l * ncs, out[l]);
        } else {
          for (size_t l = 0; l < 4; ++l) d[l * ncs] = X[0][j][l];
        }
      }
    };
    put(Are, Xr);
    if constexpr (LF > 2) put(Aim, Xi);
  }
}

// Positions [ia, ib) for rows [y0, y1) (multiples of 4). Rows outermost: four rows of A are
// written whole before the next (positions outermost wrote every row of A per position group,
// half cache lines that were evicted before the other half came: 128x128 took 10x 64x64's time).
template <int LF, int LC>
__attribute__((always_inline)) inline void x_kernel(const BlockLayout& b, int ia, int ib,
                                                    const double* rT, int rs, int xl, int y0,
                                                    int y1, double* Are, double* Aim) {
  for (int y = y0; y < y1; y += 4) {
    int ix = ia;
    for (; ix + 4 <= ib; ix += 4) x_group<LF, 4, LC>(b, ix, y, rT, rs, xl, Are, Aim);
    for (; ix < ib; ++ix) x_group<LF, 1, LC>(b, ix, y, rT, rs, xl, Are, Aim);
  }
}

// The y transforms of window row iy over columns [c0, c1) (multiples of 4) and their energies:
// per column the largest over the y bins (emax) and, with Track, the first bin reaching it.
template <int LF, bool Real, bool Track, int LC>
__attribute__((always_inline)) inline void y_kernel(const BlockLayout& b, int iy, int c0, int c1,
                                                    const double* Are, const double* Aim,
                                                    double* emax, double* jbest) {
  const Axis& a = b.ay;
  const size_t ncs = static_cast<size_t>(b.ncs), ui = static_cast<size_t>(iy);
  const size_t r0 = static_cast<size_t>(a.o0[ui] + b.top) * ncs;
  const size_t q0 = static_cast<size_t>(a.cls[ui]) * static_cast<size_t>(LF) * ncs;
  const double *qa = b.qa.data() + q0, *qb = b.qb.data() + q0, *qc = b.qc.data() + q0;
  for (int c = c0; c < c1; c += 4) {
    v4d em = {}, jb = {};
    if constexpr (Real) {
      static_assert(LF <= 2, "real blocks have at most 2 bins");
      v4d F[LF];
      fold<LF, false, LC>(a.gw.data(), a.L, Are + r0 + static_cast<size_t>(c), ncs, F);
      v4d X[LF];
      if constexpr (LF == 1) {
        X[0] = F[0];
      } else {
        X[0] = F[0] + F[1];
        X[1] = F[0] - F[1];
      }
      for (int j = 0; j < LF; ++j) {
        const v4d e = ld4(qa + static_cast<size_t>(j) * ncs + static_cast<size_t>(c)) * X[j] * X[j];
        if constexpr (Track) jb = e > em ? double(j) + v4d{} : jb;
        em = e > em ? e : em;
      }
    } else {
      v4d Fr[LF], Fi[LF];
      fold<LF, true, LC>(a.gw.data(), a.L, Are + r0 + static_cast<size_t>(c), ncs, Fr);
      fold<LF, true, LC>(a.gw.data(), a.L, Aim + r0 + static_cast<size_t>(c), ncs, Fi);
      fft_br<LF>(Fr, Fi);
#pragma GCC unroll 32
      for (int j = 0; j < LF; ++j) {
        const size_t q = static_cast<size_t>(j) * ncs + static_cast<size_t>(c);
        const v4d u = Fr[j], v = -Fi[j];
        const v4d e = ld4(qa + q) * u * u + ld4(qb + q) * u * v + ld4(qc + q) * v * v;
        if constexpr (Track) jb = e > em ? double(j) + v4d{} : jb;
        em = e > em ? e : em;
      }
    }
    st4(emax + c, em);
    if constexpr (Track) st4(jbest + c, jb);
  }
}

// The kernels for each fold length and window length (fold's LC), compiled per target (the hot
// loops' clones). Each fixed length is a kernel of its own (compile time: 36 s -> ~80 s for this
// file); the y kernels that track the best bin run for one window per term, so only with L read
// at run time (the same sums in the same order: the same energies).
#define PA_WITH_L(n, L, call, Track)             \
  do {                                           \
    if constexpr (!(Track) && known_L(n) > 0) {  \
      if ((L) == known_L(n)) {                   \
        constexpr int LC = known_L(n);           \
        return call;                             \
      }                                          \
    }                                            \
    if constexpr (!(Track) && cosine_L(n) > 0) { \
      if ((L) == n) {                            \
        constexpr int LC = cosine_L(n);          \
        return call;                             \
      }                                          \
    }                                            \
    constexpr int LC = 0;                        \
    return call;                                 \
  } while (0)

PA_MP2D_HOT void x_any(const BlockLayout& b, int ia, int ib, const double* rT, int rs, int xl,
                       int y0, int y1, double* Are, double* Aim) {
#define PA_X(n) \
  case n:       \
    PA_WITH_L(n, b.ax.L, (x_kernel<n, LC>(b, ia, ib, rT, rs, xl, y0, y1, Are, Aim)), false);
  switch (b.ax.Lf) {
    PA_X(1) PA_X(2) PA_X(4) PA_X(8) PA_X(16) PA_X(32) PA_X(64) PA_X(128) PA_X(256)
  }
#undef PA_X
}

template <bool Track>
PA_MP2D_HOT void y_any(const BlockLayout& b, int iy, int c0, int c1, const double* Are,
                       const double* Aim, double* emax, double* jbest) {
#define PA_Y(n, real) \
  PA_WITH_L(n, b.ay.L, (y_kernel<n, real, Track, LC>(b, iy, c0, c1, Are, Aim, emax, jbest)), Track)
  if (b.real) {
    if (b.ay.Lf == 1) PA_Y(1, true);
    PA_Y(2, true);
  }
  switch (b.ay.Lf) {
#define PA_YC(n) \
  case n:        \
    PA_Y(n, false);
    PA_YC(1) PA_YC(2) PA_YC(4) PA_YC(8) PA_YC(16) PA_YC(32) PA_YC(64) PA_YC(128) PA_YC(256)
#undef PA_YC
  }
#undef PA_Y
}
#undef PA_WITH_L

// The first index of the maximum of e[0..n) (n >= 1) and that maximum, four lanes at a time: each
// lane keeps its first index of its largest value, then the largest of the lanes with the lowest
// index among equal ones (a running scalar maximum is one long dependency chain, and a scan for
// the maximum's first index after it walked half the row again).
struct ArgMax {
  double e;
  int i;
};
PA_MP2D_HOT ArgMax row_argmax(const double* __restrict e, int n) {
  // Two sets of lanes, eight values a step: one set's compare and blends wait for the last
  // step's, so one set took a dependency chain's time.
  typedef long long v4l __attribute__((vector_size(32)));
  v4d m4 = {-1, -1, -1, -1}, n4 = m4, i4 = {0, 1, 2, 3}, j4 = {4, 5, 6, 7}, b4 = i4, c4 = j4;
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    const v4d v = ld4(e + i), w = ld4(e + i + 4);
    const v4l gv = v > m4, gw = w > n4;
    m4 = gv ? v : m4;
    b4 = gv ? i4 : b4;
    n4 = gw ? w : n4;
    c4 = gw ? j4 : c4;
    i4 += 8.0;
    j4 += 8.0;
  }
  if (i + 4 <= n) {
    const v4d v = ld4(e + i);
    const v4l gv = v > m4;
    m4 = gv ? v : m4;
    b4 = gv ? i4 : b4;
    i += 4;
  }
  // The lanes merged without branches (which of them holds the maximum is data, and the
  // mispredicted branches were most of a call): the larger of each pair, the first window of
  // equal ones, then across the lanes.
  const v4l gn = n4 > m4 || (n4 == m4 && c4 < b4);
  m4 = gn ? n4 : m4;
  b4 = gn ? c4 : b4;
  v4d mx = m4;
  for (const v4l sh : {v4l{2, 3, 0, 1}, v4l{1, 0, 3, 2}}) {
    const v4d o = __builtin_shuffle(mx, sh);
    mx = o > mx ? o : mx;
  }
  v4d bi = m4 == mx ? b4 : double(n) + v4d{};
  for (const v4l sh : {v4l{2, 3, 0, 1}, v4l{1, 0, 3, 2}}) {
    const v4d o = __builtin_shuffle(bi, sh);
    bi = o < bi ? o : bi;
  }
  ArgMax r{mx[0], static_cast<int>(bi[0])};
  for (; i < n; ++i) {
    const bool gt = e[i] > r.e;
    r.e = gt ? e[i] : r.e;
    r.i = gt ? i : r.i;
  }
  if (r.i >= n) r.i = n - 1;  // every value below -1 (never: energies are >= 0)
  return r;
}

// The larger of two maxima, the first window of equal ones.
ArgMax first_max(const ArgMax& a, const ArgMax& b) {
  return b.e > a.e || (b.e == a.e && b.i < a.i) ? b : a;
}

// Per window t: the larger of its best so far and kx bin jx's best (y bin jbest[t]), with its
// index jy * ncx + jx (as a double: the same lanes as the energies).
PA_MP2D_HOT void best_of(const double* __restrict e, const double* __restrict jbest, double ncx,
                         double jx, int n, double* __restrict wbest, double* __restrict wj) {
  for (int t = 0; t < n; ++t) {
    const double et = e[t], wb = wbest[t], jn = jbest[t] * ncx + jx, jo = wj[t];
    // Two selects on one condition are not if-converted by GCC 12; a 0/1 factor is (exact:
    // the indices are small integers).
    const double gt = et > wb ? 1.0 : 0.0;
    wbest[t] = et > wb ? et : wb;
    wj[t] = jo + gt * (jn - jo);
  }
}

PA_MP2D_HOT void max_into(const double* __restrict e, int n, double* __restrict m) {
  for (int t = 0; t < n; ++t) m[t] = e[t] > m[t] ? e[t] : m[t];
}

}  // namespace

struct Mp2D::Impl {
  struct State {
    // x transforms, re and im planes (im empty for real blocks): [top + y][c], c = jx * npx + ix,
    // row stride ncs; the rows above, below and past the array stay 0.
    std::unique_ptr<double[]> Are, Aim;
    std::vector<double> bestE;  // per window iy * npx + ix
    std::vector<int> bestJ;     // jy * ncx + jx (kept for the window match() asks about)
    std::vector<double> rowE;   // per window row: the maximum of bestE, at rowI
    std::vector<int> rowI;
    double maxE = -1;
    int maxI = 0;
  };
  int rows = 0, cols = 0;
  std::shared_ptr<const Layout> lay;
  Eigen::VectorXd r;
  int rs = 0;  // rT's column stride: pad(rows), not a power of two (cache sets)
  // The residual x major: column x (contiguous over y) at (x + xl) * rs, zero columns around the
  // array and zero rows past it, so the kernels read whole windows of four rows.
  std::vector<double> rT;
  std::vector<State> st;
  struct Tmp {
    std::vector<double> emax, jbest, wbest, wj;
  };
  static Tmp& tmp() {
    thread_local Tmp t;
    return t;
  }

  // Engines of one size come and go, one per shape: their arrays are kept for the next one, so
  // a first term allocates and zeroes nothing (at 128x128 the page faults of fresh arrays took
  // ~20 % of it). What the kernels never write (the zero pads) stays zero from the first use.
  struct Arrays {
    std::vector<State> st;
    std::vector<double> rT;
  };
  static std::mutex& pool_mu() {
    static std::mutex m;
    return m;
  }
  static std::map<const Layout*, std::vector<Arrays>>& pool() {
    static std::map<const Layout*, std::vector<Arrays>> p;  // layouts live as long as the process
    return p;
  }
  void acquire() {
    {
      std::lock_guard<std::mutex> g(pool_mu());
      auto& v = pool()[lay.get()];
      if (!v.empty()) {
        st = std::move(v.back().st);
        rT = std::move(v.back().rT);
        v.pop_back();
        rs = pad(rows);
        return;
      }
    }
    init();
  }
  ~Impl() {
    if (!lay || st.empty()) return;
    std::lock_guard<std::mutex> g(pool_mu());
    auto& v = pool()[lay.get()];
    if (v.size() < 4) v.push_back({std::move(st), std::move(rT)});  // a few engines at once
  }

  void init() {
    st.resize(lay->blocks.size());
    for (size_t bi = 0; bi < st.size(); ++bi) {
      const BlockLayout& b = lay->blocks[bi];
      State& s = st[bi];
      // Only what the x kernels never write is zeroed (the rows around the array, the columns
      // past ncols; all of im if the x bins are real): zeroing all took 9 % of a first term.
      const size_t n = static_cast<size_t>(b.arows) * static_cast<size_t>(b.ncs);
      s.Are.reset(new double[n]);
      s.Aim.reset(b.real ? nullptr : new double[n]);
      for (double* A : {s.Are.get(), s.Aim.get()}) {
        if (!A) continue;
        if (A == s.Aim.get() && b.ax.Lf <= 2) {
          std::fill(A, A + n, 0.0);
          continue;
        }
        const size_t ncs = static_cast<size_t>(b.ncs), y0 = static_cast<size_t>(b.top),
                     y1 = static_cast<size_t>(b.top + rows);
        std::fill(A, A + y0 * ncs, 0.0);
        std::fill(A + y1 * ncs, A + n, 0.0);
        for (size_t y = y0; y < y1; ++y)
          std::fill(A + y * ncs + static_cast<size_t>(b.ncols), A + (y + 1) * ncs, 0.0);
      }
      s.bestE.assign(static_cast<size_t>(b.ax.npos) * static_cast<size_t>(b.ay.npos), 0.0);
      s.bestJ.assign(s.bestE.size(), 0);
      s.rowE.assign(static_cast<size_t>(b.ay.npos), 0.0);
      s.rowI.assign(static_cast<size_t>(b.ay.npos), 0);
    }
    rs = pad(rows);
    rT.assign(static_cast<size_t>(rs) * static_cast<size_t>(lay->xl + cols + lay->xr), 0.0);
  }

  double& rt(int x, int y) {
    return rT[static_cast<size_t>(x + lay->xl) * static_cast<size_t>(rs) + static_cast<size_t>(y)];
  }

  void transpose_all() {
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < cols; ++x) rt(x, y) = r(y * cols + x);
  }

  // x transforms of rows [ya, yb) (widened to whole groups of four) at positions [ia, ib).
  void x_step(size_t bi, int ia, int ib, int ya, int yb) {
    const BlockLayout& b = lay->blocks[bi];
    State& s = st[bi];
    if (yb <= ya || ib <= ia) return;
    const int y0 = ya & ~3, y1 = round4(yb);
    double* Aim = b.real ? nullptr : s.Aim.get();
    x_any(b, ia, ib, rT.data(), rs, lay->xl, y0, y1, s.Are.get(), Aim);
  }

  // y transforms and energies of windows [ya, yb) x [ia, ib) (window indices), from A.
  // Track: also which bin is each window's best (bestJ); without, only bestE.
  template <bool Track = false>
  void y_step(size_t bi, int ia, int ib, int ya, int yb) {
    const BlockLayout& b = lay->blocks[bi];
    const Axis &ax = b.ax, &ay = b.ay;
    State& s = st[bi];
    const int npx = ax.npos, w = ib - ia;
    if (w <= 0 || yb <= ya) return;
    Tmp& T = tmp();
    auto &emax = T.emax, &jbest = T.jbest, &wbest = T.wbest, &wj = T.wj;
    emax.resize(static_cast<size_t>(b.ncs));
    jbest.resize(static_cast<size_t>(b.ncs));
    wbest.resize(static_cast<size_t>(w));
    wj.resize(static_cast<size_t>(w));
    const double* Are = s.Are.get();
    const double* Aim = b.real ? nullptr : s.Aim.get();
    for (int iy = ya; iy < yb; ++iy) {
      // Columns jx * npx + [ia, ib) for every jx, in groups of four (a group the previous run
      // already covered is not redone; the lanes past a run are other columns' true values).
      if (w == npx) {
        y_any<Track>(b, iy, 0, b.ncs, Are, Aim, emax.data(), jbest.data());
      } else {
        int done = 0;
        for (int jx = 0; jx < b.ncx; ++jx) {
          const int c0 = std::max(done, (jx * npx + ia) & ~3), c1 = round4(jx * npx + ib);
          if (c0 < c1) y_any<Track>(b, iy, c0, c1, Are, Aim, emax.data(), jbest.data());
          done = std::max(done, c1);
        }
      }
      // Best over kx per window (an exact tie keeps the lower kx).
      std::fill(wbest.begin(), wbest.end(), 0.0);
      if (Track) {
        std::fill(wj.begin(), wj.end(), 0.0);
        for (int jx = 0; jx < b.ncx; ++jx)
          best_of(emax.data() + jx * npx + ia, jbest.data() + jx * npx + ia, b.ncx, jx, w,
                  wbest.data(), wj.data());
      } else {
        for (int jx = 0; jx < b.ncx; ++jx) max_into(emax.data() + jx * npx + ia, w, wbest.data());
      }
      for (int t = 0; t < w; ++t) {
        const size_t wi = static_cast<size_t>(iy * npx + ia + t);
        s.bestE[wi] = wbest[static_cast<size_t>(t)];
        if (Track) s.bestJ[wi] = static_cast<int>(wj[static_cast<size_t>(t)]);
      }
      // The row's maximum and its first window: of the changed windows from wbest, of the others
      // from bestE (their values are unchanged: the old maximum, unless it was a changed window).
      // The changed windows are not read back from bestE: its element stores do not forward to
      // wide loads, and the stalls took 3 % of a plan.
      const size_t uy = static_cast<size_t>(iy);
      ArgMax m = row_argmax(wbest.data(), w);
      m.i += ia;
      if (w < npx) {
        const double* e = s.bestE.data() + uy * static_cast<size_t>(npx);
        const int old = s.rowI[uy] - iy * npx;
        if (old < ia || old >= ib) {
          m = first_max(m, {s.rowE[uy], old});
        } else {
          if (ia > 0) m = first_max(row_argmax(e, ia), m);
          if (ib < npx) {
            ArgMax right = row_argmax(e + ib, npx - ib);
            right.i += ib;
            m = first_max(m, right);
          }
        }
      }
      s.rowE[uy] = m.e;
      s.rowI[uy] = iy * npx + m.i;
    }
    s.maxE = -1;
    for (int iy = 0; iy < ay.npos; ++iy)
      if (s.rowE[static_cast<size_t>(iy)] > s.maxE) {
        s.maxE = s.rowE[static_cast<size_t>(iy)];
        s.maxI = s.rowI[static_cast<size_t>(iy)];
      }
  }

  // Full recomputation: the blocks are independent; from 1,024 modules on they are spread over
  // fork_join's threads (below, the handoff costs more than the blocks: 4x4 takes 2 us).
  void all() {
    transpose_all();
    update(0, 0, cols, rows, rows * cols >= 1024);
  }

  // The x and y steps of every block for a change over [x0, x1) x [y0, y1); with `share` the
  // blocks are spread over fork_join's threads (set_mp_threads), the costliest first.
  void update(int x0, int y0, int x1, int y1, bool share) {
    auto task = [this, x0, y0, x1, y1](int k) {
      const size_t bi = lay->order[static_cast<size_t>(k)];
      const BlockLayout& b = lay->blocks[bi];
      const auto tx = b.ax.touched(x0, x1 - x0);
      const auto ty = b.ay.touched(y0, y1 - y0);
      x_step(bi, tx.first, tx.second, y0, y1);
      y_step(bi, tx.first, tx.second, ty.first, ty.second);
    };
    const int n = static_cast<int>(st.size());
    if (share)
      detail::fork_join(n, task);
    else
      for (int k = 0; k < n; ++k) task(k);
  }
};

Mp2D::Mp2D(const Eigen::VectorXd& signal, int rows, int cols, const MpDictionary& dict)
    : impl_(new Impl) {
  impl_->rows = rows;
  impl_->cols = cols;
  impl_->lay = layout_for(rows, cols, dict);
  impl_->r = signal;
  impl_->acquire();
  impl_->all();
}
Mp2D::~Mp2D() = default;
const Eigen::VectorXd& Mp2D::residual() const {
  return impl_->r;
}
void Mp2D::reset(const Eigen::VectorXd& residual) {
  impl_->r = residual;
  impl_->all();
}

long Mp2D::atoms() const {
  long n = 0;
  for (const auto& b : impl_->lay->blocks)
    n += static_cast<long>(b.ax.npos) * b.ay.npos * b.ncx * b.ay.Lf;
  return n;
}

namespace {

// The seeds of AxisFit's recurrences, memoized: a pursuit's trials move one parameter, so most
// of their sincos and exp have been computed for the trial before (a sincos and two exps per
// axis and 32 modules were ~5 % of a 64x64 plan). Keyed by the arguments' bits (so the values
// are those the calls give), direct mapped.
struct SeedCache {
  struct Entry {
    uint64_t a = ~0ull, b = ~0ull;  // the arguments' bits (no double has these both)
    double u = 0, v = 0;
  };
  Entry e[128];
  static uint64_t bits(double d) {
    uint64_t u;
    std::memcpy(&u, &d, sizeof u);
    return u;
  }
  template <class F>
  Entry& get(double a, double b, F make) {
    const uint64_t ka = bits(a), kb = bits(b);
    const uint64_t h = (ka ^ (kb * 0x9E3779B97F4A7C15ull)) * 0xD6E8FEB86659FD93ull;
    Entry& x = e[h >> 57];
    if (x.a != ka || x.b != kb) {
      x.a = ka;
      x.b = kb;
      make(x);
    }
    return x;
  }
};

// One axis of a 2-D atom over its support [o, o + n) (gabor2d_rect's): w_i = g(x - p)
// e^{-2 pi i k x} at x = o + i, and the Gram sums S = sum g^2, Z = sum g^2 e^{4 pi i k x}.
struct AxisFit {
  int o = 0, n = 0;
  std::vector<double> wr, wi;  // w's real and imaginary parts
  double S = 0;
  cd Z = 0;
  void set(double s, double p, double k, int o0, int n0) {
    o = o0;
    n = n0;
    wr.resize(static_cast<size_t>(n));
    wi.resize(static_cast<size_t>(n));
    // The carrier by rotation and the envelope by its ratio recurrence (g(d + 1) = g(d) q,
    // q *= e^{-2c}), re-seeded every 32 modules: a sincos and an exp per module were a third of
    // a pursuit term; the recurrences drift by an ulp or so per step. The complex products are
    // written out (the values std::complex gives, without its NaN checks: this loop runs for
    // every trial of the pursuit).
    const bool fin = s < kInf;
    thread_local SeedCache carrier, envelope;
    const double c = fin ? kPi / (s * s) : 0.0;
    const double c2 = envelope.get(c, kInf, [&](SeedCache::Entry& x) { x.u = std::exp(-2 * c); }).u;
    // e^{-2 pi i k x} for x = x0 (the seeds) and the step (x = 1: the same product).
    auto polar_kx = [&](int x0) -> const SeedCache::Entry& {
      return carrier.get(k, x0, [&](SeedCache::Entry& x) {
        const cd e0 = std::polar(1.0, -2 * kPi * k * x0);
        x.u = e0.real();
        x.v = e0.imag();
      });
    };
    const double sr = polar_kx(1).u, si = polar_kx(1).v;
    // The envelope is cut where gauss_pi cuts it, 1.7724538509055159 |d| / s >= 4: that test
    // only grows with |d|, so the cut modules [0, lo) and [hi, n) are found from the ends, not
    // by a division per module.
    int lo = 0, hi = n;
    if (fin) {
      auto cut = [&](int i) { return 1.7724538509055159 * std::abs((o + i) - p) / s >= 4.0; };
      while (lo < n && cut(lo)) ++lo;
      while (hi > lo && cut(hi - 1)) --hi;
    }
    double Sa = 0, Zr = 0, Zi = 0;
    for (int i0 = 0; i0 < n; i0 += 32) {
      const int x0 = o + i0;
      const double d0 = x0 - p;
      const SeedCache::Entry& e0 = polar_kx(x0);
      double er = e0.u, ei = e0.v;
      const SeedCache::Entry& g0 = envelope.get(c, d0, [&](SeedCache::Entry& x) {
        x.u = std::exp(-c * d0 * d0);
        x.v = std::exp(-c * (2 * d0 + 1));
      });
      double gr = g0.u, q = g0.v;
      const int i1 = std::min(n, i0 + 32);
      for (int i = i0; i < i1; ++i) {
        const double g = !fin ? 1.0 : i < lo || i >= hi ? 0.0 : gr;
        wr[static_cast<size_t>(i)] = g * er;
        wi[static_cast<size_t>(i)] = g * ei;
        const double gg = g * g;
        Sa += gg;
        // g^2 conj(e^2)
        Zr += (er * er - ei * ei) * gg;
        Zi += -(er * ei + ei * er) * gg;
        // The next module's carrier and envelope.
        const double t = er * sr - ei * si;
        ei = er * si + ei * sr;
        er = t;
        gr *= q;
        q *= c2;
      }
    }
    S = Sa;
    Z = cd(Zr, Zi);
  }
  // w[i] * v, as std::complex multiplies (no NaN checks).
  cd mul(int i, cd v) const {
    const double a = wr[static_cast<size_t>(i)], b = wi[static_cast<size_t>(i)];
    return {a * v.real() - b * v.imag(), a * v.imag() + b * v.real()};
  }
};

// The least squares of the residual on span{e cos(2 pi th), e sin(2 pi th)}, from the atom's
// correlation X = sum e^{-2 pi i th} g r and both axes' Gram sums: the coefficients and the energy
// (ls_from), then the atom (match_of: its amplitude and phase).
PhaseLs ls_from(const AxisFit& fx, const AxisFit& fy, cd X) {
  const double S0 = fx.S * fy.S;
  const cd Z = fx.Z * fy.Z;
  return solve_ls(X.real(), -X.imag(), 0.5 * (S0 + Z.real()), 0.5 * (S0 - Z.real()),
                  0.5 * Z.imag());
}
Mp2DMatch match_of(const PhaseFit& f, double s, double px, double py, double kx, double ky) {
  Mp2DMatch m;
  m.atom = {f.a, s, px, py, kx, ky, f.phi};
  m.energy = f.energy;
  return m;
}

// sum_i fx.w[i] r(y, fx.o + i): the atom's x sum along row y, four lanes at a time and the
// lanes in order (the same sum on every machine). The pursuit's envelope trials sum a whole
// atom's area this way: a complex accumulator was half of a pursuit step.
PA_MP2D_HOT cd row_sum(const AxisFit& fx, const double* r, int cols, int y) {
  const double* __restrict row = r + static_cast<size_t>(y) * static_cast<size_t>(cols) + fx.o;
  const double* __restrict wr = fx.wr.data();
  const double* __restrict wi = fx.wi.data();
  v4d tr = {0, 0, 0, 0}, ti = tr;
  int i = 0;
  for (; i + 4 <= fx.n; i += 4) {
    const v4d v = ld4(row + i);
    tr += ld4(wr + i) * v;
    ti += ld4(wi + i) * v;
  }
  double sr = (tr[0] + tr[1]) + (tr[2] + tr[3]), si = (ti[0] + ti[1]) + (ti[2] + ti[3]);
  for (; i < fx.n; ++i) {
    sr += wr[i] * row[i];
    si += wi[i] * row[i];
  }
  return {sr, si};
}

}  // namespace

namespace {
// sum_j fy.w[j] r(fy.o + j, x) for the four columns x0 .. x0 + 3, a lane each (each lane's sum in
// the order of a column's own: the same values).
PA_MP2D_HOT void col_sums4(const AxisFit& fy, const double* r, int cols, int x0, cd* out) {
  v4d ur = {0, 0, 0, 0}, ui = ur;
  const double* p = r + static_cast<size_t>(fy.o) * static_cast<size_t>(cols) + x0;
  for (int j = 0; j < fy.n; ++j, p += cols) {
    const v4d v = ld4(p);
    ur += fy.wr[static_cast<size_t>(j)] * v;
    ui += fy.wi[static_cast<size_t>(j)] * v;
  }
  for (int i = 0; i < 4; ++i) out[i] = cd(ur[i], ui[i]);
}

// The correlation of a whole atom, its axes' factors set in fx and fy. The sums are separable,
// sum_y wy sum_x wx r(y, x): an exponential and a sincos per row and column instead of per module.
cd atom_sum(const double* r, int rows, int cols, double s, double px, double py, double kx,
            double ky, AxisFit& fx, AxisFit& fy) {
  const Rect rc = gabor2d_rect(s, px, py, rows, cols);
  fx.set(s, px, kx, rc.x0, rc.w);
  fy.set(s, py, ky, rc.y0, rc.h);
  cd X = 0;
  for (int j = 0; j < rc.h; ++j) X += fy.mul(j, row_sum(fx, r, cols, rc.y0 + j));
  return X;
}
}  // namespace

Mp2DMatch Mp2D::fit(double s, double px, double py, double kx, double ky) const {
  thread_local AxisFit fx, fy;
  const cd X = atom_sum(impl_->r.data(), impl_->rows, impl_->cols, s, px, py, kx, ky, fx, fy);
  return match_of(phase_of(ls_from(fx, fy, X)), s, px, py, kx, ky);
}

Mp2DMatch Mp2D::match() const {
  auto& I = *impl_;  // the chosen window's best bin is worked out here (y_step<true>)
  size_t bb = I.st.size();
  for (size_t bi = 0; bi < I.st.size(); ++bi)
    if (bb == I.st.size() || I.st[bi].maxE > I.st[bb].maxE) bb = bi;
  if (bb == I.st.size() || I.st[bb].maxE <= 0) return {};
  const BlockLayout& b = I.lay->blocks[bb];
  const int wi = I.st[bb].maxI;
  const int ix = wi % b.ax.npos, iy = wi / b.ax.npos;
  // The recomputation keeps only each window's largest energy: which bin it was, for this window
  // alone (the same transforms and energies, with the bins tracked).
  I.y_step<true>(bb, ix, ix + 1, iy, iy + 1);
  const int bj = I.st[bb].bestJ[static_cast<size_t>(wi)];
  const int jx = bj % b.ncx, jy = bj / b.ncx;
  double ky = double(jy) / b.ay.Lf;
  if (ky >= 0.5) ky -= 1.0;
  const double px = b.s < kInf ? b.ax.pos[static_cast<size_t>(ix)] : 0.0;
  const double py = b.s < kInf ? b.ay.pos[static_cast<size_t>(iy)] : 0.0;
  // Amplitude and phase in closed form from this atom's correlation (its window's y transform
  // of column (ix, jx) at bin jy) and its Gram matrix: no sum over the atom's support.
  const Axis &ax = b.ax, &ay = b.ay;
  const size_t uy = static_cast<size_t>(iy), c = static_cast<size_t>(jx * ax.npos + ix);
  const double* g = ay.g.data() + uy * static_cast<size_t>(ay.L);
  cd X = 0;
  for (int m = ay.m0[uy]; m < ay.m1[uy]; ++m) {
    const size_t row = static_cast<size_t>(ay.o0[uy] + m + b.top) * static_cast<size_t>(b.ncs) + c;
    const cd a = b.real ? cd(I.st[bb].Are[row]) : cd(I.st[bb].Are[row], I.st[bb].Aim[row]);
    X += g[m] * a * std::polar(1.0, -2 * kPi * double((jy * m) % ay.Lf) / ay.Lf);
  }
  const int cx = ax.cls[static_cast<size_t>(ix)], cy = ay.cls[uy];
  const double S0 = ax.S[static_cast<size_t>(cx)] * ay.S[static_cast<size_t>(cy)];
  const cd Z =
      ax.Z[static_cast<size_t>(cx * ax.Lf + jx)] * ay.Z[static_cast<size_t>(cy * ay.Lf + jy)];
  const PhaseFit f = solve_phase(X.real(), -X.imag(), 0.5 * (S0 + Z.real()), 0.5 * (S0 - Z.real()),
                                 0.5 * Z.imag());
  // The correlation is relative to the window's origin (x0, y0): phi = phi' - theta(x0, y0).
  const double th0 =
      double(jx) * ax.o0[static_cast<size_t>(ix)] / ax.Lf + double(jy) * ay.o0[uy] / ay.Lf;
  Mp2DMatch m;
  m.atom = {f.a, b.s, px, py, double(jx) / ax.Lf, ky, f.phi - th0 - std::floor(f.phi - th0)};
  m.energy = f.energy;
  return m;
}

Mp2DMatch Mp2D::refine(const Mp2DMatch& m0) const {
  Mp2DMatch best = m0;
  if (best.energy <= 0) return best;
  const int R = impl_->rows, C = impl_->cols;
  const double* r = impl_->r.data();
  const bool env = best.atom.s < kInf;
  double dp = env ? std::max(0.5, 0.25 * best.atom.s) : 0.0;
  double dk = env ? 0.25 / std::max(1.0, best.atom.s) : 0.5 / std::max(R, C);
  double dls = env ? 0.5 : 0.0;
  // Near kx, ky = 1/2 a narrow atom's cosine and sine parts are almost collinear, and the least
  // squares fit reaches a little more energy with an amplitude no frame can carry (A is at most
  // 32767 / 16384 strokes): the quantized plan then repeats a clamped, useless frame. The pursuit
  // keeps to amplitudes a frame can send.
  const double amax = std::max(best.atom.a, 32767.0 / kAmpPerStroke);
  // A trial moves one coordinate, so one axis' factors stay the best's: the residual's sums
  // along that axis with them are kept (T[y] = sum_x bx.w r(y, x) for the y moves, U[x] =
  // sum_y by.w r(y, x) for the x moves), and a trial costs one axis' length instead of the
  // atom's area. The y moves sum as fit() does, so their energies are fit()'s exactly; the x
  // moves sum the other way round (rounding apart the same).
  thread_local AxisFit bx, by, fx, fy;
  thread_local std::vector<cd> T, U;
  thread_local std::vector<char> hT, hU;
  T.resize(static_cast<size_t>(R));
  U.resize(static_cast<size_t>(C));
  hT.assign(static_cast<size_t>(R), 0);
  hU.assign(static_cast<size_t>(C), 0);
  auto set_x = [&](const Gabor2D& g, AxisFit& f) {
    const Rect rc = gabor2d_rect(g.s, g.px, g.py, R, C);
    f.set(g.s, g.px, g.kx, rc.x0, rc.w);
  };
  auto set_y = [&](const Gabor2D& g, AxisFit& f) {
    const Rect rc = gabor2d_rect(g.s, g.px, g.py, R, C);
    f.set(g.s, g.py, g.ky, rc.y0, rc.h);
  };
  set_x(best.atom, bx);
  set_y(best.atom, by);
  auto row = [&](int y) {
    if (!hT[static_cast<size_t>(y)]) {
      T[static_cast<size_t>(y)] = row_sum(bx, r, C, y);
      hT[static_cast<size_t>(y)] = 1;
    }
    return T[static_cast<size_t>(y)];
  };
  auto col = [&](int x) {
    if (!hU[static_cast<size_t>(x)]) {
      if (C >= 4) {
        // Four neighbouring columns at once (the trials' ranges are runs of columns).
        const int x0 = std::min(x & ~3, C - 4);
        col_sums4(by, r, C, x0, &U[static_cast<size_t>(x0)]);
        for (int i = 0; i < 4; ++i) hU[static_cast<size_t>(x0 + i)] = 1;
      } else {
        double ur = 0, ui = 0;
        for (int j = 0; j < by.n; ++j) {
          const double v = r[static_cast<size_t>(by.o + j) * C + x];
          ur += by.wr[static_cast<size_t>(j)] * v;
          ui += by.wi[static_cast<size_t>(j)] * v;
        }
        U[static_cast<size_t>(x)] = cd(ur, ui);
        hU[static_cast<size_t>(x)] = 1;
      }
    }
    return U[static_cast<size_t>(x)];
  };
  for (int round = 0; round < 4; ++round) {
    bool improved = true;
    for (int it = 0; improved && it < 3; ++it) {
      improved = false;
      for (int c = 0; c < 5; ++c) {
        if (!env && (c == 0 || c == 1 || c == 4)) continue;
        for (int sg : {-1, 1}) {
          Gabor2D g = best.atom;
          if (c == 0) g.px = std::clamp(g.px + sg * dp, 0.0, C - 1.0);
          if (c == 1) g.py = std::clamp(g.py + sg * dp, 0.0, R - 1.0);
          if (c == 2) g.kx = std::clamp(g.kx + sg * dk, 0.0, 0.5);
          if (c == 3) g.ky = std::clamp(g.ky + sg * dk, -0.5, 0.5);
          if (c == 4) {
            g.s *= std::exp2(sg * dls);
            if (g.s < 0.45 || g.s > 100.0) continue;
          }
          // A trial is compared by its energy; its amplitude and phase are worked out only when
          // it wins on energy (a hypot and an atan2 for most trials otherwise).
          cd X = 0;
          PhaseLs l;
          if (c == 0 || c == 2) {
            set_x(g, fx);
            for (int i = 0; i < fx.n; ++i) X += fx.mul(i, col(fx.o + i));
            l = ls_from(fx, by, X);
          } else if (c == 1 || c == 3) {
            set_y(g, fy);
            for (int j = 0; j < fy.n; ++j) X += fy.mul(j, row(fy.o + j));
            l = ls_from(bx, fy, X);
          } else {
            X = atom_sum(r, R, C, g.s, g.px, g.py, g.kx, g.ky, fx, fy);
            l = ls_from(fx, fy, X);
          }
          if (!(l.energy > best.energy * (1 + 1e-12))) continue;
          const PhaseFit f = phase_of(l);
          if (!(f.a <= amax)) continue;
          best = match_of(f, g.s, g.px, g.py, g.kx, g.ky);
          improved = true;
          // The moved axis' factors become the best's (the trial's, the same values); the sums
          // made with the old ones are stale.
          if (c == 0 || c == 2 || c == 4) {
            std::swap(bx, fx);
            std::fill(hT.begin(), hT.end(), 0);
          }
          if (c == 1 || c == 3 || c == 4) {
            std::swap(by, fy);
            std::fill(hU.begin(), hU.end(), 0);
          }
        }
      }
    }
    dp *= 0.5;
    dk *= 0.5;
    dls *= 0.5;
  }
  return best;
}

void Mp2D::subtract(const Rect& rc, const double* delta) {
  auto& I = *impl_;
  const int x0 = std::max(0, rc.x0), x1 = std::min(I.cols, rc.x0 + rc.w);
  const int y0 = std::max(0, rc.y0), y1 = std::min(I.rows, rc.y0 + rc.h);
  if (x1 <= x0 || y1 <= y0) return;
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      const double v = I.r(y * I.cols + x) - delta[(y - rc.y0) * rc.w + (x - rc.x0)];
      I.r(y * I.cols + x) = v;
      I.rt(x, y) = v;
    }
  // Only the changed rows' x transforms at the positions whose window overlaps the rectangle,
  // then those columns' y transforms at the window rows that overlap it. (Sharing the blocks of
  // an atom as wide as the array over the threads as well: 64x64 next term 106 -> 104 us wall
  // but 106 -> 147 us CPU, the handoffs and the helper's polling; not done.)
  I.update(x0, y0, x1, y1, false);
}

namespace detail {

namespace {

// mp2d's parts of the greedy loop (greedy.hpp).
struct Mp2DEngine {
  Mp2D mp;
  int rows, cols;
  explicit Mp2DEngine(const Shape& s) : mp(s.f, s.rows, s.cols), rows(s.rows), cols(s.cols) {}
  Mp2DMatch match() const { return mp.match(); }
  Mp2DMatch refine(const Mp2DMatch& m) const { return mp.refine(m); }
  static double energy(const Mp2DMatch& m) { return m.energy; }
  Support eval(const Mp2DMatch& m, std::vector<double>& d) const {
    const Rect rc = gabor2d_rect(m.atom.s, m.atom.px, m.atom.py, rows, cols);
    gabor2d_eval(m.atom, rc, d);
    return Support::rect(rc, cols);
  }
  void subtract(const Support& sp, const double* d) { mp.subtract(sp.rc, d); }
  const Eigen::VectorXd& residual() const { return mp.residual(); }
  FloatTerm term(const Mp2DMatch& m) const {
    const Gabor2D& g = m.atom;
    return {PA_K_T_GABOR2D, {g.a, g.s, g.px, g.py, g.kx, g.ky, g.phi}};
  }
  bool quantize(const Mp2DMatch& m, const QuantRun& q, pa_msg& msg, Support& out,
                std::vector<int32_t>& c) const {
    msg = gabor2d_fields(m.atom);
    const Gabor2D gq = gabor2d_decoded(msg);
    Gabor2D g2 = gq;
    g2.phi = mp.fit(gq.s, gq.px, gq.py, gq.kx, gq.ky).atom.phi;
    pa_msg alt = msg;
    alt.f[PA_T_GABOR2D_PHI] = gabor2d_fields(g2).f[PA_T_GABOR2D_PHI];
    if (gq.kx != m.atom.kx && -gq.kx != m.atom.kx) {
      // kx was folded or clamped (x Nyquist is not expressible): only the re-fitted phase fits.
      msg = alt;
    }
    // The support as the modules compute it (positions rounded): one module more each side.
    const Rect r0 = gabor2d_rect(gq.s, gq.px, gq.py, rows, cols);
    Rect rc{std::max(0, r0.x0 - 1), std::max(0, r0.y0 - 1), 0, 0};
    rc.w = std::min(cols, r0.x0 + r0.w + 1) - rc.x0;
    rc.h = std::min(rows, r0.y0 + r0.h + 1) - rc.y0;
    out = Support::rect(rc, cols);
    thread_local std::vector<double> rhu;
    residual_hu(q, out, rhu);
    const EvalFn eval = [&](const pa_msg& mm, std::vector<int32_t>& o) {
      q.pred.eval_rect(mm, rc.x0, rc.y0, rc.w, rc.h, o);
    };
    std::vector<int32_t> c2;
    const double e_msg = fit_amplitude(msg, PA_T_GABOR2D_A, rhu, eval, c);
    // Often the re-fitted phase is the rounded one: the same frame needs no second fit.
    if (alt.f[PA_T_GABOR2D_PHI] != msg.f[PA_T_GABOR2D_PHI] &&
        fit_amplitude(alt, PA_T_GABOR2D_A, rhu, eval, c2) < e_msg) {
      msg = alt;
      c.swap(c2);
    }
    double e0 = 0;
    for (double v : rhu) e0 += v * v;
    if (msg.f[PA_T_GABOR2D_A] == 0 || !(sse_hu(rhu, c) < e0)) {
      // What is left is a few hu the fitted phase cannot reach at amplitude +-1 or more (e.g.
      // the peak's last hu): every phase of the same atom, the best that lowers the error.
      pa_msg t = msg;
      double best = e0;
      for (int32_t ph = 0; ph < 128; ++ph) {
        t.f[PA_T_GABOR2D_PHI] = ph;
        fit_amplitude(t, PA_T_GABOR2D_A, rhu, eval, c2);
        const double e = sse_hu(rhu, c2);
        if (t.f[PA_T_GABOR2D_A] != 0 && e < best) {
          best = e;
          msg = t;
          c.swap(c2);
        }
      }
      if (!(best < e0)) return false;
    }
    return msg.f[PA_T_GABOR2D_A] != 0;
  }
};

}  // namespace

Plan plan_mp2d(const Shape& s, const Options& o) {
  Plan p;
  p.method = Method::Mp2d;
  p.rows = s.rows;
  p.cols = s.cols;
  greedy_plan<Mp2DEngine>(s, o, p);
  return p;
}

}  // namespace detail
}  // namespace pinarray::planners
