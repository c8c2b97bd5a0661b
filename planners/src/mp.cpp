// Paper eq. 3: matching pursuit over periodic Gabor atoms on the raster index, both steps of
// Mallat & Zhang, with MPTK-style local correlation updates; and the mp planner on top of it.
#include "pinarray/planners/mp.hpp"

#include <algorithm>  // std::max, std::min, std::fill
#include <cmath>      // std::cos, std::log2
#include <complex>    // std::complex
#include <map>        // std::map
#include <memory>     // std::unique_ptr, std::shared_ptr
#include <mutex>      // std::lock_guard
#include <tuple>      // std::tuple

#include "fftw_util.hpp"  // R2C, fftw_lock
#include "greedy.hpp"     // greedy_plan, Support
#include "internal.hpp"   // plan_mp, QuantRun

namespace pinarray::planners {

namespace detail {

std::mutex& fftw_lock() {
  static std::mutex m;
  return m;
}

R2C::R2C(int nx_, int ny_) : nx(nx_), ny(ny_) {
  std::lock_guard<std::mutex> g(fftw_lock());
  in = fftw_alloc_real(static_cast<size_t>(nx * ny));
  out = reinterpret_cast<std::complex<double>*>(
      fftw_alloc_complex(static_cast<size_t>(ny * (nx / 2 + 1))));
  plan = ny == 1 ? fftw_plan_dft_r2c_1d(nx, in, reinterpret_cast<fftw_complex*>(out), FFTW_ESTIMATE)
                 : fftw_plan_dft_r2c_2d(ny, nx, in, reinterpret_cast<fftw_complex*>(out),
                                        FFTW_ESTIMATE);
}

R2C::~R2C() {
  std::lock_guard<std::mutex> g(fftw_lock());
  fftw_destroy_plan(plan);
  fftw_free(in);
  fftw_free(out);
}

}  // namespace detail

using cd = std::complex<double>;

// Energy removed by the best atom of span{u, v} (u = e cos, v = e sin) from correlations and Gram.
static inline double pair_energy(double qu, double qv, double S0, cd Z) {
  const double uu = 0.5 * (S0 + Z.real()), vv = 0.5 * (S0 - Z.real()), uv = 0.5 * Z.imag();
  const double det = uu * vv - uv * uv;
  if (det > 1e-12 * S0 * S0) return (vv * qu * qu - 2.0 * uv * qu * qv + uu * qv * qv) / det;
  return uu >= vv ? (uu > 0 ? qu * qu / uu : 0.0) : qv * qv / vv;
}

namespace {

// FFTW plans shared by every engine of the process (plans are immutable and their new-array
// execution is thread safe; only planning needs the lock). Batch plans run over a block's frame
// buffer, whose alignment is fftw_malloc's like the buffers they were planned on; single-frame
// plans are unaligned (frames sit at any offset of that buffer).
fftw_plan cached_r2c(int Lf, int howmany) {
  static std::map<std::pair<int, int>, fftw_plan> plans;
  std::lock_guard<std::mutex> g(detail::fftw_lock());
  fftw_plan& p = plans[{Lf, howmany}];
  if (!p) {
    const int nb = Lf / 2 + 1;
    double* in = fftw_alloc_real(static_cast<size_t>(Lf) * howmany);
    fftw_complex* out = fftw_alloc_complex(static_cast<size_t>(nb) * howmany);
    const unsigned flags = FFTW_ESTIMATE | (howmany == 1 ? FFTW_UNALIGNED : 0u);
    p = fftw_plan_many_dft_r2c(1, &Lf, howmany, in, nullptr, 1, Lf, out, nullptr, 1, nb, flags);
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
  double S0 = 0;
  // The Gram at bin j depends on a frame only through s0 = n0 mod Lf: per such phase class the
  // energy is A qu^2 + B qu qv + C qv^2 (pair_energy with the Gram solved once).
  std::vector<int> cls;         // per frame
  std::vector<double> A, B, C;  // class x nb
  std::vector<double> Er, Ei;   // direct: class x nb x Lw, w_m e^{-2 pi i j (s0 + m) / Lf}
  fftw_plan batch = nullptr, one = nullptr;
};

struct Layout {
  int N = 0, pad = 0;  // the residual is kept with its first `pad` samples repeated at the end
  std::vector<BlockGeo> blocks;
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
    if (!b.full) L->pad = std::max(L->pad, b.Lw);
    const int Lf = b.Lf;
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
    // Z = sum_m w_m^2 e^{4 pi i j (s0 + m) / Lf} = e^{4 pi i j s0 / Lf} conj(W2[2j]).
    std::vector<int> cls_of(static_cast<size_t>(Lf), -1);
    int ncls = 0;
    for (int n0 : b.n0) {
      const int s0 = n0 % Lf;
      // A frame that wraps where Lf does not divide N sees the carrier restart at module 0: its
      // Gram is its own class, from the true indices (residual-independent, so computed here).
      const bool wraps = !b.exact && n0 + b.Lw > N;
      if (wraps || cls_of[static_cast<size_t>(s0)] < 0) {
        if (wraps)
          b.cls.push_back(ncls++);
        else
          cls_of[static_cast<size_t>(s0)] = ncls++;
        for (int j = 0; j < b.nb; ++j) {
          cd Z = std::polar(1.0, 2 * kPi * double((2L * j * s0) % Lf) / Lf) *
                 std::conj(W2[static_cast<size_t>((2 * j) % Lf)]);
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
          if (det > 1e-12 * b.S0 * b.S0) {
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
          if (b.direct)
            for (int m = 0; m < b.Lw; ++m) {
              const cd e = b.win[static_cast<size_t>(m)] *
                           std::polar(1.0, -2 * kPi * double((long(j) * (s0 + m)) % Lf) / Lf);
              b.Er.push_back(e.real());
              b.Ei.push_back(e.imag());
            }
        }
      }
      if (!wraps) b.cls.push_back(cls_of[static_cast<size_t>(s0)]);
    }
    b.batch = cached_r2c(Lf, static_cast<int>(b.pos.size()));
    b.one = cached_r2c(Lf, 1);
    L->blocks.push_back(std::move(b));
  }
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

struct Mp1D::Impl {
  struct Block {
    const BlockGeo* g = nullptr;
    std::unique_ptr<FftwReal> in;      // frames x Lf (FFT blocks)
    std::unique_ptr<FftwComplex> out;  // frames x nb
    std::vector<double> bestE;
    std::vector<int> bestJ;
    std::vector<double> cmaxE;  // per chunk of kChunk frames: its best
    std::vector<int> cmaxI;
    double maxE = -1;
    int maxI = 0;
  };
  static constexpr int kChunk = 32;
  int N = 0;
  std::shared_ptr<const Layout> L;
  Eigen::VectorXd r;
  std::vector<double> rp;    // r, then its first L->pad samples again: windows never wrap in it
  std::vector<double> escr;  // one frame's energies
  std::vector<Block> blocks;

  void init(const Eigen::VectorXd& signal, const MpDictionary& dict) {
    N = static_cast<int>(signal.size());
    L = layout(N, dict);
    blocks.resize(L->blocks.size());
    size_t nbmax = 0;
    for (const auto& g : L->blocks) nbmax = std::max(nbmax, static_cast<size_t>(g.nb));
    escr.resize(nbmax);
    for (size_t i = 0; i < blocks.size(); ++i) {
      Block& b = blocks[i];
      b.g = &L->blocks[i];
      const size_t nf = b.g->pos.size();
      b.in = std::make_unique<FftwReal>(nf * static_cast<size_t>(b.g->Lf));
      b.out = std::make_unique<FftwComplex>(nf * static_cast<size_t>(b.g->nb));
      b.bestE.assign(nf, 0.0);
      b.bestJ.assign(nf, 0);
      b.cmaxE.assign((nf + kChunk - 1) / kChunk, -1.0);
      b.cmaxI.assign(b.cmaxE.size(), 0);
    }
    set(signal);
  }
  void set(const Eigen::VectorXd& signal) {
    r = signal;
    rp.resize(static_cast<size_t>(N + L->pad));
    for (int n = 0; n < N + L->pad; n += N)
      std::copy(r.data(), r.data() + std::min(N, N + L->pad - n), rp.data() + n);
    for (auto& b : blocks) recompute(b);
  }
  void fill(Block& b, int i);
  void transform(Block& b, int i);
  void energies(Block& b, int i, bool fft);
  void frame(Block& b, int i) {  // one frame after a local change
    if (!b.g->direct) {
      fill(b, i);
      transform(b, i);
    }
    energies(b, i, !b.g->direct);
  }
  void chunk_max(Block& b, int c);
  void block_max(Block& b);
  void bank(Block& b);
  void recompute(Block& b) {
    const BlockGeo& G = *b.g;
    const int nf = static_cast<int>(G.pos.size());
    if (G.direct && G.hop == 1 && G.exact) {
      bank(b);
      for (int c = 0; c * kChunk < nf; ++c) chunk_max(b, c);
      block_max(b);
      return;
    }
    // All frames: one batch FFT, whatever Lf.
    for (int i = 0; i < nf; ++i) fill(b, i);
    fftw_execute_dft_r2c(G.batch, b.in->p, reinterpret_cast<fftw_complex*>(b.out->p));
    for (int i = 0; i < nf; ++i) energies(b, i, true);
    for (int c = 0; c * kChunk < nf; ++c) chunk_max(b, c);
    block_max(b);
  }
};

// A small-scale block with a frame at every module, as a filter bank: per bin j, the residual
// modulated by e^{-2 pi i j n / Lf} filtered by the window, then the quadratic forms, all as loops
// over the position (the per-frame path is dominated by its overhead at these sizes).
void Mp1D::Impl::bank(Block& b) {
  const BlockGeo& G = *b.g;
  const int Lf = G.Lf, nb = G.nb, Lw = G.Lw, h = G.h;
  // Frame q reads modules (q - h + m) mod N, m < Lw: with y extended as ye[t] = y((t - h) mod N)
  // every frame is one contiguous run ye[q .. q + Lw). (Lf divides N here, so the carrier's phase
  // is the same for any representative of the module index.)
  const int M = N + Lw - 1;
  thread_local std::vector<double> yr, yi, qr, qi;
  yr.resize(static_cast<size_t>(M));
  yi.resize(static_cast<size_t>(M));
  constexpr int kq = 512;  // positions per pass: the accumulators and inputs stay in L1
  qr.resize(kq);
  qi.resize(kq);
  std::fill(b.bestE.begin(), b.bestE.end(), 0.0);
  std::fill(b.bestJ.begin(), b.bestJ.end(), 0);
  const double* w = G.win.data();
  for (int j = 0; j < nb; ++j) {
    const bool real = (2 * j) % Lf == 0;  // carrier +-1: no imaginary part
    double cs[8], sn[8];                  // Lf <= 8 here
    for (int k = 0; k < Lf; ++k) {
      const double ang = 2 * kPi * double((j * k) % Lf) / Lf;
      cs[k] = std::cos(ang);
      sn[k] = -std::sin(ang);
    }
    // The carrier's index k = n mod Lf by a counter (not a division per module); Lf divides N,
    // so k restarts with n.
    const int nstart = ((-h) % N + N) % N;
    for (int t = 0, n = nstart, k = nstart % Lf; t < M; ++t) {
      yr[static_cast<size_t>(t)] = r(n) * cs[k];
      yi[static_cast<size_t>(t)] = r(n) * sn[k];
      if (++k == Lf) k = 0;
      if (++n == N) n = k = 0;
    }
    for (int q0 = 0; q0 < N; q0 += kq) {
      const int nq = std::min(kq, N - q0);
      double* __restrict ar = qr.data();
      double* __restrict ai = qi.data();
      std::fill(ar, ar + nq, 0.0);
      std::fill(ai, ai + nq, 0.0);
      for (int m = 0; m < Lw; ++m) {
        const double wm = w[m];
        const double* __restrict y = yr.data() + q0 + m;
        for (int q = 0; q < nq; ++q) ar[q] += wm * y[q];
        if (!real) {
          const double* __restrict z = yi.data() + q0 + m;
          for (int q = 0; q < nq; ++q) ai[q] += wm * z[q];
        }
      }
      for (int q = 0; q < nq; ++q) {
        const size_t c0 = static_cast<size_t>(G.cls[static_cast<size_t>(q0 + q)]) * nb + j;
        const double qu = ar[q], qv = -ai[q];
        const double e = G.A[c0] * qu * qu + G.B[c0] * qu * qv + G.C[c0] * qv * qv;
        if (e > b.bestE[static_cast<size_t>(q0 + q)]) {
          b.bestE[static_cast<size_t>(q0 + q)] = e;
          b.bestJ[static_cast<size_t>(q0 + q)] = j;
        }
      }
    }
  }
}

void Mp1D::Impl::fill(Block& b, int i) {
  const BlockGeo& G = *b.g;
  const int Lf = G.Lf;
  double* in = b.in->p + static_cast<size_t>(i) * Lf;
  std::fill(in, in + Lf, 0.0);
  const int n0 = G.n0[static_cast<size_t>(i)];
  const double* w = G.win.data();
  if (G.full) {  // the whole raster, wrapping once
    int n = n0, k = n0 % Lf;
    for (int m = 0; m < G.Lw; ++m) {
      in[k] += r(n) * w[m];
      if (++n == N) n = 0;
      if (++k == Lf) k = 0;
    }
    return;
  }
  const double* rr = rp.data() + n0;  // windows never wrap in rp
  for (int m = 0, k = n0 % Lf; m < G.Lw;) {
    const int run = std::min(G.Lw - m, Lf - k);
    for (int t = 0; t < run; ++t) in[k + t] += rr[m + t] * w[m + t];
    m += run;
    k = 0;
  }
}

void Mp1D::Impl::transform(Block& b, int i) {
  const BlockGeo& G = *b.g;
  fftw_execute_dft_r2c(G.one, b.in->p + static_cast<size_t>(i) * G.Lf,
                       reinterpret_cast<fftw_complex*>(b.out->p + static_cast<size_t>(i) * G.nb));
}

void Mp1D::Impl::energies(Block& b, int i, bool fft) {
  const BlockGeo& G = *b.g;
  const int Lf = G.Lf, nb = G.nb;
  const int n0 = G.n0[static_cast<size_t>(i)];
  double best = 0;
  int bestj = 0;
  if (!G.exact && n0 + G.Lw > N) {
    // The bins are not periodic on the raster here: direct sums with the true indices, the
    // carrier e^{-2 pi i j n / Lf} by one rotation per module (restarting where n wraps; a sincos
    // per term made these few frames 90 % of a recomputation at odd N); the frame's own Gram
    // class (make_layout).
    const size_t c0 = static_cast<size_t>(G.cls[static_cast<size_t>(i)]) * nb;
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
      const size_t cj = c0 + static_cast<size_t>(j);
      const double e = G.A[cj] * qu * qu + G.B[cj] * qu * qv + G.C[cj] * qv * qv;
      if (e > best) {
        best = e;
        bestj = j;
      }
    }
  } else {
    const size_t c0 = static_cast<size_t>(G.cls[static_cast<size_t>(i)]) * nb;
    const double *A = G.A.data() + c0, *B = G.B.data() + c0, *C = G.C.data() + c0;
    if (!fft) {
      const double* rr = rp.data() + n0;
      const int Lw = G.Lw;
      for (int j = 0; j < nb; ++j) {
        const double* er = G.Er.data() + (c0 + static_cast<size_t>(j)) * Lw;
        const double* ei = G.Ei.data() + (c0 + static_cast<size_t>(j)) * Lw;
        double qr = 0, qi = 0;
        for (int m = 0; m < Lw; ++m) {
          qr += rr[m] * er[m];
          qi += rr[m] * ei[m];
        }
        const double qu = qr, qv = -qi;
        const double e = A[j] * qu * qu + B[j] * qu * qv + C[j] * qv * qv;
        if (e > best) {
          best = e;
          bestj = j;
        }
      }
    } else {
      // Two passes: the quadratic forms (vectorizable), then the first largest.
      const double* X = reinterpret_cast<const double*>(b.out->p + static_cast<size_t>(i) * nb);
      double* e = escr.data();
      for (int j = 0; j < nb; ++j) {
        const double qu = X[2 * j], qv = -X[2 * j + 1];
        e[j] = A[j] * qu * qu + B[j] * qu * qv + C[j] * qv * qv;
      }
      for (int j = 0; j < nb; ++j) {
        if (e[j] > best) {
          best = e[j];
          bestj = j;
        }
      }
    }
  }
  b.bestE[static_cast<size_t>(i)] = best;
  b.bestJ[static_cast<size_t>(i)] = bestj;
}

void Mp1D::Impl::chunk_max(Block& b, int c) {
  const int i0 = c * kChunk, i1 = std::min(static_cast<int>(b.bestE.size()), i0 + kChunk);
  double e = -1;
  int at = i0;
  for (int i = i0; i < i1; ++i)
    if (b.bestE[static_cast<size_t>(i)] > e) {
      e = b.bestE[static_cast<size_t>(i)];
      at = i;
    }
  b.cmaxE[static_cast<size_t>(c)] = e;
  b.cmaxI[static_cast<size_t>(c)] = at;
}

void Mp1D::Impl::block_max(Block& b) {
  b.maxE = -1;
  for (size_t c = 0; c < b.cmaxE.size(); ++c)
    if (b.cmaxE[c] > b.maxE) {
      b.maxE = b.cmaxE[c];
      b.maxI = b.cmaxI[c];
    }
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
    double qu = 0, qv = 0, uu = 0, vv = 0, uv = 0;
    for (int i = 0; i < sp.len; ++i) {
      const double e = std::abs(d) < cut ? g : 0.0;
      const double u = e * z.real(), v = e * z.imag();
      qu += rr[n] * u;
      qv += rr[n] * v;
      uu += u * u;
      vv += v * v;
      uv += u * v;
      g *= rg;
      rg *= qg;
      d += 1;
      z *= rot;
      if (++n == N) {
        n = 0;
        z = 1.0;
      }
    }
    const PhaseFit f = solve_phase(qu, qv, uu, vv, uv);
    MpMatch m;
    m.atom = {f.a, s, p, xi, f.phi};
    m.energy = f.energy;
    return m;
  }
  thread_local std::vector<double> rr, ee, th;
  rr.resize(static_cast<size_t>(sp.len));
  ee.resize(static_cast<size_t>(sp.len));
  th.resize(static_cast<size_t>(sp.len));
  int n = sp.n0;
  for (int i = 0; i < sp.len; ++i) {
    rr[static_cast<size_t>(i)] = impl_->r(n);
    ee[static_cast<size_t>(i)] = gabor1d_env(s, p, n, N);
    th[static_cast<size_t>(i)] = xi * n;
    if (++n == N) n = 0;
  }
  const PhaseFit f = fit_phase(rr.data(), ee.data(), th.data(), sp.len);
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
             double(bb->bestJ[static_cast<size_t>(i)]) / bb->g->Lf);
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
  const int N = I.N, pad = I.L->pad;
  int n = ((n0 % N) + N) % N;
  const int c0 = n;
  for (int i = 0; i < len; ++i) {
    I.r(n) -= delta[i];
    I.rp[static_cast<size_t>(n)] = I.r(n);
    if (n < pad) I.rp[static_cast<size_t>(N + n)] = I.r(n);
    if (++n == N) n = 0;
  }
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
    for (int i : touched) I.frame(b, i);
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
    fit_amplitude(msg, PA_T_GABOR1D_A, rhu, eval, c);
    fit_amplitude(alt, PA_T_GABOR1D_A, rhu, eval, c2);
    if (sse_hu(rhu, c2) < sse_hu(rhu, c)) {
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
