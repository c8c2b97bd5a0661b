// Matching pursuit with 2-D Gabor atoms over (x, y): separable windowed transforms (a short-time
// transform along x per row, then one along y per (x position, kx) column), local updates after
// each atom, and the mp2d planner on top of it.
//
// The atom g(x - px) g(y - py) e^{2 pi i (kx x + ky y)} is separable, so its correlation is a
// windowed transform along x of every row (A[y][ix, kx]), then one along y of every column of A
// at each y position. Both are folded onto Lf bins by the index inside the window and run as
// batched FFTW transforms; the energy of the best phase is a quadratic form of the correlation
// whose coefficients (the Gram inverse, exact) depend only on the window's clipping class and the
// bins, tabulated once per size. After an atom, only the changed rows' x transforms at the
// positions whose window meets it are redone, then those columns' y transforms at the window
// rows that meet it.
//
// The dictionary (MpDictionary's 2-D defaults): positions one scale apart (hop_2d 1) and bins
// 1 / (2 s) (bins_2d 2, no 8-bin floor). The one before (positions half a scale apart, at least 8
// bins even for a 3-module window) had ~32 atoms per module and scale, 780,352 at 64x64, far more
// redundant than the 1-D one (~2); this one has 54,336 there. The 4x4 and 16x16 message counts
// stay within a few messages (docs/bench/planners.md), the peak still reaches 0 in 2 messages.
#include <algorithm>  // std::clamp, std::fill, std::max, std::min, std::stable_sort
#include <cmath>      // std::exp2, std::ceil, std::lround
#include <complex>    // std::complex
#include <cstring>    // std::memset
#include <map>        // std::map
#include <memory>     // std::shared_ptr, std::unique_ptr
#include <mutex>      // std::mutex, std::lock_guard
#include <tuple>      // std::tuple

#include <fftw3.h>  // fftw_plan_guru_dft(_r2c), fftw_execute_dft(_r2c)

#include "fftw_util.hpp"  // fftw_lock
#include "fork_join.hpp"  // fork_join
#include "greedy.hpp"     // greedy_plan, Support
#include "internal.hpp"   // plan_mp2d, QuantRun
#include "simd.hpp"       // PA_CLONES
#include "pinarray/planners/mp.hpp"

// Hot loops: AVX2 where the CPU has it, the baseline elsewhere (simd.hpp: x86-64 only, not under
// sanitizers; no FMA).
#define PA_MP2D_HOT PA_CLONES("default", "avx2")

namespace pinarray::planners {

using cd = std::complex<double>;

namespace {

// At most this many transforms per FFTW call (bounds the scratch buffers; full recomputations
// are cut into chunks of window rows / positions).
constexpr int kBatch = 512;

// fftw_malloc'd doubles (SIMD aligned, so every execution has the alignment the plans were made
// with).
struct FftwBuf {
  double* p = nullptr;
  size_t n = 0;
  FftwBuf() = default;
  FftwBuf(const FftwBuf&) = delete;
  FftwBuf& operator=(const FftwBuf&) = delete;
  ~FftwBuf() { fftw_free(p); }
  double* get(size_t want) {
    if (want > n) {
      fftw_free(p);
      n = std::max(want, 2 * n);
      p = fftw_alloc_real(n);
    }
    return p;
  }
};

// One axis of a block: per position the window (the envelope's support clipped to the array,
// or the whole axis for the cosines), folded onto Lf bins by the index inside the window, so
// bin j is the correlation with e^{-2 pi i j (x - o0) / Lf}.
struct Axis {
  int extent = 0, L = 0, Lf = 1, h = 0, step = 1, npos = 0;
  bool full = false;
  std::vector<int> pos, o0, m0, m1;  // position, window origin, valid m range [m0, m1)
  std::vector<double> g;             // npos x L envelope (0 outside the array)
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
};

// Per block: s, both axes and the quadratic form of every atom's energy, per y class, y bin and
// column c = jx * npx + ix: E = qa qu^2 + qb qu qv + qc qv^2 (qu + i qv the conjugate
// correlation) is the energy of the best phase (pair_energy: the Gram inverse, or the 1-D fit
// where the cosine and sine parts are collinear).
struct BlockLayout {
  double s = kInf;
  Axis ax, ay;
  int ncx = 1, ncols = 0;
  // Lf <= 2 on both axes (s <= 1): the bins are 0 and 1/2, the window's carriers +-1, so every
  // correlation is real: A and the y batches hold real values, the transforms are real (R2HC).
  bool real = false;
  std::vector<double> qa, qb, qc;  // [cls_y][jy][c]
};

enum PlanKind { kC2C, kR2C, kR2HC };  // in place, out of place (interleaved out), in place

struct PlanKey {
  int kind, Lf, count;
  bool operator<(const PlanKey& o) const {
    return std::tie(kind, Lf, count) < std::tie(o.kind, o.Lf, o.count);
  }
};

// The dictionary's tables for one (rows, cols, dictionary), shared by every engine of that size,
// and the batched FFTW plans (`count` transforms of length Lf at stride count: element k of
// transform i at k * count + i; complex interleaved, where FFTW's SIMD codelets run along the
// batch: 2-3x faster than split arrays for these lengths).
struct Layout {
  int rows = 0, cols = 0;
  size_t batch_max = 0;  // >= Lf * count of any transform batch of this layout (scratch sizes)
  std::vector<BlockLayout> blocks;
  std::vector<size_t> order;  // blocks by decreasing work (full recomputation)
  mutable std::mutex mu;
  mutable std::map<PlanKey, fftw_plan> plans;
  mutable FftwBuf pin, pz;  // planning arrays (FFTW_ESTIMATE does not touch them)
  Layout() = default;
  Layout(const Layout&) = delete;
  Layout& operator=(const Layout&) = delete;
  ~Layout() {
    std::lock_guard<std::mutex> g(detail::fftw_lock());
    for (auto& kv : plans) fftw_destroy_plan(kv.second);
  }
  fftw_plan plan(int kind, int Lf, int count) const {
    std::lock_guard<std::mutex> g(mu);
    fftw_plan& p = plans[{kind, Lf, count}];
    if (p) return p;
    std::lock_guard<std::mutex> gf(detail::fftw_lock());
    fftw_iodim dim{Lf, count, count}, many{count, 1, 1};
    double *in = pin.get(batch_max), *z = pz.get(2 * batch_max);
    auto* zc = reinterpret_cast<fftw_complex*>(z);
    // fftw_malloc'd like the engines' scratch: the same alignment.
    const fftw_r2r_kind hc = FFTW_R2HC;
    if (kind == kR2C)
      p = fftw_plan_guru_dft_r2c(1, &dim, 1, &many, in, zc, FFTW_ESTIMATE);
    else if (kind == kR2HC)
      p = fftw_plan_guru_r2r(1, &dim, 1, &many, in, in, &hc, FFTW_ESTIMATE);
    else
      p = fftw_plan_guru_dft(1, &dim, 1, &many, zc, zc, FFTW_FORWARD, FFTW_ESTIMATE);
    return p;
  }
};

// Batches are padded (zeros) to a multiple of 8 transforms, so that every row of a batch is as
// aligned as its start, and to an odd multiple of 8: rows a power of two apart share cache sets
// (FFTW takes 4x longer over 2048 transforms of 16 points at stride 2048 than at stride 2056).
int pad(int count) {
  const int n = (count + 7) / 8;
  return 8 * (n % 2 ? n : n + 1);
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
  b.real = ax.Lf <= 2 && ay.Lf <= 2;
  const size_t n = ay.S.size() * static_cast<size_t>(ay.Lf) * static_cast<size_t>(b.ncols);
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
          const size_t k = (cy * ay.Lf + jy) * b.ncols + jx * ax.npos + ix;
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
    // Batches hold at most max(kBatch, one row's or one window row's transforms).
    const size_t most = static_cast<size_t>(pad(std::max({kBatch, rows, b.ncols})));
    L->batch_max = std::max(L->batch_max, static_cast<size_t>(std::max(b.ax.Lf, b.ay.Lf)) * most);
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
  // Never destroyed: a layout's destructor takes FFTW's lock, which may be gone at exit.
  static auto& cache = *new std::map<Key, std::shared_ptr<const Layout>>;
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

// dst[i] = w src[i]
PA_MP2D_HOT void scale(double* __restrict dst, const double* __restrict src, double w, int n) {
  for (int i = 0; i < n; ++i) dst[i] = w * src[i];
}

// dst[i] += w src[i]
PA_MP2D_HOT void axpy(double* __restrict dst, const double* __restrict src, double w, int n) {
  for (int i = 0; i < n; ++i) dst[i] += w * src[i];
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

// The same for real correlations (qv = 0: E = qa qu^2).
PA_MP2D_HOT void energies_re(const double* __restrict z, const double* __restrict qa, int n,
                             double jy, double* __restrict emax, double* __restrict jbest) {
  for (int i = 0; i < n; ++i) {
    const double e = qa[i] * z[i] * z[i];
    const double em = emax[i], jo = jbest[i];
    const double gt = e > em ? 1.0 : 0.0;  // see best_of
    emax[i] = e > em ? e : em;
    jbest[i] = jo + gt * (jy - jo);
  }
}

// max(-1, e[0..n))
PA_MP2D_HOT double row_max(const double* __restrict e, int n) {
  double m = -1;
  for (int i = 0; i < n; ++i) m = e[i] > m ? e[i] : m;
  return m;
}

// dst[i] = src[i * stride]
void gather(double* __restrict dst, const double* __restrict src, int stride, int n) {
  for (int i = 0; i < n; ++i) dst[i] = src[static_cast<size_t>(i) * static_cast<size_t>(stride)];
}

// Complex dst[i] = src[i * stride] (interleaved), and from real values.
void gather2(double* __restrict dst, const double* __restrict src, int stride, int n) {
  for (int i = 0; i < n; ++i) {
    dst[2 * i] = src[2 * static_cast<size_t>(i) * static_cast<size_t>(stride)];
    dst[2 * i + 1] = src[2 * static_cast<size_t>(i) * static_cast<size_t>(stride) + 1];
  }
}
void gather_real(double* __restrict dst, const double* __restrict src, int stride, int n) {
  for (int i = 0; i < n; ++i) {
    dst[2 * i] = src[static_cast<size_t>(i) * static_cast<size_t>(stride)];
    dst[2 * i + 1] = 0.0;
  }
}

// Maxima only (the bulk of a recomputation: which bin won is needed for one window, the chosen
// one, and Mp2D::match gets it by y_step<true> on that window alone).
PA_MP2D_HOT void energies_max(const double* __restrict z, const double* __restrict qa,
                              const double* __restrict qb, const double* __restrict qc, int n,
                              double* __restrict emax) {
  for (int i = 0; i < n; ++i) {
    const double qu = z[2 * i], qv = -z[2 * i + 1];
    const double e = qa[i] * qu * qu + qb[i] * qu * qv + qc[i] * qv * qv;
    emax[i] = e > emax[i] ? e : emax[i];
  }
}
PA_MP2D_HOT void energies_re_max(const double* __restrict z, const double* __restrict qa, int n,
                                 double* __restrict emax) {
  for (int i = 0; i < n; ++i) {
    const double e = qa[i] * z[i] * z[i];
    emax[i] = e > emax[i] ? e : emax[i];
  }
}
PA_MP2D_HOT void max_into(const double* __restrict e, int n, double* __restrict m) {
  for (int t = 0; t < n; ++t) m[t] = e[t] > m[t] ? e[t] : m[t];
}

// Energy of every atom of one y bin over n columns; the running maximum over y bins per column.
PA_MP2D_HOT void energies(const double* __restrict z, const double* __restrict qa,
                          const double* __restrict qb, const double* __restrict qc, int n,
                          double jy, double* __restrict emax, double* __restrict jbest) {
  for (int i = 0; i < n; ++i) {
    const double qu = z[2 * i], qv = -z[2 * i + 1];
    const double e = qa[i] * qu * qu + qb[i] * qu * qv + qc[i] * qv * qv;
    const double em = emax[i], jo = jbest[i];
    const double gt = e > em ? 1.0 : 0.0;  // see best_of
    emax[i] = e > em ? e : em;
    jbest[i] = jo + gt * (jy - jo);
  }
}

}  // namespace

struct Mp2D::Impl {
  struct State {
    std::unique_ptr<double[]> A;  // x transforms, complex interleaved: [y][c], c = jx * npx + ix
    std::vector<double> bestE;    // per window iy * npx + ix
    std::vector<int> bestJ;       // jy * ncx + jx
    std::vector<double> rowE;     // per window row: the maximum of bestE, at rowI
    std::vector<int> rowI;
    double maxE = -1;
    int maxI = 0;
  };
  int rows = 0, cols = 0;
  std::shared_ptr<const Layout> lay;
  Eigen::VectorXd r;
  int rs = 0;              // rT's column stride: pad(rows), not a power of two (cache sets)
  std::vector<double> rT;  // the residual x major (column x contiguous over y)
  std::vector<State> st;
  // Scratch of this thread's engines (used only inside one call): the x transforms' real input,
  // and complex batches (the x transforms' output, the y transforms in place).
  static FftwBuf& scratch_in() {
    thread_local FftwBuf b;
    return b;
  }
  static FftwBuf& scratch_z() {
    thread_local FftwBuf b;
    return b;
  }
  struct Tmp {
    std::vector<double> emax, jbest, wbest, wj;
  };
  static Tmp& tmp() {
    thread_local Tmp t;
    return t;
  }

  void init() {
    st.resize(lay->blocks.size());
    for (size_t bi = 0; bi < st.size(); ++bi) {
      const BlockLayout& b = lay->blocks[bi];
      State& s = st[bi];
      // Not initialised: every x transform is written before it is read.
      s.A.reset(
          new double[(b.real ? 1 : 2) * static_cast<size_t>(rows) * static_cast<size_t>(b.ncols)]);
      s.bestE.assign(static_cast<size_t>(b.ax.npos) * static_cast<size_t>(b.ay.npos), 0.0);
      s.bestJ.assign(s.bestE.size(), 0);
      s.rowE.assign(static_cast<size_t>(b.ay.npos), 0.0);
      s.rowI.assign(static_cast<size_t>(b.ay.npos), 0);
    }
  }

  void transpose_all() {
    rs = pad(rows);
    rT.resize(static_cast<size_t>(rs) * static_cast<size_t>(cols));
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < cols; ++x)
        rT[static_cast<size_t>(x) * rs + static_cast<size_t>(y)] = r(y * cols + x);
  }

  // x transforms of rows [ya, yb) at positions [ia, ib) into A. In a batch, transform
  // (ix - i0) * nrp + (y - ya): one position's rows together (the fold runs along y), nrp an odd
  // multiple of 8 >= nr so that reading them back across positions does not hit one cache set.
  void x_step(size_t bi, int ia, int ib, int ya, int yb) {
    const BlockLayout& b = lay->blocks[bi];
    const Axis& a = b.ax;
    State& s = st[bi];
    const int nr = yb - ya, Lf = a.Lf, npx = a.npos, nrp = pad(nr);
    if (nr <= 0 || ib <= ia) return;
    const int chunk = std::max(1, kBatch / nrp);
    for (int i0 = ia; i0 < ib; i0 += chunk) {
      const int i1 = std::min(ib, i0 + chunk), count = pad((i1 - i0) * nrp);
      const size_t n = static_cast<size_t>(Lf) * static_cast<size_t>(count);
      double* in = scratch_in().get(lay->batch_max);
      std::memset(in, 0, n * sizeof(double));
      for (int ix = i0; ix < i1; ++ix) {
        const size_t ii = static_cast<size_t>(ix);
        const double* g = a.g.data() + ii * static_cast<size_t>(a.L);
        double* col = in + static_cast<size_t>((ix - i0) * nrp);
        for (int m = a.m0[ii]; m < a.m1[ii]; ++m)
          axpy(col + static_cast<size_t>(m & (Lf - 1)) * static_cast<size_t>(count),
               rT.data() + static_cast<size_t>(a.o0[ii] + m) * static_cast<size_t>(rs) +
                   static_cast<size_t>(ya),
               g[m], nr);
      }
      double* out = scratch_z().get(2 * lay->batch_max);
      if (b.real) {
        if (Lf > 1) fftw_execute_r2r(lay->plan(kR2HC, Lf, count), in, in);  // [X0, X1], real
      } else if (Lf > 1) {
        fftw_execute_dft_r2c(lay->plan(kR2C, Lf, count), in, reinterpret_cast<fftw_complex*>(out));
      }
      // Into A[y][jx * npx + ix]: contiguous writes, reads nrp apart.
      const size_t cw = b.real ? 1 : 2;
      for (int yl = 0; yl < nr; ++yl) {
        double* arow = s.A.get() + cw * static_cast<size_t>(ya + yl) * b.ncols;
        for (int jx = 0; jx < b.ncx; ++jx) {
          const size_t src =
              static_cast<size_t>(jx) * static_cast<size_t>(count) + static_cast<size_t>(yl);
          const size_t dst = cw * static_cast<size_t>(jx * npx + i0);
          if (b.real)
            gather(arow + dst, in + src, nrp, i1 - i0);
          else if (Lf > 1)
            gather2(arow + dst, out + 2 * src, nrp, i1 - i0);
          else
            gather_real(arow + dst, in + src, nrp, i1 - i0);
        }
      }
    }
  }

  // y transforms and energies of windows [ya, yb) x [ia, ib) (window indices), from A.
  // Track: also which bin is each window's best (bestJ); without, only bestE.
  template <bool Track = false>
  void y_step(size_t bi, int ia, int ib, int ya, int yb) {
    const BlockLayout& b = lay->blocks[bi];
    const Axis &ax = b.ax, &ay = b.ay;
    State& s = st[bi];
    const int npx = ax.npos, w = ib - ia, nsel = b.ncx * w, Lf = ay.Lf;
    if (w <= 0 || yb <= ya) return;
    // Columns (jx, ia..ib) are contiguous in A: one run when all positions are selected.
    const bool one_run = w == npx;
    const int runs = one_run ? 1 : b.ncx, run_len = one_run ? nsel : w;
    const int chunk = std::max(1, kBatch / nsel);
    Tmp& T = tmp();
    auto &emax = T.emax, &jbest = T.jbest, &wbest = T.wbest, &wj = T.wj;
    emax.resize(static_cast<size_t>(nsel));
    jbest.resize(static_cast<size_t>(nsel));
    wbest.resize(static_cast<size_t>(w));
    wj.resize(static_cast<size_t>(w));
    for (int i0 = ya; i0 < yb; i0 += chunk) {
      const int i1 = std::min(yb, i0 + chunk), count = pad((i1 - i0) * nsel);
      const size_t n = static_cast<size_t>(Lf) * static_cast<size_t>(count);
      const size_t cw = b.real ? 1 : 2;  // doubles per value
      double* F = b.real ? scratch_in().get(lay->batch_max) : scratch_z().get(2 * lay->batch_max);
      (void)n;
      const size_t used = static_cast<size_t>((i1 - i0) * nsel);
      for (int k = 0; k < Lf; ++k)  // the padding transforms
        std::memset(F + cw * (static_cast<size_t>(k) * count + used), 0,
                    cw * (static_cast<size_t>(count) - used) * sizeof(double));
      for (int iy = i0; iy < i1; ++iy) {
        const size_t ii = static_cast<size_t>(iy);
        const double* g = ay.g.data() + ii * static_cast<size_t>(ay.L);
        const size_t w0 = static_cast<size_t>((iy - i0) * nsel);
        // The first Lf rows of a window that spans Lf or more set the bins (no zeroing pass).
        const bool spans = ay.m1[ii] - ay.m0[ii] >= Lf;
        if (!spans)
          for (int k = 0; k < Lf; ++k)
            std::memset(F + cw * (static_cast<size_t>(k) * count + w0), 0,
                        cw * static_cast<size_t>(nsel) * sizeof(double));
        for (int m = ay.m0[ii]; m < ay.m1[ii]; ++m) {
          const size_t row = static_cast<size_t>(ay.o0[ii] + m) * static_cast<size_t>(b.ncols);
          const size_t dst = static_cast<size_t>(m & (Lf - 1)) * static_cast<size_t>(count) + w0;
          const bool first = spans && m < ay.m0[ii] + Lf;
          for (int k = 0; k < runs; ++k) {
            const size_t c = row + static_cast<size_t>(k * npx + ia);
            const size_t d = dst + static_cast<size_t>(k * run_len);
            const int len = static_cast<int>(cw) * run_len;
            if (first)
              scale(F + cw * d, s.A.get() + cw * c, g[m], len);
            else
              axpy(F + cw * d, s.A.get() + cw * c, g[m], len);
          }
        }
      }
      if (Lf > 1 && b.real) {
        fftw_execute_r2r(lay->plan(kR2HC, Lf, count), F, F);
      } else if (Lf > 1) {
        auto* Fc = reinterpret_cast<fftw_complex*>(F);
        fftw_execute_dft(lay->plan(kC2C, Lf, count), Fc, Fc);
      }
      for (int iy = i0; iy < i1; ++iy) {
        const size_t cy = static_cast<size_t>(ay.cls[static_cast<size_t>(iy)]);
        std::fill(emax.begin(), emax.end(), 0.0);
        if (Track) std::fill(jbest.begin(), jbest.end(), 0.0);
        for (int jy = 0; jy < Lf; ++jy) {
          const size_t f = static_cast<size_t>(jy) * static_cast<size_t>(count) +
                           static_cast<size_t>((iy - i0) * nsel);
          const size_t q = (cy * static_cast<size_t>(Lf) + static_cast<size_t>(jy)) *
                           static_cast<size_t>(b.ncols);
          for (int k = 0; k < runs; ++k) {
            const size_t qk = q + static_cast<size_t>(k * npx + ia);
            const size_t fk = f + static_cast<size_t>(k * run_len);
            if (!Track && b.real)
              energies_re_max(F + fk, b.qa.data() + qk, run_len, emax.data() + k * run_len);
            else if (!Track)
              energies_max(F + 2 * fk, b.qa.data() + qk, b.qb.data() + qk, b.qc.data() + qk,
                           run_len, emax.data() + k * run_len);
            else if (b.real)
              energies_re(F + fk, b.qa.data() + qk, run_len, jy, emax.data() + k * run_len,
                          jbest.data() + k * run_len);
            else
              energies(F + 2 * fk, b.qa.data() + qk, b.qb.data() + qk, b.qc.data() + qk, run_len,
                       jy, emax.data() + k * run_len, jbest.data() + k * run_len);
          }
        }
        // Best over kx per window (an exact tie keeps the lower kx).
        std::fill(wbest.begin(), wbest.end(), 0.0);
        if (Track) {
          std::fill(wj.begin(), wj.end(), 0.0);
          for (int jx = 0; jx < b.ncx; ++jx)
            best_of(emax.data() + jx * w, jbest.data() + jx * w, b.ncx, jx, w, wbest.data(),
                    wj.data());
        } else {
          for (int jx = 0; jx < b.ncx; ++jx) max_into(emax.data() + jx * w, w, wbest.data());
        }
        for (int t = 0; t < w; ++t) {
          const size_t wi = static_cast<size_t>(iy * npx + ia + t);
          s.bestE[wi] = wbest[static_cast<size_t>(t)];
          if (Track) s.bestJ[wi] = static_cast<int>(wj[static_cast<size_t>(t)]);
        }
      }
    }
    for (int iy = ya; iy < yb; ++iy) {
      // The row's maximum (a vectorized reduction), then its first window.
      const double* e = s.bestE.data() + static_cast<size_t>(iy) * static_cast<size_t>(npx);
      const double m = row_max(e, npx);
      int ix = 0;
      while (ix + 1 < npx && e[ix] != m) ++ix;
      s.rowE[static_cast<size_t>(iy)] = m;
      s.rowI[static_cast<size_t>(iy)] = iy * npx + ix;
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
  impl_->init();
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

Mp2DMatch Mp2D::fit(double s, double px, double py, double kx, double ky) const {
  // The least squares of the residual on span{e cos(2 pi th), e sin(2 pi th)} over the atom's
  // support, th = kx x + ky y: the sums are separable, sum_y gy w_y sum_x gx w_x r(y, x) with
  // w = e^{-2 pi i th}, and the Gram matrix from sum g^2 and sum g^2 e^{4 pi i th} per axis; an
  // exponential and a sincos per row and column instead of per module (the pursuit step calls
  // this ~100 times per atom).
  const Rect rc = gabor2d_rect(s, px, py, impl_->rows, impl_->cols);
  thread_local std::vector<cd> wx, wy;
  wx.resize(static_cast<size_t>(rc.w));
  wy.resize(static_cast<size_t>(rc.h));
  double sx = 0, sy = 0;
  cd zx = 0, zy = 0;
  for (int i = 0; i < rc.w; ++i) {
    const int x = rc.x0 + i;
    const double g = gauss_pi(x - px, s);
    const cd e = std::polar(1.0, -2 * kPi * kx * x);
    wx[static_cast<size_t>(i)] = g * e;
    sx += g * g;
    zx += g * g * std::conj(e * e);
  }
  for (int j = 0; j < rc.h; ++j) {
    const int y = rc.y0 + j;
    const double g = gauss_pi(y - py, s);
    const cd e = std::polar(1.0, -2 * kPi * ky * y);
    wy[static_cast<size_t>(j)] = g * e;
    sy += g * g;
    zy += g * g * std::conj(e * e);
  }
  cd X = 0;
  for (int j = 0; j < rc.h; ++j) {
    const double* row = impl_->r.data() + (rc.y0 + j) * impl_->cols + rc.x0;
    cd t = 0;
    for (int i = 0; i < rc.w; ++i) t += wx[static_cast<size_t>(i)] * row[i];
    X += wy[static_cast<size_t>(j)] * t;
  }
  const double S0 = sx * sy;
  const cd Z = zx * zy;
  const PhaseFit f = solve_phase(X.real(), -X.imag(), 0.5 * (S0 + Z.real()), 0.5 * (S0 - Z.real()),
                                 0.5 * Z.imag());
  Mp2DMatch m;
  m.atom = {f.a, s, px, py, kx, ky, f.phi};
  m.energy = f.energy;
  return m;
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
    const size_t row = static_cast<size_t>(ay.o0[uy] + m) * static_cast<size_t>(b.ncols) + c;
    const cd a = b.real ? cd(I.st[bb].A[row]) : cd(I.st[bb].A[2 * row], I.st[bb].A[2 * row + 1]);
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
  const bool env = best.atom.s < kInf;
  double dp = env ? std::max(0.5, 0.25 * best.atom.s) : 0.0;
  double dk = env ? 0.25 / std::max(1.0, best.atom.s) : 0.5 / std::max(impl_->rows, impl_->cols);
  double dls = env ? 0.5 : 0.0;
  // Near kx, ky = 1/2 a narrow atom's cosine and sine parts are almost collinear, and the least
  // squares fit reaches a little more energy with an amplitude no frame can carry (A is at most
  // 32767 / 16384 strokes): the quantized plan then repeats a clamped, useless frame. The pursuit
  // keeps to amplitudes a frame can send.
  const double amax = std::max(best.atom.a, 32767.0 / kAmpPerStroke);
  for (int round = 0; round < 4; ++round) {
    bool improved = true;
    for (int it = 0; improved && it < 3; ++it) {
      improved = false;
      for (int c = 0; c < 5; ++c) {
        if (!env && (c == 0 || c == 1 || c == 4)) continue;
        for (int sg : {-1, 1}) {
          Gabor2D g = best.atom;
          if (c == 0) g.px = std::clamp(g.px + sg * dp, 0.0, impl_->cols - 1.0);
          if (c == 1) g.py = std::clamp(g.py + sg * dp, 0.0, impl_->rows - 1.0);
          if (c == 2) g.kx = std::clamp(g.kx + sg * dk, 0.0, 0.5);
          if (c == 3) g.ky = std::clamp(g.ky + sg * dk, -0.5, 0.5);
          if (c == 4) {
            g.s *= std::exp2(sg * dls);
            if (g.s < 0.45 || g.s > 100.0) continue;
          }
          const Mp2DMatch t = fit(g.s, g.px, g.py, g.kx, g.ky);
          if (t.energy > best.energy * (1 + 1e-12) && t.atom.a <= amax) {
            best = t;
            improved = true;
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
      I.rT[static_cast<size_t>(x) * I.rs + static_cast<size_t>(y)] = v;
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
    fit_amplitude(msg, PA_T_GABOR2D_A, rhu, eval, c);
    fit_amplitude(alt, PA_T_GABOR2D_A, rhu, eval, c2);
    if (sse_hu(rhu, c2) < sse_hu(rhu, c)) {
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
