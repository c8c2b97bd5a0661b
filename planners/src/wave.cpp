// Paper eq. 6: the traveling wave f_n = A sin(k_N n - v t) as one replacing T_WAVE frame per
// message period, a = A cos(v t), b = -A sin(v t).
#include <cmath>  // std::sin, std::cos

#include "internal.hpp"  // plan_wave, QuantRun

namespace pinarray::planners::detail {

Plan plan_wave(const Shape& s, const Options& o) {
  Plan p;
  p.method = Method::Wave;
  p.rows = s.rows;
  p.cols = s.cols;
  const int N = s.size();
  if (N < 2) throw std::invalid_argument("wave needs at least 2 modules");
  if (!(o.wave_period_s > 0) || !(o.t_msg_s > 0))
    throw std::invalid_argument("wave period and message period must be positive");
  if (!(std::abs(o.wave_amplitude) <= 2.0))
    throw std::invalid_argument("wave amplitude beyond 2 strokes");
  const int frames =
      o.max_terms > 0 ? o.max_terms : static_cast<int>(std::lround(o.wave_period_s / o.t_msg_s));
  // k_N = pi / (2 (N - 1)) rad per module: the last module is always a quarter period ahead.
  const double k_turns = 1.0 / (4.0 * (N - 1));
  const uint32_t kq = static_cast<uint32_t>(std::llround(k_turns * 4294967296.0));
  const double v = 2 * kPi / o.wave_period_s;
  Predictor pred(s.rows, s.cols);
  p.errors.assign(1, 1.0);
  p.errors_quantized.assign(1, 1.0);
  p.approx = Eigen::VectorXd::Zero(N);
  for (int i = 0; i < frames; ++i) {
    const double t = i * o.t_msg_s;
    Eigen::VectorXd target(N);
    for (int n = 0; n < N; ++n)
      target(n) = o.wave_amplitude * std::sin(2 * kPi * k_turns * n - v * t);
    const double a = o.wave_amplitude * std::cos(v * t), b = -o.wave_amplitude * std::sin(v * t);
    pa_msg m = make_msg(PA_K_T_WAVE);
    m.replace = 1;
    m.f[PA_T_WAVE_K] = static_cast<int32_t>(kq);
    m.f[PA_T_WAVE_A] = amp_raw(a);
    m.f[PA_T_WAVE_B] = amp_raw(b);
    check_frame(m);
    p.items.push_back(m);
    pred.apply(m);
    const double nt = target.norm();
    for (int n = 0; n < N; ++n)
      p.approx(n) = a * std::sin(2 * kPi * k_turns * n) + b * std::cos(2 * kPi * k_turns * n);
    p.errors.push_back(nt > 0 ? (target - p.approx).norm() / nt : 0.0);
    p.errors_quantized.push_back(pred.rel_error(target));
    p.float_terms.push_back({PA_K_T_WAVE, {k_turns, a, b}});
    p.frame_targets.push_back(target);
  }
  p.displayed_hu = pred.acc();
  return p;
}

}  // namespace pinarray::planners::detail
