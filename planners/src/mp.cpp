// Paper eq. 3: matching pursuit over periodic Gabor atoms on the raster index, both steps of
// Mallat & Zhang, with MPTK-style local correlation updates; and the mp planner on top of it.
#include "pinarray/planners/mp.hpp"

#include <algorithm>  // std::max, std::min, std::fill, std::find_if, std::upper_bound
#include <cmath>      // std::cos, std::log2
#include <complex>    // std::complex
#include <cstring>    // std::memcpy
#include <map>        // std::map
#include <memory>     // std::unique_ptr, std::shared_ptr
#include <mutex>      // std::lock_guard
#include <tuple>      // std::tuple

#include <fftw3.h>  // fftw_plan_many_dft(_r2c), fftw_execute_dft(_r2c), fftw_malloc

#include "fftw_util.hpp"  // fftw_lock
#include "fork_join.hpp"  // fork_join
#include "greedy.hpp"     // greedy_plan, Support
#include "internal.hpp"   // plan_mp, QuantRun
#include "simd.hpp"       // PA_CLONES

namespace pinarray::planners {

namespace detail {

std::mutex& fftw_lock() {
  static std::mutex m;
  return m;
}

}  // namespace detail

using cd = std::complex<double>;

namespace {

// FFTW plans shared by every engine of the process (plans are immutable and their new-array
// execution is thread safe; only planning needs the lock). Every plan runs on the start of an
// fftw_malloc'd buffer (a thread's scratch), aligned like the buffers it was planned on, so all
// may use FFTW's SIMD codelets (an unaligned plan took 3x as long for the 4,096 cosines).
fftw_plan cached_r2c(int Lf, int howmany) {
  static std::map<std::pair<int, int>, fftw_plan> plans;
  std::lock_guard<std::mutex> g(detail::fftw_lock());
  fftw_plan& p = plans[{Lf, howmany}];
  if (!p) {
    const int nb = Lf / 2 + 1;
    double* in = fftw_alloc_real(static_cast<size_t>(Lf) * howmany);
    fftw_complex* out = fftw_alloc_complex(static_cast<size_t>(nb) * howmany);
    p = fftw_plan_many_dft_r2c(1, &Lf, howmany, in, nullptr, 1, Lf, out, nullptr, 1, nb,
                               FFTW_ESTIMATE);
    fftw_free(in);
    fftw_free(out);
  }
  return p;
}

// Complex forward transforms of howmany contiguous rows of Lf (batch of frame pairs).
fftw_plan cached_c2c(int Lf, int howmany) {
  static std::map<std::pair<int, int>, fftw_plan> plans;
  std::lock_guard<std::mutex> g(detail::fftw_lock());
  fftw_plan& p = plans[{Lf, howmany}];
  if (!p) {
    fftw_complex* in = fftw_alloc_complex(static_cast<size_t>(Lf) * howmany);
    fftw_complex* out = fftw_alloc_complex(static_cast<size_t>(Lf) * howmany);
    p = fftw_plan_many_dft(1, &Lf, howmany, in, nullptr, 1, Lf, out, nullptr, 1, Lf, FFTW_FORWARD,
                           FFTW_ESTIMATE);
    fftw_free(in);
    fftw_free(out);
  }
  return p;
}

// fftw_malloc'd arrays (SIMD alignment for the batch plans), recycled per thread: an engine's
// frame buffers are large enough for malloc to map fresh pages each time, and the page faults
// cost as much as the correlations.
class BufferPool {
 public:
  void* get(size_t bytes) {
    auto it = free_.find(bytes);
    if (it == free_.end()) return fftw_malloc(bytes);
    void* p = it->second;
    free_.erase(it);
    held_ -= bytes;
    return p;
  }
  void put(void* p, size_t bytes) {
    if (held_ + bytes > (size_t{64} << 20)) {  // keep at most 64 MiB per thread
      fftw_free(p);
      return;
    }
    free_.emplace(bytes, p);
    held_ += bytes;
  }
  ~BufferPool() {
    for (auto& kv : free_) fftw_free(kv.second);
  }

 private:
  std::multimap<size_t, void*> free_;
  size_t held_ = 0;
};
BufferPool& pool() {
  thread_local BufferPool p;
  return p;
}
template <class T>
struct FftwArray {
  T* p = nullptr;
  size_t bytes = 0;
  explicit FftwArray(size_t n)
      : p(static_cast<T*>(pool().get(n * sizeof(T)))), bytes(n * sizeof(T)) {}
  ~FftwArray() { pool().put(p, bytes); }
  FftwArray(const FftwArray&) = delete;
  FftwArray& operator=(const FftwArray&) = delete;
};
using FftwReal = FftwArray<double>;
using FftwComplex = FftwArray<cd>;

}  // namespace

// The dictionary as MPTK organises it: one block per scale, each a short-time Fourier transform.
// A block's frames are the window of its scale at every position of its grid, folded to its FFT
// length Lf by the raster index (sample n goes to bin n mod Lf), so bin j of a frame's FFT is the
// correlation sum_n r(n) w(n - p) e^{-2 pi i j n / Lf} itself; the best phase per (p, j) follows
// in closed form from it and the Gram of {w cos, w sin}. Only the frames overlapping a
// subtracted atom change; their FFTs are redone, everything else is kept.
namespace {

// Frames per batch FFT: a batch's input and output (at most 32 x 128 samples) stay in L1/L2
// between the fold, the FFT and the energies; whole-block buffers were written back to memory.
constexpr int kBatch = 32;
// Blocks of Lf <= kSmallMax (and frames every hop modules) go eight frames at a time through
// small_kernel, by an in-register FFT (a DFT by definition took ~1.4x as long at Lf = 4 and 8).
constexpr int kSmallMax = 128;
// Frames per chunk of the lazy argmax (a whole number of small_kernel's eight-frame vectors).
constexpr int kFrameChunk = 32;

struct BlockGeo {
  double s = kInf;
  bool full = false;    // the window covers the whole raster (periodic envelope or cosine)
  bool exact = true;    // Lf divides N: the bins are periodic on the raster
  bool direct = false;  // small Lf: one frame by direct sums (window premultiplied), not FFTW
  int Lw = 0, h = 0;    // window samples n = p - h ... p - h + Lw - 1 (wrapping)
  int Lf = 0, nb = 0;   // FFT length and bins 0 .. Lf / 2
  int hop = 1;
  bool regular = true;       // positions k * hop cover the raster evenly (N % hop == 0)
  std::vector<int> pos, n0;  // position and first sample (in [0, N)) of each frame
  std::vector<double> win;
  int T = 1;               // the window spans T FFT lengths
  std::vector<double> wp;  // win, zero-padded to T * Lf samples (the fold's loops have no tail)
  double S0 = 0;
  // A frame is folded from its own first sample (sample m of the window goes to bin m mod Lf),
  // so bin j is the correlation with w_m e^{-2 pi i j m / Lf}: the carrier's phase at the frame's
  // start only turns it, and the energy (a projection onto span{w cos, w sin}) does not change.
  // Every frame then shares one Gram per bin, class 0: energy A qu^2 + B qu qv + C qv^2 with
  // qu = sum r w cos, qv = sum r w sin (pair_energy with the Gram solved once). Only where Lf does
  // not divide N and a frame runs over the raster's end does the carrier restart inside it: such
  // a frame is its own class (1, 2, ...), by direct sums over the true indices.
  std::vector<int> cls;         // per frame
  std::vector<double> A, B, C;  // class x nb
  std::vector<double> tc, ts;   // direct: nb x Lw taps w_m cos(2 pi j m / Lf), w_m sin(...)
  // small: frames every hop modules (hop divides Lf and N, Lf <= kSmallMax) are evaluated many at
  // a time (Mp1D::Impl::small) from the residual split by module mod hop (Layout::splits[split];
  // -1: hop 1, the residual itself); tw[2 m] = cos(2 pi m / Lf), tw[2 m + 1] = sin(...),
  // m <= Lf / 4 (every level of the radix-2 split takes its twiddles from this one table).
  bool small = false;
  int split = -1;
  std::vector<double> tw;
  fftw_plan one = nullptr, pairs = nullptr;
};

// The residual split by module index mod hop: row c holds r(hop q + c), q = -fr .. N / hop + br - 1
// (wrapping), md = N / hop + fr + br apart. Frames every hop modules, eight to a vector, then load
// their samples contiguously; a block's own shift (its window's first sample) is only an offset
// into the rows, so every block of a hop shares one split, and a split of hop 2 H is taken from
// that of H by stride-2 copies (from = its index; -1: from the residual).
struct Split {
  int hop = 1, fr = 0, br = 0, md = 0, from = -1;
};

struct Layout {
  // the residual is kept with its last `front` samples before it and its first `pad` samples
  // repeated after it: windows never wrap in it
  int N = 0, pad = 0, front = 0;
  std::vector<BlockGeo> blocks;
  std::vector<Split> splits;  // by increasing hop, all > 1
};

std::shared_ptr<const Layout> make_layout(int N, const MpDictionary& dict) {
  auto L = std::make_shared<Layout>();
  L->N = N;
  std::vector<double> scales;
  const double smax =
      dict.max_scale > 0 ? dict.max_scale : std::max(dict.min_scale, std::min(N / 4.0, 64.0));
  for (double s = dict.min_scale; s <= smax * (1 + 1e-9); s *= 2) scales.push_back(s);
  if (dict.cosines) scales.push_back(kInf);
  for (double s : scales) {
    BlockGeo b;
    b.s = s;
    const double R = s < kInf ? gauss_pi_radius(s) : kInf;
    if (!(R <= 0.5 * N)) {
      // The envelope reaches around the raster: one window over all N modules, the module's
      // periodic envelope centred at h = N / 2.
      b.full = true;
      b.Lw = N;
      b.h = N / 2;
      b.Lf = (s < kInf && N % dict.fold == 0 && N / dict.fold >= 16) ? N / dict.fold : N;
      b.win.resize(static_cast<size_t>(N));
      for (int m = 0; m < N; ++m) b.win[static_cast<size_t>(m)] = gabor1d_env(s, b.h, m, N);
    } else {
      // Local: the samples where the envelope is not cut, |m| < R, i.e. 2h + 1 of them.
      b.h = std::max(0, static_cast<int>(std::ceil(R)) - 1);
      while (gauss_pi(b.h + 1, s) > 0) ++b.h;
      while (b.h > 0 && !(gauss_pi(b.h, s) > 0)) --b.h;
      b.Lw = 2 * b.h + 1;
      b.win.resize(static_cast<size_t>(b.Lw));
      for (int m = 0; m < b.Lw; ++m) b.win[static_cast<size_t>(m)] = gauss_pi(m - b.h, s);
      // Bins 1 / Lf apart, Lf the power of two >= bins * s: the Gaussian's spectrum is ~ 1 / s
      // wide.
      b.Lf = 1;
      while (b.Lf < dict.bins * s || b.Lf < dict.min_bins) b.Lf *= 2;
      b.Lf = std::min(b.Lf, N);
    }
    b.exact = N % b.Lf == 0;
    b.nb = b.Lf / 2 + 1;
    b.direct = b.Lf <= 8 && !b.full;
    b.hop = (s < kInf) ? std::max(1, static_cast<int>(std::lround(dict.hop * s))) : N;
    b.regular = N % b.hop == 0;
    for (int p = 0; p < N; p += b.hop) {
      b.pos.push_back(p);
      b.n0.push_back(((p - b.h) % N + N) % N);
    }
    const int Lf = b.Lf;
    b.T = (b.Lw + Lf - 1) / Lf;
    b.wp.assign(static_cast<size_t>(b.T * Lf), 0.0);
    std::copy(b.win.begin(), b.win.end(), b.wp.begin());
    if (!b.full) L->pad = std::max(L->pad, b.T * Lf);
    std::vector<double> w2f(static_cast<size_t>(Lf), 0.0);
    b.S0 = 0;
    for (int m = 0; m < b.Lw; ++m) {
      const double w2 = b.win[static_cast<size_t>(m)] * b.win[static_cast<size_t>(m)];
      w2f[static_cast<size_t>(m % Lf)] += w2;
      b.S0 += w2;
    }
    // W2[k] = sum_m w2f[m] e^{-2 pi i k m / Lf}.
    std::vector<cd> W2(static_cast<size_t>(Lf));
    {
      FftwReal fi(static_cast<size_t>(Lf));
      FftwComplex fo(static_cast<size_t>(b.nb));
      std::copy(w2f.begin(), w2f.end(), fi.p);
      fftw_execute_dft_r2c(cached_r2c(Lf, 1), fi.p, reinterpret_cast<fftw_complex*>(fo.p));
      for (int k = 0; k < b.nb; ++k) {
        W2[static_cast<size_t>(k)] = fo.p[k];
        if (k > 0 && k < Lf - k) W2[static_cast<size_t>(Lf - k)] = std::conj(fo.p[k]);
      }
    }
    // Per class and bin the Gram of {w cos, w sin}, Z = sum_m w_m^2 e^{4 pi i (phase of m)}, solved
    // once. Class 0 (frame-relative carrier): Z = conj(W2[2j]). A wrapping frame of an inexact
    // block: the carrier of the true indices.
    auto add_class = [&](int n0, bool wraps) {
      for (int j = 0; j < b.nb; ++j) {
        cd Z = std::conj(W2[static_cast<size_t>((2 * j) % Lf)]);
        if (wraps) {
          Z = 0;
          for (int m = 0; m < b.Lw; ++m) {
            const double w = b.win[static_cast<size_t>(m)];
            Z += w * w * std::polar(1.0, 4 * kPi * double((long(j) * ((n0 + m) % N)) % Lf) / Lf);
          }
        }
        const double uu = 0.5 * (b.S0 + Z.real()), vv = 0.5 * (b.S0 - Z.real()),
                     uv = 0.5 * Z.imag();
        const double det = uu * vv - uv * uv;
        double ca = 0, cb = 0, cc = 0;
        if ((2 * j) % Lf == 0) {
          ca = uu > 0 ? 1.0 / uu : 0.0;  // carrier +-1: no sine part
        } else if (det > 1e-12 * b.S0 * b.S0) {
          ca = vv / det;
          cb = -2.0 * uv / det;
          cc = uu / det;
        } else if (uu >= vv) {
          ca = uu > 0 ? 1.0 / uu : 0.0;
        } else {
          cc = 1.0 / vv;
        }
        b.A.push_back(ca);
        b.B.push_back(cb);
        b.C.push_back(cc);
      }
    };
    add_class(0, false);
    int ncls = 1;
    for (int n0 : b.n0) {
      const bool wraps = !b.exact && n0 + b.Lw > N;
      if (wraps) add_class(n0, true);
      b.cls.push_back(wraps ? ncls++ : 0);
    }
    // (rdft is radix 2: Lf = N of a custom dictionary need not be a power of two)
    b.small = !b.full && b.exact && b.regular && Lf <= kSmallMax && (Lf & (Lf - 1)) == 0 &&
              Lf % b.hop == 0;
    if (b.small)
      for (int m = 0; m <= Lf / 4; ++m) {
        b.tw.push_back(std::cos(2 * kPi * m / Lf));
        b.tw.push_back(std::sin(2 * kPi * m / Lf));
      }
    if (b.direct)
      for (int j = 0; j < b.nb; ++j)
        for (int m = 0; m < b.Lw; ++m) {
          const double ang = 2 * kPi * double((long(j) * m) % Lf) / Lf;
          const double w = b.win[static_cast<size_t>(m)];
          b.tc.push_back(w * std::cos(ang));
          b.ts.push_back((2 * j) % Lf == 0 ? 0.0 : w * std::sin(ang));
        }
    b.pairs = cached_c2c(Lf, kBatch / 2);
    b.one = cached_r2c(Lf, 1);
    L->blocks.push_back(std::move(b));
  }
  // The margins a small block needs: frame i reads modules hop i - h + m, m < T Lf, for i up to
  // its frame count rounded up to eight (small_kernel's vectors).
  for (BlockGeo& b : L->blocks) {
    if (!b.small) continue;
    const int fr = (b.h + b.hop - 1) / b.hop, br = b.T * b.Lf / b.hop + 8;
    if (b.hop == 1) {
      L->front = std::max(L->front, fr);
      L->pad = std::max(L->pad, br);
      continue;
    }
    auto it = std::find_if(L->splits.begin(), L->splits.end(),
                           [&](const Split& sp) { return sp.hop == b.hop; });
    if (it == L->splits.end()) {
      Split sp;
      sp.hop = b.hop;
      it = L->splits.insert(
          std::upper_bound(L->splits.begin(), L->splits.end(), sp,
                           [](const Split& x, const Split& y) { return x.hop < y.hop; }),
          sp);
    }
    it->fr = std::max(it->fr, fr);
    it->br = std::max(it->br, br);
  }
  for (size_t k = 0; k < L->splits.size(); ++k) {
    Split& sp = L->splits[k];
    sp.md = N / sp.hop + sp.fr + sp.br;
    for (size_t c = 0; c < k; ++c)
      if (2 * L->splits[c].hop == sp.hop) sp.from = static_cast<int>(c);
  }
  for (BlockGeo& b : L->blocks)
    for (size_t k = 0; k < L->splits.size(); ++k)
      if (b.small && L->splits[k].hop == b.hop) b.split = static_cast<int>(k);
  return L;
}

// One layout per (N, dictionary), built once per process: a shape's first term then costs only
// its correlations.
using LayoutKey = std::tuple<int, double, double, double, int, double, int, bool>;
std::map<LayoutKey, std::shared_ptr<const Layout>> cache;
std::mutex mu;

std::shared_ptr<const Layout> layout(int N, const MpDictionary& d) {
  const LayoutKey k{N, d.min_scale, d.max_scale, d.hop, d.fold, d.bins, d.min_bins, d.cosines};
  {
    std::lock_guard<std::mutex> g(mu);
    auto it = cache.find(k);
    if (it != cache.end()) return it->second;
  }
  auto L = make_layout(N, d);
  std::lock_guard<std::mutex> g(mu);
  return cache.emplace(k, std::move(L)).first->second;
}

}  // namespace

namespace {

// The largest of e[0 .. n) and 0, two lanes at a time in two registers (GCC vector extension:
// SSE2 on x86-64, NEON on the Pi). Floating-point max is exact, so the lanes' order does not
// change the result.
typedef double v2d __attribute__((vector_size(16)));
inline double max_of(const double* e, int n) {
  v2d m0 = {0, 0}, m1 = {0, 0};
  int j = 0;
  for (; j + 4 <= n; j += 4) {
    v2d a, c;
    std::memcpy(&a, e + j, sizeof a);
    std::memcpy(&c, e + j + 2, sizeof c);
    m0 = a > m0 ? a : m0;
    m1 = c > m1 ? c : m1;
  }
  m0 = m1 > m0 ? m1 : m0;
  double best = std::max(m0[0], m0[1]);
  for (; j < n; ++j) best = e[j] > best ? e[j] : best;
  return best;
}

}  // namespace

// An array left uninitialised (the frames' and chunks' energies, the residual's copies): a
// recomputation writes every element, and zeroing them first cost ~5 % of a 64x64 first term.
struct Doubles {
  std::unique_ptr<double[]> p;
  size_t n = 0;
  void resize(size_t k) {
    p.reset(new double[k]);
    n = k;
  }
  size_t size() const { return n; }
  double* data() { return p.get(); }
  const double* data() const { return p.get(); }
  double& operator[](size_t i) { return p[i]; }
  double operator[](size_t i) const { return p[i]; }
};

struct Mp1D::Impl {
  struct Block {
    const BlockGeo* g = nullptr;
    Doubles bestE;  // per frame: the largest energy of its bins
    Doubles cmaxE;  // per chunk of kChunk frames: its best
    double maxE = -1;
    int maxI = 0;
  };
  static constexpr int kChunk = kFrameChunk;
  int N = 0;
  std::shared_ptr<const Layout> L;
  Eigen::VectorXd r;
  // r with its last L->front samples before it and its first L->pad after it (rp = its start):
  // windows never wrap in it
  Doubles rx;
  double* rp = nullptr;
  std::vector<Doubles> splits;  // L->splits' rows
  std::vector<Block> blocks;
  std::vector<size_t> order;  // blocks by decreasing cost (fork_join takes them in this order)

  void init(const Eigen::VectorXd& signal, const MpDictionary& dict) {
    N = static_cast<int>(signal.size());
    L = layout(N, dict);
    blocks.resize(L->blocks.size());
    for (size_t i = 0; i < blocks.size(); ++i) {
      Block& b = blocks[i];
      b.g = &L->blocks[i];
      const size_t nf = b.g->pos.size();
      b.bestE.resize(nf);
      b.cmaxE.resize((nf + kChunk - 1) / kChunk);
    }
    // Cost ~ frames x Lf x (the fold's T runs + the FFT's log2 Lf + the energies).
    std::vector<double> cost;
    for (const auto& b : blocks) {
      const auto& g = *b.g;
      cost.push_back(double(g.pos.size()) * g.Lf * (g.T + std::log2(2.0 * g.Lf) + 2));
      order.push_back(order.size());
    }
    std::stable_sort(order.begin(), order.end(),
                     [&](size_t a, size_t c) { return cost[a] > cost[c]; });
    set(signal);
  }
  void set(const Eigen::VectorXd& signal) {
    r = signal;
    const int F = L->front;
    if (rx.size() != static_cast<size_t>(F + N + L->pad))
      rx.resize(static_cast<size_t>(F + N + L->pad));
    rp = rx.data() + F;
    for (int n = -F; n < N + L->pad;) {  // runs up to the raster's end
      const int m = ((n % N) + N) % N, run = std::min(N - m, N + L->pad - n);
      std::copy(r.data() + m, r.data() + m + run, rp + n);
      n += run;
    }
    make_splits();
    // Blocks are independent: spread over the cores, the costliest first.
    detail::fork_join(static_cast<int>(order.size()),
                      [this](int k) { recompute(blocks[order[static_cast<size_t>(k)]]); });
  }
  void fill(const Block& b, int i, double* in) const;  // frame i's folded input (Lf samples)
  // All nb energies of frame i into e: from its FFT X, or (X null) by direct sums.
  void frame_energies(const Block& b, int i, const cd* X, double* e) const;
  // Frame i's energies by its own FFT (FFT blocks) or direct sums (direct blocks) into e.
  void frame_all(const Block& b, int i, double* e) const;
  void frame(Block& b, int i) {  // one frame after a local change
    thread_local std::vector<double> e;
    e.resize(static_cast<size_t>(b.g->nb));
    frame_all(b, i, e.data());
    b.bestE[static_cast<size_t>(i)] = max_of(e.data(), b.g->nb);
  }
  int best_bin(const Block& b, int i) const;
  void batches(Block& b);
  void chunk_max(Block& b, int c);
  void block_max(Block& b);
  // Frames [a, e) of a small block (all: the chunks' maxima too).
  void small(Block& b, int a, int e, bool chunks);
  void split_update(int n0, int len);  // modules n0 .. n0 + len - 1 of r changed
  void make_splits();
  void recompute(Block& b) {
    const BlockGeo& G = *b.g;
    const int nf = static_cast<int>(G.pos.size());
    if (G.small) {
      small(b, 0, static_cast<int>(G.pos.size()), true);
    } else {
      batches(b);
      for (int c = 0; c * kChunk < nf; ++c) chunk_max(b, c);
    }
    block_max(b);
  }
};

namespace {

typedef double v4d __attribute__((vector_size(32)));  // GCC vector extension: 4 lanes
__attribute__((always_inline)) inline v4d ld4(const double* p) {
  v4d v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}
typedef double v8d __attribute__((vector_size(64)));  // 8 lanes: one AVX-512 register
__attribute__((always_inline)) inline v8d ld8(const double* p) {
  v8d v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}

// Real DFT X_j = re[j] + i im[j] (j = 0 .. L / 2; im[0] and im[L / 2], zero, are not written)
// of the L lane vectors x[0], x[S], x[2 S], ...: radix 2, X_j = E_j + W^j O_j from the DFTs of the
// even and odd samples, and X_{L/2-j} = conj(E_j - W^j O_j) (real input: only half of each
// sub-DFT is needed). W^j = tw[2 j R] - i tw[2 j R + 1], R = Lf / L. Every operation is over the
// lanes (eight frames), so there are no shuffles; the recursion is unrolled at compile time.
// Written out rather than left to FFTW because the fold before it and the energies after it stay
// in the same registers and L1 lines: FFTW's batches of frame pairs, whose inputs and outputs go
// through memory, took 22 us per block at Lf = 64 and 128 (64x64), this 9 and 11 us.
template <int L, int S, int R>
__attribute__((always_inline)) inline void rdft(const v8d* x, const double* tw, v8d* re, v8d* im) {
  if constexpr (L == 1) {
    re[0] = x[0];
  } else if constexpr (L == 2) {
    re[0] = x[0] + x[S];
    re[1] = x[0] - x[S];
  } else {
    constexpr int Q = L / 4;
    v8d er[Q + 1], ei[Q + 1], orr[Q + 1], oi[Q + 1];
    rdft<L / 2, 2 * S, 2 * R>(x, tw, er, ei);
    rdft<L / 2, 2 * S, 2 * R>(x + S, tw, orr, oi);
    re[0] = er[0] + orr[0];  // E_0, O_0 real
    re[2 * Q] = er[0] - orr[0];
    for (int j = 1; j < Q; ++j) {
      const double c = tw[2 * j * R], sn = tw[2 * j * R + 1];
      const v8d tr = c * orr[j] + sn * oi[j], ti = c * oi[j] - sn * orr[j];
      re[j] = er[j] + tr;
      im[j] = ei[j] + ti;
      re[2 * Q - j] = er[j] - tr;
      im[2 * Q - j] = ti - ei[j];
    }
    re[Q] = er[Q];  // E_Q, O_Q real, W^Q = -i
    im[Q] = -orr[Q];
  }
}

// The block's frames eight at a time: the eight folded inputs, their DFTs (rdft) and the quadratic
// forms in registers, every operation over the eight frames. Inlined into the callers' clones, so
// it is compiled once per target.
template <int Lf, bool Chunks>
__attribute__((always_inline)) inline void small_kernel(const BlockGeo& G,
                                                        const double* const* rows, int i_lo,
                                                        int i_hi, double* bestE, double* cmaxE) {
  const int hop = G.hop, T = G.T, nf = static_cast<int>(G.pos.size());
  const double* wp = G.wp.data();
  constexpr int H = Lf / 2;
  const int rem = G.Lw - (T - 1) * Lf;  // samples of the window's last run
  // Where bin k's samples start: frame i's sample m is module hop i + m - h = hop (i + q) + c,
  // element i + q of split row c (found once per block: the frames' loop would otherwise divide
  // by hop Lf times per eight frames).
  const double* yk[Lf];
  for (int k = 0; k < Lf; ++k) {
    const int c = ((k - G.h) % hop + hop) % hop;
    yk[k] = rows[c] + (k - G.h - c) / hop;
  }
  static_assert(kFrameChunk % 8 == 0, "a chunk is a whole number of vectors");
  v8d cbest = {};  // the chunk's best so far
  for (int i0 = i_lo; i0 < i_hi; i0 += 8) {
    v8d F[Lf];
    const int st = Lf / hop;  // a run of Lf samples further
    if (T == 3) {             // every scale of the default dictionary: the runs' loop unrolled
      for (int k = 0; k < rem; ++k) {
        const double* y = yk[k] + i0;
        F[k] = wp[k] * ld8(y) + wp[k + Lf] * ld8(y + st) + wp[k + 2 * Lf] * ld8(y + 2 * st);
      }
      for (int k = rem; k < Lf; ++k) {
        const double* y = yk[k] + i0;
        F[k] = wp[k] * ld8(y) + wp[k + Lf] * ld8(y + st);
      }
    } else {
      for (int k = 0; k < Lf; ++k) {
        const double* y = yk[k] + i0;
        F[k] = wp[k] * ld8(y);
        const int tn = k < rem ? T : T - 1;
        for (int t = 1; t < tn; ++t) F[k] += wp[k + t * Lf] * ld8(y + t * st);
      }
    }
    v8d re[H + 1], im[H + 1];
    rdft<Lf, 1, 1>(F, G.tw.data(), re, im);
    // X_j = qu - i qv: e = A qu^2 + B qu qv + C qv^2; bins 0 and Lf / 2 have no sine part.
    v8d best = {};
    for (int j : {0, H}) {
      const v8d e = G.A[static_cast<size_t>(j)] * re[j] * re[j];
      best = e > best ? e : best;
    }
    for (int j = 1; j < H; ++j) {
      const double A = G.A[static_cast<size_t>(j)], B = G.B[static_cast<size_t>(j)],
                   C = G.C[static_cast<size_t>(j)];
      const v8d e = A * re[j] * re[j] - B * re[j] * im[j] + C * im[j] * im[j];
      best = e > best ? e : best;
    }
    if (i_hi - i0 >= 8) {
      __builtin_memcpy(bestE + i0, &best, sizeof best);
    } else {
      double out[8];
      __builtin_memcpy(out, &best, sizeof best);
      std::copy(out, out + (i_hi - i0), bestE + i0);
      for (int l = i_hi - i0; l < 8; ++l) best[l] = 0;  // lanes past the last frame
    }
    if constexpr (!Chunks) continue;  // a range after a subtraction: the caller redoes its chunks
    cbest = best > cbest ? best : cbest;
    if ((i0 + 8) % kFrameChunk == 0 || i0 + 8 >= nf) {  // the chunk's maximum, as chunk_max
      double out[8];
      __builtin_memcpy(out, &cbest, sizeof cbest);
      cmaxE[i0 / kFrameChunk] = max_of(out, 8);
      cbest = v8d{};
    }
  }
}

template <bool Chunks>
__attribute__((always_inline)) inline void small_lf(const BlockGeo& G, const double* const* rows,
                                                    int a, int e, double* bestE, double* cmaxE) {
  switch (G.Lf) {
    default:  // 128
      small_kernel<128, Chunks>(G, rows, a, e, bestE, cmaxE);
      break;
#define PA_SMALL(n)                                       \
  case n:                                                 \
    small_kernel<n, Chunks>(G, rows, a, e, bestE, cmaxE); \
    break;
      PA_SMALL(1) PA_SMALL(2) PA_SMALL(4) PA_SMALL(8) PA_SMALL(16) PA_SMALL(32) PA_SMALL(64)
#undef PA_SMALL
  }
}

// A whole block, its chunks' maxima too (cmaxE), or (cmaxE null) frames [a, e) after a
// subtraction: two instantiations, so that the whole block's loop carries no test of which.
PA_CLONES("default", "avx2", "avx512f")
void small_any(const BlockGeo& G, const double* const* rows, int a, int e, double* bestE,
               double* cmaxE) {
  if (cmaxE)
    small_lf<true>(G, rows, a, e, bestE, cmaxE);
  else
    small_lf<false>(G, rows, a, e, bestE, cmaxE);
}

}  // namespace

// Strided copies dst[q] = src[stride q], q < n: stride 2 on its own, so that it vectorizes (a
// split is made from the one of half its hop).
PA_CLONES("default", "avx2", "avx512f")
static void strided(const double* __restrict src, int stride, int n, double* __restrict dst) {
  if (stride == 2) {
    for (int q = 0; q < n; ++q) dst[q] = src[2 * q];
  } else {
    for (int q = 0; q < n; ++q) dst[q] = src[static_cast<size_t>(stride) * q];
  }
}

// The residual split by module mod hop for every hop of the small blocks (Split): the rows'
// N / hop samples, then their wrapped margins.
void Mp1D::Impl::make_splits() {
  splits.resize(L->splits.size());
  for (size_t k = 0; k < L->splits.size(); ++k) {
    const Split& sp = L->splits[k];
    const int H = sp.hop, M = N / H;
    Doubles& d = splits[k];
    if (d.size() != static_cast<size_t>(H) * sp.md) d.resize(static_cast<size_t>(H) * sp.md);
    for (int c = 0; c < H; ++c) {
      double* row = d.data() + static_cast<size_t>(c) * sp.md + sp.fr;
      if (sp.from >= 0) {  // r(H q + c) = r(H/2 (2 q + c / (H/2)) + c mod (H/2))
        const Split& half = L->splits[static_cast<size_t>(sp.from)];
        const int hh = half.hop;
        strided(splits[static_cast<size_t>(sp.from)].data() +
                    static_cast<size_t>(c % hh) * half.md + half.fr + c / hh,
                2, M, row);
      } else {
        strided(r.data() + c, H, M, row);
      }
      if (sp.fr + sp.br <= M) {  // the margins are the other end's samples
        std::copy(row + M - sp.fr, row + M, row - sp.fr);
        std::copy(row, row + sp.br, row + M);
      } else {  // a row shorter than its margins (a small raster): wrapped more than once
        for (int q = -sp.fr; q < 0; ++q) row[q] = row[((q % M) + M) % M];
        for (int q = M; q < M + sp.br; ++q) row[q] = row[q % M];
      }
    }
  }
}

// Modules n0 .. n0 + len - 1 (wrapping) of r changed: their copies in every split, row n mod hop,
// element n / hop and the margins that repeat it (walked, not divided, per module).
void Mp1D::Impl::split_update(int n0, int len) {
  if (4 * len >= N) {  // a wide atom (a cosine): remade whole, by vector copies, is cheaper
    make_splits();
    return;
  }
  for (size_t k = 0; k < L->splits.size(); ++k) {
    const Split& sp = L->splits[k];
    const int H = sp.hop, M = N / H;
    int n = n0, c = n0 % H, q = n0 / H;
    for (int i = 0; i < len; ++i) {
      double* row = splits[k].data() + static_cast<size_t>(c) * sp.md + sp.fr;
      const double v = r(n);
      int m = q;
      while (m - M >= -sp.fr) m -= M;
      for (; m < M + sp.br; m += M) row[m] = v;
      if (++n == N) {
        n = c = q = 0;
      } else if (++c == H) {
        c = 0;
        ++q;
      }
    }
  }
}

// A small-scale block (Lf <= kSmallMax, frames every hop modules, hop dividing Lf and N): eight
// frames at a time (small_kernel) from its hop's split; the per-frame path (a call, an FFTW
// execute and a short loop per frame) cost several times as much at these sizes. (At Lf = 32 the
// DFT by definition still beat FFTW's frame pairs, 18 vs 26 us at 64x64; the in-register FFT
// takes 6 us there, and 9 and 11 us at Lf = 64 and 128, where FFTW's batches took 22.)
void Mp1D::Impl::small(Block& b, int a, int e, bool chunks) {
  const BlockGeo& G = *b.g;
  thread_local std::vector<const double*> rows;
  rows.resize(static_cast<size_t>(G.hop));
  if (G.split < 0) {
    rows[0] = rp;
  } else {
    const Split& sp = L->splits[static_cast<size_t>(G.split)];
    for (int c = 0; c < G.hop; ++c)
      rows[static_cast<size_t>(c)] =
          splits[static_cast<size_t>(G.split)].data() + static_cast<size_t>(c) * sp.md + sp.fr;
  }
  small_any(G, rows.data(), a, e, b.bestE.data(), chunks ? b.cmaxE.data() : nullptr);
}

// Frame i's input: its window's samples folded from the frame's first sample (sample m to bin
// m mod Lf), T contiguous runs of Lf.
PA_CLONES("default", "avx2", "avx512f")
void Mp1D::Impl::fill(const Block& b, int i, double* __restrict in) const {
  const BlockGeo& G = *b.g;
  const int Lf = G.Lf, T = G.T;
  const int n0 = G.n0[static_cast<size_t>(i)];
  const double* __restrict w = G.wp.data();
  const double* __restrict rr = rp + n0;  // windows never wrap in rp
  thread_local std::vector<double> rot;
  if (!(G.s < kInf)) {
    // The cosines: one frame, a window of ones, Lf = N. Folded from module 0 instead of n0: the
    // bins only turn, and the energies do not change.
    std::copy(r.data(), r.data() + N, in);
    return;
  }
  if (G.full) {  // the whole raster from n0, wrapping once
    rot.resize(static_cast<size_t>(N));
    std::copy(r.data() + n0, r.data() + N, rot.data());
    std::copy(r.data(), r.data() + n0, rot.data() + (N - n0));
    rr = rot.data();
  }
  for (int k = 0; k < Lf; ++k) in[k] = rr[k] * w[k];
  for (int t = 1; t < T; ++t) {
    const double* __restrict x = rr + static_cast<size_t>(t) * Lf;
    const double* __restrict v = w + static_cast<size_t>(t) * Lf;
    const int n = t + 1 < T ? Lf : G.Lw - t * Lf;  // the last run ends with the window
    for (int k = 0; k < n; ++k) in[k] += x[k] * v[k];
  }
}

PA_CLONES("default", "avx2", "avx512f")
void Mp1D::Impl::frame_energies(const Block& b, int i, const cd* Xc, double* __restrict e) const {
  const BlockGeo& G = *b.g;
  const int Lf = G.Lf, nb = G.nb;
  const int n0 = G.n0[static_cast<size_t>(i)];
  const size_t c0 = static_cast<size_t>(G.cls[static_cast<size_t>(i)]) * nb;
  const double* __restrict A = G.A.data() + c0, * __restrict B = G.B.data() + c0, * __restrict C = G.C.data() + c0;
  if (c0 != 0) {
    // A frame over the raster's end where Lf does not divide N: the carrier restarts at module
    // 0, so direct sums over the true indices, the carrier e^{-2 pi i j n / Lf} by one rotation
    // per module (a sincos per term made these few frames 90 % of a recomputation at odd N).
    for (int j = 0; j < nb; ++j) {
      cd Q = 0;
      const cd rot = std::polar(1.0, -2 * kPi * double(j) / Lf);
      cd z = std::polar(1.0, -2 * kPi * double((long(j) * n0) % Lf) / Lf);
      for (int m = 0, n = n0; m < G.Lw; ++m) {
        Q += (r(n) * G.win[static_cast<size_t>(m)]) * z;
        if (++n == N) {
          n = 0;
          z = 1.0;
        } else {
          z *= rot;
        }
      }
      const double qu = Q.real(), qv = -Q.imag();
      e[j] = A[j] * qu * qu + B[j] * qu * qv + C[j] * qv * qv;
    }
  } else if (!Xc) {
    const double* __restrict rr = rp + n0;
    const int Lw = G.Lw;
    for (int j = 0; j < nb; ++j) {
      const double* __restrict tc = G.tc.data() + static_cast<size_t>(j) * Lw;
      const double* __restrict ts = G.ts.data() + static_cast<size_t>(j) * Lw;
      double qu = 0, qv = 0;
      for (int m = 0; m < Lw; ++m) {
        qu += rr[m] * tc[m];
        qv += rr[m] * ts[m];
      }
      e[j] = A[j] * qu * qu + B[j] * qu * qv + C[j] * qv * qv;
    }
  } else {
    // X_j = sum in e^{-2 pi i j m / Lf} = qu - i qv.
    const double* __restrict X = reinterpret_cast<const double*>(Xc);
    for (int j = 0; j < nb; ++j) {
      const double xr = X[2 * j], xi = X[2 * j + 1];
      e[j] = A[j] * xr * xr - B[j] * xr * xi + C[j] * xi * xi;
    }
  }
}

// Per-thread FFT buffers of kBatch frames (fftw_malloc'd: the batch plans were planned on such).
struct Scratch {
  FftwReal in;
  FftwComplex out;
  Scratch(size_t n, size_t nb) : in(n), out(nb) {}
};
static Scratch& scratch(const Layout& L) {
  pool();  // constructed before s, so destroyed after it: s's arrays go back to a live pool
  thread_local std::unique_ptr<Scratch> s;
  thread_local size_t cap_in = 0, cap_out = 0;
  size_t in = 0, out = 0;
  for (const auto& g : L.blocks) {
    // real frames (k x Lf in, k x nb out) or pairs of them as complex rows (np x Lf each way)
    const size_t k = std::min(g.pos.size(), static_cast<size_t>(kBatch)), np = (k + 1) / 2;
    in = std::max(in, std::max(k, 2 * np) * static_cast<size_t>(g.Lf));
    out = std::max(out, std::max(k * static_cast<size_t>(g.nb), np * static_cast<size_t>(g.Lf)));
  }
  if (!s || cap_in < in || cap_out < out) {
    s.reset();  // back to the pool before the bigger one is taken
    cap_in = std::max(cap_in, in);
    cap_out = std::max(cap_out, out);
    s = std::make_unique<Scratch>(cap_in, cap_out);
  }
  return *s;
}

void Mp1D::Impl::frame_all(const Block& b, int i, double* e) const {
  const BlockGeo& G = *b.g;
  if (G.direct || G.cls[static_cast<size_t>(i)] != 0) {
    frame_energies(b, i, nullptr, e);
    return;
  }
  Scratch& sc = scratch(*L);
  fill(b, i, sc.in.p);
  fftw_execute_dft_r2c(G.one, sc.in.p, reinterpret_cast<fftw_complex*>(sc.out.p));
  frame_energies(b, i, sc.out.p, e);
}

// The energies of a frame pair's bins from their joint FFT Z (z = a + i b):
// A_j = (Z_j + conj Z_-j) / 2, B_j = (Z_j - conj Z_-j) / 2i, each then as frame_energies does.
PA_CLONES("default", "avx2", "avx512f")
static void pair_energies(const BlockGeo& G, const cd* Zc, double* __restrict ea,
                          double* __restrict eb) {
  const int Lf = G.Lf, nb = G.nb;
  const double* __restrict Z = reinterpret_cast<const double*>(Zc);
  const double* __restrict A = G.A.data(), * __restrict B = G.B.data(), * __restrict C = G.C.data();
  for (int j = 0; j < nb; ++j) {
    const int m = j == 0 ? 0 : Lf - j;
    const double p = Z[2 * j], q = Z[2 * j + 1], u = Z[2 * m], v = Z[2 * m + 1];
    const double ar = 0.5 * (p + u), ai = 0.5 * (q - v);
    const double br = 0.5 * (q + v), bi = -0.5 * (p - u);
    ea[j] = A[j] * ar * ar - B[j] * ar * ai + C[j] * ai * ai;
    eb[j] = A[j] * br * br - B[j] * br * bi + C[j] * bi * bi;
  }
}

PA_CLONES("default", "avx2", "avx512f")
static void interleave(const double* __restrict a, const double* __restrict b, double* __restrict z,
                       int n) {
  for (int m = 0; m < n; ++m) {
    z[2 * m] = a[m];
    z[2 * m + 1] = b[m];
  }
}

// Every frame of an FFT block, kBatch at a time: fold, one batch FFT, energies.
void Mp1D::Impl::batches(Block& b) {
  const BlockGeo& G = *b.g;
  const int nf = static_cast<int>(G.pos.size()), Lf = G.Lf, nb = G.nb;
  Scratch& sc = scratch(*L);
  thread_local std::vector<double> e, fa, fb;
  e.resize(static_cast<size_t>(2 * nb));
  if (nf == 1) {  // one frame (the cosines): one real FFT
    frame(b, 0);
    return;
  }
  // Two real frames as one complex FFT, z = a + i b (FFTW's SIMD codelets are complex; its real
  // ones are scalar), then A_j = (Z_j + conj Z_-j) / 2, B_j = (Z_j - conj Z_-j) / 2i.
  fa.resize(static_cast<size_t>(Lf));
  fb.resize(static_cast<size_t>(Lf));
  cd* zin = reinterpret_cast<cd*>(sc.in.p);
  cd* zout = sc.out.p;
  constexpr int kPairs = kBatch / 2;
  for (int i0 = 0; i0 < nf; i0 += kBatch) {
    const int n = std::min(kBatch, nf - i0), np = (n + 1) / 2;
    for (int k = 0; k < np; ++k) {
      const int ia = i0 + 2 * k, ib = ia + 1;
      fill(b, ia, fa.data());
      if (ib < nf)
        fill(b, ib, fb.data());
      else
        std::fill(fb.begin(), fb.end(), 0.0);
      interleave(fa.data(), fb.data(), reinterpret_cast<double*>(zin + static_cast<size_t>(k) * Lf),
                 Lf);
    }
    fftw_execute_dft(np == kPairs ? G.pairs : cached_c2c(Lf, np),
                     reinterpret_cast<fftw_complex*>(zin), reinterpret_cast<fftw_complex*>(zout));
    for (int k = 0; k < np; ++k) {
      const int ia = i0 + 2 * k, ib = ia + 1;
      pair_energies(G, zout + static_cast<size_t>(k) * Lf, e.data(), e.data() + nb);
      if (G.cls[static_cast<size_t>(ia)]) frame_energies(b, ia, nullptr, e.data());
      b.bestE[static_cast<size_t>(ia)] = max_of(e.data(), nb);
      if (ib < nf) {
        if (G.cls[static_cast<size_t>(ib)]) frame_energies(b, ib, nullptr, e.data() + nb);
        b.bestE[static_cast<size_t>(ib)] = max_of(e.data() + nb, nb);
      }
    }
  }
}

// The frame's best bin (the first of the largest), recomputed: only the chosen frame's is ever
// needed.
int Mp1D::Impl::best_bin(const Block& b, int i) const {
  thread_local std::vector<double> e;
  const int nb = b.g->nb;
  e.resize(static_cast<size_t>(nb));
  frame_all(b, i, e.data());
  int bj = 0;
  for (int j = 1; j < nb; ++j)
    if (e[static_cast<size_t>(j)] > e[static_cast<size_t>(bj)]) bj = j;
  return bj;
}

void Mp1D::Impl::chunk_max(Block& b, int c) {
  const int i0 = c * kChunk, i1 = std::min(static_cast<int>(b.bestE.size()), i0 + kChunk);
  b.cmaxE[static_cast<size_t>(c)] = max_of(b.bestE.data() + i0, i1 - i0);
}

// The block's largest energy and its first frame: the first chunk that has it, then the first
// frame of that chunk (only one chunk is scanned frame by frame).
void Mp1D::Impl::block_max(Block& b) {
  const double* cm = b.cmaxE.data();
  const int nc = static_cast<int>(b.cmaxE.size());
  const double m = max_of(cm, nc);
  int c = 0;
  while (c < nc - 1 && cm[c] != m) ++c;
  int i = c * kChunk;
  const int i1 = std::min(static_cast<int>(b.bestE.size()), i + kChunk);
  while (i < i1 - 1 && b.bestE[static_cast<size_t>(i)] != m) ++i;
  b.maxE = m;
  b.maxI = i;
}

void set_mp_threads(int n) {
  detail::set_fork_join_threads(n);
}
int mp_threads() {
  return detail::fork_join_threads();
}

Mp1D::Mp1D(const Eigen::VectorXd& signal, const MpDictionary& dict) : impl_(new Impl) {
  impl_->init(signal, dict);
}

Mp1D::~Mp1D() = default;

void Mp1D::drop_cached_layouts() {
  std::lock_guard<std::mutex> g(mu);
  cache.clear();  // engines alive keep theirs (shared)
}
int Mp1D::size() const {
  return impl_->N;
}
const Eigen::VectorXd& Mp1D::residual() const {
  return impl_->r;
}

long Mp1D::atoms() const {
  long n = 0;
  for (const auto& b : impl_->blocks) n += static_cast<long>(b.g->pos.size()) * b.g->nb;
  return n;
}

void Mp1D::reset(const Eigen::VectorXd& residual) {
  impl_->set(residual);
}

namespace {
// The least-squares sums of a residual on e cos, e sin (carrier z = e^{i theta}), module by module.
struct PhaseSums {
  double qu = 0, qv = 0, uu = 0, vv = 0, uv = 0;
  void add(double r, double e, cd z) {
    const double u = e * z.real(), v = e * z.imag();
    qu += r * u;
    qv += r * v;
    uu += u * u;
    vv += v * v;
    uv += u * v;
  }
  PhaseFit solve() const { return solve_phase(qu, qv, uu, vv, uv); }
};
}  // namespace

MpMatch Mp1D::fit(double s, double p, double xi) const {
  const int N = impl_->N;
  const Span sp = gabor1d_span(s, p, N);
  if (s < kInf && gauss_pi_radius(s) + 2 <= 0.5 * N && sp.len < N) {
    // A local envelope (every module of the span within N / 2 of p) is G(u - p) on the unwrapped
    // span u: the Gaussian and the carrier by
    // recurrences (two products and one rotation per module instead of exp, fmod, cos and sin;
    // the pursuit step calls this tens of times per atom). The carrier's phase is the raster
    // index's, so it restarts where the span wraps.
    const double* rr = impl_->r.data();
    const double u0 = std::floor(p - gauss_pi_radius(s)) - 1;  // gabor1d_span's first module
    const double a = kPi / (s * s), cut = 4.0 * s / 1.7724538509055159;
    double d = u0 - p;
    double g = std::exp(-a * d * d), rg = std::exp(-a * (2 * d + 1)), qg = std::exp(-2 * a);
    int n = sp.n0;
    cd z = std::polar(1.0, 2 * kPi * xi * n);
    const cd rot = std::polar(1.0, 2 * kPi * xi);
    PhaseSums q;
    for (int i = 0; i < sp.len; ++i) {
      q.add(rr[n], std::abs(d) < cut ? g : 0.0, z);
      g *= rg;
      rg *= qg;
      d += 1;
      z *= rot;
      if (++n == N) {
        n = 0;
        z = 1.0;
      }
    }
    const PhaseFit f = q.solve();
    MpMatch m;
    m.atom = {f.a, s, p, xi, f.phi};
    m.energy = f.energy;
    return m;
  }
  // The cosines and the envelopes as wide as the period: the envelope module by module, the
  // carrier by rotation (re-seeded every 64 modules and where the raster wraps). A sincos per
  // module made the pursuit of one cosine (4,096 modules, ~24 trials) cost milliseconds.
  const bool flat = !(s < kInf);
  const cd rot = std::polar(1.0, 2 * kPi * xi);
  PhaseSums q;
  int n = sp.n0;
  cd z = 0;
  for (int i = 0; i < sp.len; ++i) {
    z = (i % 64 == 0 || n == 0) ? std::polar(1.0, 2 * kPi * xi * n) : z * rot;
    q.add(impl_->r(n), flat ? 1.0 : gabor1d_env(s, p, n, N), z);
    if (++n == N) n = 0;
  }
  const PhaseFit f = q.solve();
  MpMatch m;
  m.atom = {f.a, s, p, xi, f.phi};
  m.energy = f.energy;
  return m;
}

MpMatch Mp1D::match() const {
  const Impl::Block* bb = nullptr;
  for (const auto& b : impl_->blocks)
    if (!bb || b.maxE > bb->maxE) bb = &b;
  if (!bb || bb->maxE <= 0) return {};
  const int i = bb->maxI;
  return fit(bb->g->s, bb->g->pos[static_cast<size_t>(i)],
             double(impl_->best_bin(*bb, i)) / bb->g->Lf);
}

MpMatch Mp1D::refine(const MpMatch& m0) const {
  // Pursuit step: pattern search on (position, frequency, log2 scale), halving the steps.
  MpMatch best = m0;
  if (best.energy <= 0) return best;
  const int N = impl_->N;
  const bool env = best.atom.s < kInf;
  double dp = env ? std::max(0.5, 0.25 * best.atom.s) : 0.0;
  double dxi = env ? 0.25 / std::max(1.0, best.atom.s) : 0.5 / N;
  double dls = env ? 0.5 : 0.0;
  for (int round = 0; round < 4; ++round) {
    bool improved = true;
    for (int it = 0; improved && it < 3; ++it) {
      improved = false;
      for (int c = 0; c < 3; ++c) {
        for (int sg : {-1, 1}) {
          double s = best.atom.s, p = best.atom.p, xi = best.atom.xi;
          if (c == 0) {
            if (!env) continue;
            p = std::fmod(p + sg * dp + N, static_cast<double>(N));
          } else if (c == 1) {
            xi = std::clamp(xi + sg * dxi, 0.0, 0.5);
            if (xi == best.atom.xi) continue;
          } else {
            if (!env) continue;
            s = s * std::exp2(sg * dls);
            if (s < 0.25 || s > 2.0 * N) continue;
          }
          const MpMatch t = fit(s, p, xi);
          if (t.energy > best.energy * (1 + 1e-12)) {
            best = t;
            improved = true;
          }
        }
      }
    }
    dp *= 0.5;
    dxi *= 0.5;
    dls *= 0.5;
  }
  return best;
}

void Mp1D::subtract(int n0, const double* delta, int len) {
  auto& I = *impl_;
  const int N = I.N, pad = I.L->pad, front = I.L->front;
  int n = ((n0 % N) + N) % N;
  const int c0 = n;
  for (int i = 0; i < len; ++i) {
    I.r(n) -= delta[i];
    int k = n;  // its first copy at or after -front (no division per sample: the margins are short)
    while (k - N >= -front) k -= N;
    for (; k < N + pad; k += N) I.rp[k] = I.r(n);
    if (++n == N) n = 0;
  }
  I.split_update(c0, len);
  thread_local std::vector<int> touched;
  for (auto& b : I.blocks) {
    const BlockGeo& G = *b.g;
    const int np = static_cast<int>(G.pos.size());
    if (G.full || len + G.Lw >= N) {
      I.recompute(b);
      continue;
    }
    touched.clear();
    if (!G.regular) {
      for (int i = 0; i < np; ++i) {
        // circular intersection of [n0, n0 + Lw) with [c0, c0 + len)
        const int st = ((G.n0[static_cast<size_t>(i)] - c0) % N + N) % N;
        if (st < len || st + G.Lw > N) touched.push_back(i);
      }
    } else {
      // Window at p intersects iff c0 - Lw + h < p < c0 + len + h (unwrapped); these are fewer
      // than N apart, so each frame comes once.
      const int plo = c0 - G.Lw + G.h + 1, phi = c0 + len + G.h - 1;
      const int q0 = plo >= 0 ? (plo + G.hop - 1) / G.hop : -((-plo) / G.hop);
      for (int q = q0; q * G.hop <= phi; ++q) touched.push_back(((q * G.hop) % N + N) % N / G.hop);
    }
    if (G.small) {  // the touched runs (at most two: wrapped) eight frames at a time
      for (size_t t = 0; t < touched.size();) {
        size_t u = t + 1;
        while (u < touched.size() && touched[u] == touched[u - 1] + 1) ++u;
        I.small(b, touched[t], touched[u - 1] + 1, false);
        t = u;
      }
    } else {
      for (int i : touched) I.frame(b, i);
    }
    int last = -1;
    for (int i : touched) {
      const int c = i / Impl::kChunk;
      if (c != last) I.chunk_max(b, c);  // touched frames come in (wrapped) increasing order
      last = c;
    }
    I.block_max(b);
  }
}

namespace detail {

namespace {

// mp's parts of the greedy loop (greedy.hpp).
struct Mp1DEngine {
  Mp1D mp;
  int N;
  explicit Mp1DEngine(const Shape& s) : mp(s.f), N(s.size()) {}
  MpMatch match() const { return mp.match(); }
  MpMatch refine(const MpMatch& m) const { return mp.refine(m); }
  static double energy(const MpMatch& m) { return m.energy; }
  Support eval(const MpMatch& m, std::vector<double>& d) const {
    const Span sp = gabor1d_span(m.atom.s, m.atom.p, N);
    gabor1d_eval(m.atom, N, sp, d);
    return Support::range(sp.n0, sp.len, N);
  }
  void subtract(const Support& sp, const double* d) { mp.subtract(sp.n0, d, sp.len); }
  const Eigen::VectorXd& residual() const { return mp.residual(); }
  FloatTerm term(const MpMatch& m) const {
    return {PA_K_T_GABOR1D, {m.atom.a, m.atom.s, m.atom.p, m.atom.xi, m.atom.phi}};
  }
  bool quantize(const MpMatch& m, const QuantRun& q, pa_msg& msg, Support& out,
                std::vector<int32_t>& c) const {
    msg = gabor1d_fields(m.atom, N);
    const Gabor1D gq = gabor1d_decoded(msg, N);
    // The envelope support as the module computes it (positions rounded): one module more each
    // side.
    Span sp = gabor1d_span(gq.s, gq.p, N);
    if (sp.len < N) {
      sp.n0 -= 1;
      sp.len = std::min(N, sp.len + 2);
    }
    out = Support::range(sp.n0, sp.len, N);
    thread_local std::vector<double> rhu;
    residual_hu(q, out, rhu);
    const EvalFn eval = [&](const pa_msg& mm, std::vector<int32_t>& o) {
      q.pred.eval_range(mm, sp.n0, sp.len, o);
    };
    // Phase: the float atom's, or re-fitted for the quantized scale, position and frequency
    // (near 0 and 1/2 turn per module the phase is ill-conditioned): keep whichever the modules'
    // exact contribution fits better.
    Gabor1D g2 = gq;
    g2.phi = mp.fit(gq.s, gq.p, gq.xi).atom.phi;
    pa_msg alt = msg;
    alt.f[PA_T_GABOR1D_PHI] = gabor1d_fields(g2, N).f[PA_T_GABOR1D_PHI];
    std::vector<int32_t> c2;
    const double e_msg = fit_amplitude(msg, PA_T_GABOR1D_A, rhu, eval, c);
    // Often the re-fitted phase is the rounded one: the same frame needs no second fit.
    if (alt.f[PA_T_GABOR1D_PHI] != msg.f[PA_T_GABOR1D_PHI] &&
        fit_amplitude(alt, PA_T_GABOR1D_A, rhu, eval, c2) < e_msg) {
      msg = alt;
      c.swap(c2);
    }
    return msg.f[PA_T_GABOR1D_A] != 0;  // else nothing left that a frame can express here
  }
};

}  // namespace

Plan plan_mp(const Shape& s, const Options& o) {
  Plan p;
  p.method = Method::Mp;
  p.rows = s.rows;
  p.cols = s.cols;
  greedy_plan<Mp1DEngine>(s, o, p);
  return p;
}

}  // namespace detail
}  // namespace pinarray::planners
