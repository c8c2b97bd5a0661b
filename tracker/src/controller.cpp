// Gaussian placement by slope inversion (closed loop) or along the path (open loop); plan_t.
#include "pinarray/tracker/controller.hpp"
#include "pinarray/protocol.h"  // PA_LAYOUT_HASH

#include <algorithm>  // std::clamp
#include <cmath>      // std::exp, std::lround, std::sqrt

namespace pinarray::tracker {

namespace {
constexpr double kG = 9.81;
}

RbfController::RbfController(ArrayGeometry g, BallSpec b, ControllerParams p)
    : g_(g), b_(b), p_(p) {}

double RbfController::accel_at(double r) const {
  // h(r) = A stroke exp(-r^2/s^2) (r, s in modules); slope dh/dR in m/m with R = r pitch;
  // a rolling ball accelerates by g / (1 + I/(m R^2)) times the slope; back to modules/s^2.
  double s = p_.sigma;
  double slope = 2.0 * std::abs(p_.amplitude) * g_.stroke_m * r / (s * s * g_.pitch_m) *
                 std::exp(-r * r / (s * s));
  return kG / (1.0 + b_.inertia_k) * slope / g_.pitch_m;
}

double RbfController::offset_for(double a) const {
  // accel_at rises monotonically on [0, sigma/sqrt2]: bisection.
  double lo = 0, hi = p_.sigma / std::sqrt(2.0);
  if (a >= accel_at(hi)) return hi;
  for (int i = 0; i < 40; ++i) {
    double m = 0.5 * (lo + hi);
    (accel_at(m) < a ? lo : hi) = m;
  }
  return 0.5 * (lo + hi);
}

RbfTerm RbfController::closed_loop(const RefPoint& ref, cv::Point2d ball, cv::Point2d vel) const {
  // Where the ball and the reference will be when this shape is shown.
  cv::Point2d p = ball + vel * p_.latency_s;
  cv::Point2d pr = ref.p + ref.v * p_.latency_s;
  cv::Point2d a = ref.a + (pr - p) * p_.kp + (ref.v - vel) * p_.kd;
  double an = cv::norm(a);
  RbfTerm t;
  t.amplitude = p_.amplitude;
  t.sigma = p_.sigma;
  // A dip pulls the ball towards its centre: put the centre ahead in the direction of a.
  t.centre = an > 1e-9 ? p + a * (offset_for(an) / an) : p;
  return t;
}

RbfTerm RbfController::open_loop(const RefPoint& ref_lead) const {
  RbfTerm t;
  t.amplitude = p_.amplitude;
  t.sigma = p_.sigma;
  t.centre = ref_lead.p;
  return t;
}

pa_msg rbf_msg(const RbfTerm& t, bool* clamped) {
  pa_msg m{};
  m.kind = PA_K_T_RBF;
  m.replace = 1;
  bool c = false;
  auto field = [&c](double v, long lo, long hi) {
    long r = std::lround(v);
    if (r < lo || r > hi) c = true;
    return static_cast<int32_t>(std::clamp(r, lo, hi));
  };
  m.f[PA_T_RBF_A] = field(t.amplitude * (PA_HU_PER_STROKE / PA_AMP_HU), -32768, 32767);
  m.f[PA_T_RBF_W] = field(16384.0 / t.sigma, 1, 65535);
  m.f[PA_T_RBF_DX] = field(t.centre.x * 64.0, -32768, 32767);
  m.f[PA_T_RBF_DY] = field(t.centre.y * 64.0, -32768, 32767);
  if (clamped) *clamped = c;
  return m;
}

pinarray::plan_t rbf_plan(const RbfTerm& t, int64_t plan_id, int64_t utime, int rows, int cols) {
  pa_msg m = rbf_msg(t);
  pinarray::plan_t p;
  p.utime = utime;
  p.version = pinarray::plan_t::VERSION;
  p.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
  p.first_item = 0;  // a whole plan, not a streamed part
  p.more = false;
  p.plan_id = plan_id;
  p.source = "tracker";
  p.display = pinarray::plan_t::DISPLAY_RAW;
  p.clear_first = false;
  p.rows = static_cast<int16_t>(rows);
  p.cols = static_cast<int16_t>(cols);
  p.t_msg_s = 0;
  p.start_utime = 0;  // at once: the newest ball position matters, not a shared start
  p.addressing = pinarray::plan_t::ADDRESS_NODE;
  pinarray::plan_item_t it{};
  it.kind = PA_K_T_RBF;
  it.node = 0;
  it.replace = true;
  for (int i = 0; i < 7; ++i) it.field[i] = i < PA_T_RBF_NFIELDS ? m.f[i] : 0;
  p.items.push_back(it);
  p.num_items = 1;
  return p;
}

}  // namespace pinarray::tracker
