// array_state_t from a SimArray.
#include "pinarray/sim/lcm_state.hpp"

namespace pinarray::sim {

pinarray::array_state_t make_array_state(const SimArray& a, int64_t utime,
                                         const std::vector<float>& predicted) {
  pinarray::array_state_t s;
  s.utime = utime;
  s.rows = static_cast<int16_t>(a.config().rows);
  s.cols = static_cast<int16_t>(a.config().cols);
  s.n = a.size();
  s.target.resize(static_cast<size_t>(s.n));
  s.position.resize(static_cast<size_t>(s.n));
  s.predicted.resize(static_cast<size_t>(s.n));
  const double stroke = a.config().motor.stroke_mm;
  for (int i = 0; i < s.n; ++i) {
    const SimModule& m = a.module(i);
    const auto k = static_cast<size_t>(i);
    s.target[k] = static_cast<float>(m.target_hu() / 65536.0);
    s.position[k] = static_cast<float>(m.actuator().position_mm() / stroke);
    s.predicted[k] = predicted.size() == s.position.size() ? predicted[k] : s.target[k];
  }
  return s;
}

}  // namespace pinarray::sim
