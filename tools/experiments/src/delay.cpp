// Delay experiments: build the host's frame stream, run the simulated array, measure by NCC.
#include "pinarray/experiments/delay.hpp"

#include <algorithm>  // std::max, std::min
#include <chrono>     // std::chrono::steady_clock
#include <cmath>      // std::cos, std::sin, std::log, std::lround
#include <complex>    // std::complex, std::polar, std::arg
#include <cstdio>     // std::snprintf
#include <map>        // std::map
#include <sstream>    // std::ostringstream
#include <stdexcept>  // std::invalid_argument
#include <utility>    // std::pair

#include "pinarray/experiments/ncc.hpp"  // ncc_delay
#include "pinarray/protocol.h"           // pa_msg, PA_K_*
#include "pinarray/sim/array.hpp"        // SimArray, shape_for, kMs

namespace pinarray::experiments {

namespace {
constexpr double kPi = 3.14159265358979323846;
using sim::kMs;

int64_t ns(double s) {
  return static_cast<int64_t>(std::llround(s * 1e9));
}

// A step signal from change events, sampled at t (the value of the last event at or before t).
struct StepSignal {
  double initial = 0;
  std::vector<std::pair<int64_t, double>> ev;
  std::vector<double> sample(int64_t t0, int64_t dt, size_t count) const {
    std::vector<double> out(count);
    size_t j = 0;
    double v = initial;
    for (size_t i = 0; i < count; ++i) {
      const int64_t t = t0 + static_cast<int64_t>(i) * dt;
      while (j < ev.size() && ev[j].first <= t) v = ev[j++].second;
      out[i] = v;
    }
    return out;
  }
};

sim::ArrayConfig array_for(const DelayOptions& o, int n, bool dynamics) {
  sim::ArrayConfig cfg;
  sim::shape_for(n, cfg.rows, cfg.cols);
  cfg.max_per_bus = o.max_per_bus;
  cfg.bitrate = o.bitrate;
  cfg.dynamics = dynamics;
  cfg.seed = o.seed + static_cast<uint64_t>(n);
  return cfg;
}

// Delay of `last` behind `first`: over the whole record, and per window of win samples.
void measure(DelayPoint& p, const std::vector<double>& x, const std::vector<double>& y_full,
             size_t lag_off, double dt, double lag_min, double lag_max, size_t win) {
  // y_full[j] is at x's time index j - lag_off (lag_off = -lag_min / dt samples).
  const auto nlag = static_cast<size_t>(std::lround((lag_max - lag_min) / dt)) + 1;
  const NccResult all = ncc_delay(x, y_full, dt, lag_min, lag_max);
  (void)lag_off;
  p.tau_s = all.lag_s;
  p.ncc_peak = all.peak;
  p.measured = all.ok;
  if (!all.ok) p.note = "a signal is flat";
  std::vector<double> taus;
  for (size_t w0 = 0; w0 + win <= x.size(); w0 += win) {
    const std::vector<double> xw(x.begin() + static_cast<long>(w0),
                                 x.begin() + static_cast<long>(w0 + win));
    const std::vector<double> yw(y_full.begin() + static_cast<long>(w0),
                                 y_full.begin() + static_cast<long>(w0 + win + nlag - 1));
    const NccResult r = ncc_delay(xw, yw, dt, lag_min, lag_max);
    if (r.ok) taus.push_back(r.lag_s);
  }
  double m = 0, s = 0;
  for (double t : taus) m += t;
  if (!taus.empty()) m /= static_cast<double>(taus.size());
  for (double t : taus) s += (t - m) * (t - m);
  p.windows = static_cast<int>(taus.size());
  p.tau_mean_s = m;
  p.tau_std_s = taus.size() > 1 ? std::sqrt(s / static_cast<double>(taus.size() - 1)) : 0.0;
}

}  // namespace

std::vector<DelayFrame> binary_frames(SendMethod method, int n, double v, bool latch_frames) {
  std::vector<DelayFrame> out;
  if (method == SendMethod::Broadcast) {
    // One DCT term t = 0 with replace: every module's accumulator := a_0.
    pa_msg m{};
    m.kind = PA_K_T_DCT1D;
    m.replace = 1;
    m.f[PA_T_DCT1D_A] = static_cast<int32_t>(std::lround(v * 16384.0));
    m.f[PA_T_DCT1D_T] = 0;
    out.push_back({m, -1});
    return out;
  }
  const bool latched = method == SendMethod::Latched && latch_frames;
  if (latched) {
    pa_msg c{};
    c.kind = PA_K_CTL_CLEAR;
    c.f[PA_CTL_CLEAR_HOLD] = 1;  // hold the display until LATCH
    out.push_back({c, -1});
  }
  for (int i = 0; i < n; ++i) {
    pa_msg m{};
    m.kind = PA_K_SETPOINT;
    m.f[PA_SETPOINT_VALUE] = static_cast<int32_t>(std::lround(v * 65536.0));
    out.push_back({m, i});
  }
  if (latched) {
    pa_msg l{};
    l.kind = PA_K_CTL_LATCH;
    out.push_back({l, -1});
  }
  return out;
}

DelayFrame wave_frame(const DelayOptions& o, SendMethod method, int n, double t_msg, int64_t j) {
  const double T = o.wave_period_s, v = 2 * kPi / T;
  pa_msg m{};
  if (method == SendMethod::Broadcast) {
    // f_n = a sin(k n) + b cos(k n) with a = cos(v t), b = -sin(v t): sin(k n - v t).
    const double t = static_cast<double>(j) * t_msg;
    m.kind = PA_K_T_WAVE;
    m.replace = 1;
    const double turns = 1.0 / (4.0 * (n - 1));  // k_N in turns per module, Q32
    m.f[PA_T_WAVE_K] = static_cast<int32_t>(
        static_cast<uint32_t>(std::llround(turns * 4294967296.0) & 0xFFFFFFFFll));
    m.f[PA_T_WAVE_A] =
        static_cast<int32_t>(std::lround(o.wave_amplitude * std::cos(v * t) * 16384));
    m.f[PA_T_WAVE_B] =
        static_cast<int32_t>(std::lround(-o.wave_amplitude * std::sin(v * t) * 16384));
    return {m, -1};
  }
  // The sequential display of the same wave: the shape at the start of each sweep, one
  // module per T_msg (module N - 1 hears of it (N - 1) T_msg after module 0).
  const double k_n = kPi / (2.0 * (n - 1));  // rad per module: the last one a quarter turn on
  const int mod = static_cast<int>(j % n);
  const double ts = static_cast<double>(j - mod) * t_msg;
  m.kind = PA_K_SETPOINT;
  m.f[PA_SETPOINT_VALUE] =
      static_cast<int32_t>(std::lround(o.wave_amplitude * std::sin(k_n * mod - v * ts) * 65536));
  return {m, mod};
}

namespace {

DelayPoint run_binary(const DelayOptions& o, SendMethod method, int n, double t_msg) {
  DelayPoint p;
  sim::SimArray a(array_for(o, n, false));
  p.buses = a.buses();
  const int last = n - 1;
  a.watch = {0, last};
  StepSignal s0, s1;
  s0.initial = s1.initial = a.module(0).target_hu();
  a.on_target = [&](int m, int64_t t, uint16_t hu) {
    if (m == 0) s0.ev.emplace_back(t, hu);
    if (m == last) s1.ev.emplace_back(t, hu);  // both when n == 1
  };
  const int64_t tm = ns(t_msg);
  // Each pattern is held for the sweep's length (and the latched plan's CLEAR and LATCH).
  const int64_t h = (std::max<int64_t>(n, 2) + (method == SendMethod::Latched ? 2 : 0)) * tm;
  const int64_t t0 = 10 * kMs;
  const int changes = 2 * o.cycles;
  for (int j = 0; j < changes; ++j) {
    const double v = j % 2 == 0 ? o.binary_height : 0.0;
    const int64_t tj = t0 + j * h;
    const std::vector<DelayFrame> fr = binary_frames(method, n, v, true);
    for (size_t i = 0; i < fr.size(); ++i) {
      pa_msg m = fr[i].msg;
      int bus = -1;  // all buses
      if (fr[i].module >= 0) {
        const sim::Placement pl = a.placement(fr[i].module);
        bus = pl.bus;
        m.node = pl.node;
      }
      a.send(bus, m, tj + static_cast<int64_t>(i) * tm);
    }
  }
  const int64_t t_end = t0 + changes * h + h;
  a.run_until(t_end);
  p.sim_s = static_cast<double>(t_end) / 1e9;
  p.frames = a.frames_delivered();
  // Sample finely enough for T_msg, at most ~2^20 samples of record.
  const double span = static_cast<double>(changes * h) / 1e9;
  const double dt = std::max(t_msg / 20.0, span / 1048576.0);
  const int64_t dtn = ns(dt);
  const double hs = static_cast<double>(h) / 1e9;
  const double lag_min = -std::floor(hs / 2 / dt) * dt;
  const double lag_max = std::floor((hs - t_msg / 2) / dt) * dt;
  const auto nx = static_cast<size_t>(changes * h / dtn);
  const auto nlag = static_cast<size_t>(std::lround((lag_max - lag_min) / dt)) + 1;
  const std::vector<double> x = s0.sample(t0, dtn, nx);
  const std::vector<double> y = s1.sample(t0 + ns(lag_min), dtn, nx + nlag - 1);
  measure(p, x, y, 0, dt, lag_min, lag_max, static_cast<size_t>(2 * h / dtn));
  return p;
}

DelayPoint run_wave(const DelayOptions& o, SendMethod method, int n, double t_msg) {
  DelayPoint p;
  if (n < 2) throw std::invalid_argument("the traveling wave needs N >= 2");
  sim::SimArray a(array_for(o, n, true));
  p.buses = a.buses();
  a.boot(1.0);
  const int64_t t_start = a.now_ns() + 20 * kMs;
  const double T = o.wave_period_s, v = 2 * kPi / T;
  const int64_t tm = ns(t_msg);
  const int total_periods = 2 + o.windows;  // settle, windows, room for the lag
  const auto frames = static_cast<int64_t>(std::ceil(total_periods * T / t_msg)) + 1;
  for (int64_t j = 0; j < frames; ++j) {
    const DelayFrame fr = wave_frame(o, method, n, t_msg, j);
    pa_msg m = fr.msg;
    int bus = -1;
    if (fr.module >= 0) {
      const sim::Placement pl = a.placement(fr.module);
      bus = pl.bus;
      m.node = pl.node;
    }
    a.send(bus, m, t_start + j * tm);
  }
  std::vector<double> e0, e1;
  const int64_t rec0 = t_start;
  a.on_step = [&](int64_t t) {
    if (t <= rec0) return;
    e0.push_back(a.module(0).actuator().encoder());
    e1.push_back(a.module(n - 1).actuator().encoder());
  };
  const int64_t t_end = t_start + ns(total_periods * T);
  a.run_until(t_end);
  p.sim_s = static_cast<double>(t_end) / 1e9;
  p.frames = a.frames_delivered();
  const double dt = a.config().dt_s;
  const auto per = static_cast<size_t>(std::lround(T / dt));
  const double lag_min = -std::floor(T / 4 / dt) * dt;
  const double lag_max = std::floor(0.9 * T / dt) * dt;
  const auto off = static_cast<size_t>(std::lround(-lag_min / dt));
  const auto nx = per * static_cast<size_t>(o.windows);
  const auto nlag = static_cast<size_t>(std::lround((lag_max - lag_min) / dt)) + 1;
  // x: module 0 over the windows (after one period to settle); y from lag_min before them.
  const std::vector<double> x(e0.begin() + static_cast<long>(per),
                              e0.begin() + static_cast<long>(per + nx));
  const std::vector<double> y(e1.begin() + static_cast<long>(per - off),
                              e1.begin() + static_cast<long>(per - off + nx + nlag - 1));
  measure(p, x, y, off, dt, lag_min, lag_max, per);
  // Fundamental: phase of each signal at 1/T over the same whole periods.
  std::complex<double> c0 = 0, c1 = 0;
  for (size_t i = 0; i < nx; ++i) {
    const std::complex<double> w = std::polar(1.0, -v * static_cast<double>(i) * dt);
    c0 += x[i] * w;
    c1 += e1[per + i] * w;
  }
  double d = -std::arg(c1 / c0) / v;  // y lags x by d (mod T)
  d -= T * std::round((d - p.tau_s) / T);
  p.tau_phase_s = d;
  p.refresh_s = method == SendMethod::Broadcast ? t_msg : t_msg * n;
  return p;
}
}  // namespace

const char* kind_name(DelayKind k) {
  return k == DelayKind::Binary ? "binary" : "wave";
}
const char* method_name(SendMethod m) {
  return m == SendMethod::Broadcast ? "broadcast"
         : m == SendMethod::Latched ? "latched"
                                    : "sequential";
}
const char* backend_name(Backend b) {
  return b == Backend::Daemons ? "daemons" : "in-process";
}

double predicted_delay(DelayKind k, SendMethod m, int n, double t_msg_s, double wave_period_s) {
  // Latched: every module changes at the one LATCH frame, on every bus at the same time.
  const double seq = m == SendMethod::Sequential ? t_msg_s * (n - 1) : 0.0;
  return k == DelayKind::Binary ? seq : wave_period_s / 4 + seq;
}

DelayPoint run_delay_point(const DelayOptions& o, SendMethod m, int n, double t_msg_s) {
  if (n < 1 || t_msg_s <= 0) throw std::invalid_argument("N >= 1 and T_msg > 0 required");
  const auto w0 = std::chrono::steady_clock::now();
  DelayPoint p;
  const double pred = predicted_delay(o.kind, m, n, t_msg_s, o.wave_period_s);
  if (o.kind == DelayKind::Wave && pred > o.max_tau_fraction * o.wave_period_s) {
    p.note = "predicted delay > " + std::to_string(o.max_tau_fraction) +
             " T: a periodic signal's delay is only defined modulo T";
  } else if (o.kind == DelayKind::Wave && n < 2) {
    p.note = "the traveling wave needs N >= 2";
  } else if (o.kind == DelayKind::Wave && m == SendMethod::Latched) {
    throw std::invalid_argument("latched is a binary-refresh method (a wave is a stream)");
  } else if (o.backend == Backend::Daemons) {
    p = o.kind == DelayKind::Binary ? run_binary_daemons(o, m, n, t_msg_s)
                                    : run_wave_daemons(o, m, n, t_msg_s);
  } else {
    p = o.kind == DelayKind::Binary ? run_binary(o, m, n, t_msg_s) : run_wave(o, m, n, t_msg_s);
  }
  p.backend = o.backend;
  p.kind = o.kind;
  p.method = m;
  p.n = n;
  p.t_msg_s = t_msg_s;
  p.predicted_s = pred;
  if (p.buses == 0) p.buses = (n + o.max_per_bus - 1) / o.max_per_bus;
  p.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  return p;
}

double fit_alpha(const std::vector<int>& n, const std::vector<double>& tau) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int k = 0;
  for (size_t i = 0; i < n.size() && i < tau.size(); ++i) {
    if (tau[i] <= 0 || n[i] < 1) continue;
    const double lx = std::log(n[i]), ly = std::log(tau[i]);
    sx += lx;
    sy += ly;
    sxx += lx * lx;
    sxy += lx * ly;
    ++k;
  }
  const double den = k * sxx - sx * sx;
  if (k < 2 || den <= 0) return std::nan("");
  return (k * sxy - sx * sy) / den;
}

DelayResult run_delay_experiment(const DelayOptions& o, const Progress& progress) {
  DelayResult r;
  r.options = o;
  const int total = static_cast<int>(o.methods.size() * o.t_msg_s.size() * o.n_list.size());
  int done = 0;
  for (SendMethod m : o.methods) {
    for (double tm : o.t_msg_s) {
      std::vector<int> ns_;
      std::vector<double> taus;
      for (int n : o.n_list) {
        if (progress) {
          char buf[160];
          std::snprintf(buf, sizeof buf, "%s %s N=%d T_msg=%g ms", kind_name(o.kind),
                        method_name(m), n, tm * 1e3);
          progress(buf, done, total);
        }
        DelayPoint p = run_delay_point(o, m, n, tm);
        if (p.measured) {
          ns_.push_back(n);
          taus.push_back(p.tau_s);
        }
        r.points.push_back(p);
        ++done;
      }
      const double alpha = fit_alpha(ns_, taus);
      if (!std::isnan(alpha)) r.alpha.push_back({m, tm, alpha, static_cast<int>(ns_.size())});
    }
  }
  if (progress) progress("done", done, total);
  return r;
}

nlohmann::json to_json(const DelayResult& r) {
  nlohmann::json j;
  const DelayOptions& o = r.options;
  j["experiment"] = kind_name(o.kind);
  j["options"] = {{"cycles", o.cycles},
                  {"binary_height", o.binary_height},
                  {"wave_period_s", o.wave_period_s},
                  {"wave_amplitude", o.wave_amplitude},
                  {"windows", o.windows},
                  {"max_per_bus", o.max_per_bus},
                  {"bitrate", o.bitrate},
                  {"seed", o.seed},
                  {"backend", backend_name(o.backend)}};
  j["points"] = nlohmann::json::array();
  for (const DelayPoint& p : r.points) {
    nlohmann::json q = {{"method", method_name(p.method)},
                        {"n", p.n},
                        {"buses", p.buses},
                        {"t_msg_s", p.t_msg_s},
                        {"measured", p.measured},
                        {"predicted_s", p.predicted_s},
                        {"sim_s", p.sim_s},
                        {"wall_s", p.wall_s},
                        {"frames", p.frames},
                        {"backend", backend_name(p.backend)},
                        {"late_starts", p.late_starts},
                        {"deadline_misses", p.deadline_misses},
                        {"catch_up_frames", p.catch_up_frames},
                        {"plan_repeats", p.plan_repeats}};
    if (p.measured) {
      q["tau_s"] = p.tau_s;
      q["tau_mean_s"] = p.tau_mean_s;
      q["tau_std_s"] = p.tau_std_s;
      q["windows"] = p.windows;
      q["ncc_peak"] = p.ncc_peak;
      q["error_s"] = p.tau_s - p.predicted_s;
      if (p.kind == DelayKind::Wave) {
        q["tau_phase_s"] = p.tau_phase_s;
        q["refresh_s"] = p.refresh_s;
      }
    } else {
      q["note"] = p.note;
    }
    j["points"].push_back(q);
  }
  j["alpha"] = nlohmann::json::array();
  for (const AlphaFit& a : r.alpha) {
    j["alpha"].push_back({{"method", method_name(a.method)},
                          {"t_msg_s", a.t_msg_s},
                          {"alpha", a.alpha},
                          {"points", a.points}});
  }
  return j;
}

std::string to_table(const DelayResult& r) {
  std::ostringstream os;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%-10s %6s %5s %6s %10s %9s %10s %9s %10s %9s\n", "method", "N",
                "buses", "T_msg", "tau[ms]", "std[ms]", "pred[ms]", "diff[ms]", "phase[ms]",
                "sim/wall");
  os << kind_name(r.options.kind) << " delay experiment ("
     << (r.options.backend == Backend::Daemons ? "one pinarrayd per bus, real time"
                                               : "in-process simulator")
     << ")\n"
     << buf;
  for (const DelayPoint& p : r.points) {
    if (!p.measured) {
      std::snprintf(buf, sizeof buf, "%-10s %6d %5d %6.1f %10s %9s %10.1f  (%s)\n",
                    method_name(p.method), p.n, p.buses, p.t_msg_s * 1e3, "-", "-",
                    p.predicted_s * 1e3, p.note.c_str());
    } else {
      char ph[32] = "-";
      if (p.kind == DelayKind::Wave) std::snprintf(ph, sizeof ph, "%.2f", p.tau_phase_s * 1e3);
      std::snprintf(buf, sizeof buf, "%-10s %6d %5d %6.1f %10.2f %9.2f %10.1f %9.2f %10s %9.0f\n",
                    method_name(p.method), p.n, p.buses, p.t_msg_s * 1e3, p.tau_s * 1e3,
                    p.tau_std_s * 1e3, p.predicted_s * 1e3, (p.tau_s - p.predicted_s) * 1e3, ph,
                    p.wall_s > 0 ? p.sim_s / p.wall_s : 0.0);
    }
    os << buf;
  }
  for (const AlphaFit& a : r.alpha) {
    std::snprintf(buf, sizeof buf,
                  "alpha (tau ~ N^alpha) %-10s T_msg=%4.1f ms: %.4f over %d points\n",
                  method_name(a.method), a.t_msg_s * 1e3, a.alpha, a.points);
    os << buf;
  }
  return os.str();
}

}  // namespace pinarray::experiments
