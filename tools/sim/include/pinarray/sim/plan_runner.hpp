// A plan_t on a SimArray, sent as pinarrayd sends it: one frame per T_msg, on every bus at once.
#pragma once

#include <cstdint>  // int64_t

#include "pinarray/plan_t.hpp"     // pinarray::plan_t
#include "pinarray/sim/array.hpp"  // SimArray

namespace pinarray::sim {

struct PlanSchedule {
  int64_t t_end_ns = 0;  // when the last frame is handed to the buses
  int frames = 0;        // frame slots used (CLEAR and LATCH included)
};

// Validates every item (kind, fields exactly in range: pa_encode must not clamp) before
// queuing anything: throws std::invalid_argument naming the first bad item, and then nothing
// was queued. Addressed items (SETPOINT, addressed CONTROL/CONFIG) use the planners' convention
// node = raster module + 1 and go to that module's bus with its node there; terms and node-0
// control go to every bus in the same slot, so every bus shows a latched shape (CLEAR hold,
// items, LATCH) at the same instant: the in-process stand-in for a shared start time.
PlanSchedule schedule_plan(SimArray& a, const pinarray::plan_t& p, int64_t t0_ns,
                           double default_t_msg_s);

}  // namespace pinarray::sim
