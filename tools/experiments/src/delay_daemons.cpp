// The delay experiments on one pinarrayd per bus, driven by one plan with a shared start.
#include <algorithm>  // std::min, std::max
#include <chrono>     // std::chrono::steady_clock
#include <cmath>      // std::atan2, std::cos, std::sin, std::round
#include <stdexcept>  // std::runtime_error
#include <vector>     // std::vector

#include <Eigen/Dense>  // Eigen::Matrix3d, Eigen::Vector3d

#include "pinarray/experiments/delay.hpp"  // DelayOptions, DelayPoint, binary_frames, wave_frame
#include "pinarray/experiments/fleet.hpp"  // Fleet, FleetOptions
#include "pinarray/sim/array.hpp"          // shape_for
#include "pinarray/protocol.h"             // PA_LAYOUT_HASH

namespace pinarray::experiments {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr size_t kMaxItems = 4096;   // pinarrayd's limit of one plan (kMaxPlanItems)
constexpr double kFeedbackS = 0.01;  // FEEDBACK every 10 ms from the first and last module
constexpr double kLeadS = 1.5;       // the shared start this far after publishing (repeats fit)
// How long to wait for FEEDBACK that the daemons publish late (a host starved of CPU).
constexpr double kLateFeedbackS = 30.0;

FleetOptions fleet_options(const DelayOptions& o, int n, double t_msg) {
  FleetOptions f;
  sim::shape_for(n, f.rows, f.cols);
  f.n = n;
  f.max_per_bus = o.max_per_bus;
  f.bitrate = o.bitrate;
  f.t_msg_s = t_msg;
  f.pinarrayd = o.pinarrayd;
  f.realtime = o.daemons_realtime;
  f.hosts = o.hosts;
  return f;
}

pinarray::plan_t make_plan(const FleetOptions& f, int64_t id, int8_t display, double t_msg) {
  pinarray::plan_t p{};
  p.utime = Fleet::now_us();
  p.version = pinarray::plan_t::VERSION;
  p.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
  p.first_item = 0;  // a whole plan, not a streamed part
  p.more = false;
  p.plan_id = id;
  p.source = "pinarray-delay";
  p.display = display;
  p.clear_first = false;
  p.rows = static_cast<int16_t>(f.rows);
  p.cols = static_cast<int16_t>(f.cols);
  p.t_msg_s = t_msg;
  p.start_utime = p.utime + static_cast<int64_t>(kLeadS * 1e6);
  p.addressing = pinarray::plan_t::ADDRESS_MODULE;
  p.num_items = 0;
  return p;
}

void add_item(pinarray::plan_t& p, const DelayFrame& fr) {
  pinarray::plan_item_t it{};
  it.kind = fr.msg.kind;
  it.node = static_cast<int16_t>(fr.module < 0 ? 0 : fr.module + 1);  // module 1 + raster index
  it.replace = fr.msg.replace != 0;
  for (int k = 0; k < PA_MAX_FIELDS && k < 7; ++k) it.field[k] = fr.msg.f[k];
  p.items.push_back(it);
  p.num_items = static_cast<int32_t>(p.items.size());
}

void fleet_counters(const Fleet& f, DelayPoint* p) {
  p->frames = p->late_starts = p->deadline_misses = p->catch_up_frames = 0;
  for (const pinarray::status_t& st : f.statuses()) {
    p->frames += st.frames_sent;
    p->late_starts += st.late_starts;
    p->deadline_misses += st.deadline_misses;
    p->catch_up_frames += st.catch_up_frames;
  }
}

// Least squares x(t) = c + a cos(w t) + b sin(w t) over samples in [t0, t1): the phase
// atan2(b, a), so that x ~ R cos(w t - phase). NaN when fewer than 8 samples.
double phase_of(const std::vector<FeedbackSample>& s, int64_t t0, int64_t t1, double w) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d y = Eigen::Vector3d::Zero();
  int k = 0;
  for (const FeedbackSample& q : s) {
    if (q.t_us < t0 || q.t_us >= t1) continue;
    const double t = static_cast<double>(q.t_us - t0) * 1e-6;
    const Eigen::Vector3d r(1.0, std::cos(w * t), std::sin(w * t));
    A += r * r.transpose();
    y += r * q.position;
    ++k;
  }
  if (k < 8) return std::nan("");
  const Eigen::Vector3d c = A.ldlt().solve(y);
  return std::atan2(c(2), c(1));
}

// When x crosses thr (linear between samples), first after t_from; NaN if it never does.
double crossing_s(const std::vector<FeedbackSample>& s, int64_t t_from, double thr) {
  for (size_t i = 1; i < s.size(); ++i) {
    if (s[i - 1].t_us < t_from) continue;
    const double a = s[i - 1].position - thr, b = s[i].position - thr;
    if ((a < 0) != (b < 0) || b == 0) {
      const double u = a == b ? 0.0 : a / (a - b);
      return (static_cast<double>(s[i - 1].t_us) +
              u * static_cast<double>(s[i].t_us - s[i - 1].t_us)) *
             1e-6;
    }
  }
  return std::nan("");
}

double mean_position(const std::vector<FeedbackSample>& s, int64_t t0, int64_t t1) {
  double m = 0;
  int k = 0;
  for (const FeedbackSample& q : s) {
    if (q.t_us >= t0 && q.t_us < t1) {
      m += q.position;
      ++k;
    }
  }
  return k ? m / k : std::nan("");
}

void mean_std(const std::vector<double>& v, double* m, double* sd) {
  *m = 0;
  for (double x : v) *m += x;
  if (!v.empty()) *m /= static_cast<double>(v.size());
  double s = 0;
  for (double x : v) s += (x - *m) * (x - *m);
  *sd = v.size() > 1 ? std::sqrt(s / static_cast<double>(v.size() - 1)) : 0.0;
}
}  // namespace

DelayPoint run_wave_daemons(const DelayOptions& o, SendMethod method, int n, double t_msg) {
  DelayPoint p;
  if (n < 2) throw std::invalid_argument("the traveling wave needs N >= 2");
  const double T = o.wave_period_s, w = 2 * kPi / T;
  const auto per = static_cast<int64_t>(std::llround(T / t_msg));  // frames per period
  // One plan of at most kMaxItems frames: one period to settle, the windows, one spare.
  const int windows =
      static_cast<int>(std::min<int64_t>(o.windows, static_cast<int64_t>(kMaxItems) / per - 2));
  if (windows < 1) throw std::invalid_argument("wave: T / T_msg too long for one plan");
  const FleetOptions fo = fleet_options(o, n, t_msg);
  Fleet fleet(fo);
  p.buses = fleet.buses();
  fleet.request_feedback(0, kFeedbackS);
  fleet.request_feedback(n - 1, kFeedbackS);
  pinarray::plan_t plan = make_plan(fo, 1, pinarray::plan_t::DISPLAY_RAW, t_msg);
  const int64_t frames = per * (windows + 2);
  for (int64_t j = 0; j < frames; ++j) add_item(plan, wave_frame(o, method, n, t_msg, j));
  p.plan_repeats = fleet.publish_until_all_have(plan);
  const double run_s = kLeadS + static_cast<double>(frames) * t_msg;
  fleet.pump(run_s + 0.2);
  const int64_t rec_end_us =
      plan.start_utime + std::llround(static_cast<double>(frames) * t_msg * 1e6);
  fleet.pump_until_samples({0, n - 1}, rec_end_us, kLateFeedbackS);
  const std::vector<FeedbackSample> s0 = fleet.samples(0), s1 = fleet.samples(n - 1);
  fleet.pump(0.3);  // one more status from every daemon (5 Hz)
  fleet_counters(fleet, &p);
  p.sim_s = run_s;
  if (fleet.stop() != 0) throw std::runtime_error("a pinarrayd did not exit cleanly");
  // The first module leads, the last lags by the wave's spatial phase (plus T_msg (N - 1)
  // sequentially): per window the difference of the fundamental's phases.
  const double pred = predicted_delay(DelayKind::Wave, method, n, t_msg, T);
  const auto per_us = static_cast<int64_t>(std::llround(T * 1e6));
  std::vector<double> taus;
  auto delay = [&](int64_t t0, int64_t t1) {
    const double f0 = phase_of(s0, t0, t1, w), f1 = phase_of(s1, t0, t1, w);
    double d = (f1 - f0) / w;  // x1(t) = x0(t - d): phase grows by w d
    d -= T * std::round((d - pred) / T);
    return d;
  };
  const int64_t rec0 = plan.start_utime + per_us;  // after one period to settle
  for (int k = 0; k < windows; ++k) {
    const double d = delay(rec0 + k * per_us, rec0 + (k + 1) * per_us);
    if (!std::isnan(d)) taus.push_back(d);
  }
  p.windows = static_cast<int>(taus.size());
  mean_std(taus, &p.tau_mean_s, &p.tau_std_s);
  p.tau_phase_s = delay(rec0, rec0 + windows * per_us);
  p.tau_s = p.tau_phase_s;
  p.measured = !std::isnan(p.tau_s) && p.windows == windows;
  if (!p.measured) {
    p.note = "too few FEEDBACK samples (" + std::to_string(s0.size()) + ", " +
             std::to_string(s1.size()) + ")";
  }
  p.ncc_peak = 0;
  p.refresh_s = method == SendMethod::Broadcast ? t_msg : t_msg * n;
  return p;
}

DelayPoint run_binary_daemons(const DelayOptions& o, SendMethod method, int n, double t_msg) {
  DelayPoint p;
  const FleetOptions fo = fleet_options(o, n, t_msg);
  Fleet fleet(fo);
  p.buses = fleet.buses();
  fleet.request_feedback(0, kFeedbackS);
  fleet.request_feedback(n - 1, kFeedbackS);
  fleet.pump(0.3);  // feedback running before the first change
  std::vector<double> delays;
  const int changes = 2 * o.cycles;
  const int8_t display = method == SendMethod::Latched ? pinarray::plan_t::DISPLAY_LATCHED
                                                       : pinarray::plan_t::DISPLAY_PROGRESSIVE;
  double run_s = 0;
  constexpr double kSettleS = 0.4;  // the first-order actuators (tau 50 ms) settle in 8 tau
  for (int j = 0; j < changes; ++j) {
    const double v = j % 2 == 0 ? o.binary_height : 0.0;
    pinarray::plan_t plan = make_plan(fo, 1 + j, display, t_msg);
    for (const DelayFrame& fr : binary_frames(method, n, v, false)) add_item(plan, fr);
    p.plan_repeats += fleet.publish_until_all_have(plan);
    const int frames = static_cast<int>(plan.items.size()) + (display ? 2 : 0);
    const double span = kLeadS + frames * t_msg + kSettleS;
    fleet.pump(span);
    run_s += span;
    // Each module's step: half-way between where it was before the start and where it settled.
    const int64_t t_start = plan.start_utime;
    const int64_t t_end = t_start + static_cast<int64_t>((span - kLeadS) * 1e6);
    fleet.pump_until_samples({0, n - 1}, t_end, kLateFeedbackS);
    const std::vector<FeedbackSample> s0 = fleet.samples(0), s1 = fleet.samples(n - 1);
    const int64_t before = t_start - 200000, after = t_end - 100000;
    const double a0 = mean_position(s0, before, t_start), b0 = mean_position(s0, after, t_end);
    const double a1 = mean_position(s1, before, t_start), b1 = mean_position(s1, after, t_end);
    // A module that did not take the step (its plan lost) gives no delay, not a wrong one.
    const double step = std::fabs(v - (j % 2 == 0 ? 0.0 : o.binary_height));
    const bool moved = std::fabs(b0 - a0) > step / 2 && std::fabs(b1 - a1) > step / 2;
    const double c0 = crossing_s(s0, t_start, (a0 + b0) / 2);
    const double c1 = crossing_s(s1, t_start, (a1 + b1) / 2);
    if (moved && !std::isnan(c0) && !std::isnan(c1)) delays.push_back(c1 - c0);
  }
  fleet.pump(0.3);  // one more status from every daemon (5 Hz)
  fleet_counters(fleet, &p);
  p.sim_s = run_s;
  if (fleet.stop() != 0) throw std::runtime_error("a pinarrayd did not exit cleanly");
  p.windows = static_cast<int>(delays.size());
  mean_std(delays, &p.tau_mean_s, &p.tau_std_s);
  p.tau_s = p.tau_mean_s;
  p.measured = p.windows == changes;
  if (!p.measured) p.note = "a module's step was not seen in its FEEDBACK";
  return p;
}

}  // namespace pinarray::experiments
