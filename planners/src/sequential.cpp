// The paper's baseline: one addressed SETPOINT per module, largest |h_n| first.
#include <algorithm>  // std::stable_sort
#include <cmath>      // std::lround
#include <numeric>    // std::iota

#include "internal.hpp"  // plan_sequential, QuantRun

namespace pinarray::planners::detail {

Plan plan_sequential(const Shape& s, const Options& o) {
  Plan p;
  p.method = Method::Sequential;
  p.rows = s.rows;
  p.cols = s.cols;
  const int N = s.size();
  std::vector<int> order(static_cast<size_t>(N));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return std::abs(s.f(a)) > std::abs(s.f(b)); });
  const int budget = std::min(term_budget(s, o), N);
  QuantRun q(s, p);
  ErrorTrack ef(s.f);
  p.approx = Eigen::VectorXd::Zero(N);
  p.errors.assign(1, ef.rel());
  for (int k = 0; k < budget && !q.done(o); ++k) {
    const int n = order[static_cast<size_t>(k)];
    const long v = std::lround(s.f(n) * PA_HU_PER_STROKE);
    if (v == 0) break;  // the rest are already at the level
    pa_msg m = make_msg(PA_K_SETPOINT);
    // Node n + 1 addresses raster module n; one bus holds at most 127 nodes (see the docs).
    m.f[PA_SETPOINT_VALUE] = static_cast<int32_t>(std::clamp(v, -131072L, 131072L));
    p.item_module.push_back(n);
    if (n + 1 <= static_cast<int>(PA_NODE_MAX)) {
      m.node = static_cast<uint8_t>(n + 1);
      q.push(m);
    } else {
      // Not addressable on one bus: predicted all the same, node left 0, and the plan says so.
      p.unsendable =
          "sequential plan addresses more than 127 modules (one bus has node ids 1..127)";
      p.items.push_back(m);
      q.pred.set(n, m.f[PA_SETPOINT_VALUE]);
      p.errors_quantized.push_back(q.pred.rel_error(s.f));
    }
    ef.change(s.f(n), 0.0);
    p.approx(n) = s.f(n);
    p.float_terms.push_back({PA_K_SETPOINT, {double(n), s.f(n)}});
    p.errors.push_back(ef.f2 > 0 ? (s.f - p.approx).norm() / std::sqrt(ef.f2) : 0.0);
  }
  p.displayed_hu = q.pred.acc();
  align_curves(p);
  return p;
}

}  // namespace pinarray::planners::detail
