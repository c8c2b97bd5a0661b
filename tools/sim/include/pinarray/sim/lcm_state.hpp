// The simulated array as an LCM array_state_t (heights in strokes) for viewers and recorders.
#pragma once

#include <cstdint>  // int64_t
#include <vector>   // std::vector

#include "pinarray/array_state_t.hpp"  // pinarray::array_state_t
#include "pinarray/sim/array.hpp"      // SimArray

namespace pinarray::sim {

// target: each module's computed input (pa_core_target); position: the slider (true height,
// 0 = lower switch, 1 = 70 mm); predicted: the given vector (a planner's prediction) or, when
// empty, the target. Heights are strokes from the bottom, like feedback_t.position.
pinarray::array_state_t make_array_state(const SimArray& a, int64_t utime,
                                         const std::vector<float>& predicted = {});

}  // namespace pinarray::sim
