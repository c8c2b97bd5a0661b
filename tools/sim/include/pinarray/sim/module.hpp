// One simulated module: the Nano firmware's own module logic (C, compiled for the host) + actuator.
#pragma once

#include <cstdint>  // uint8_t, uint16_t, uint32_t
#include <vector>   // std::vector

#include "pinarray/protocol.h"     // pa_frame
#include "pinarray/sim/motor.hpp"  // Actuator, MotorParams

extern "C" {
#include "can_setup.h"  // pa_can_filters  (firmware/nano/logic)
#include "module.h"     // pa_module, pa_module_rx/sync/tick  (firmware/nano/logic)
}

namespace pinarray::sim {

struct ModuleSetup {
  uint32_t uid = 1;
  uint8_t node = 1;             // 1..127 on its bus
  uint8_t col = 0, row = 0;     // where it sits
  uint16_t cols = 1, rows = 1;  // array size
  double x0_mm = 35.0;          // slider position at power-up (not homed)
  int tick_phase_us = 0;        // when its 16 ms control loop runs, relative to t = 0
};

class SimModule {
 public:
  SimModule(const ModuleSetup& s, const MotorParams& p, double dt_s);
  // Receive side (the MCP2515 interrupt): the acceptance filters, then pa_module_rx().
  // Returns whether the frame was taken.
  bool rx(const pa_frame& f);
  // Control side: one 16 ms period (sync, PID, motor command); frames to send are appended.
  void tick(std::vector<pa_frame>& tx);
  // One actuator sub-step with the present motor command.
  void step_actuator();

  const pa_module& logic() const { return m_; }
  const Actuator& actuator() const { return act_; }
  Actuator& actuator() { return act_; }
  uint8_t node() const { return m_.core.node; }
  uint16_t target_hu() const { return pa_core_target(&m_.core); }  // the computed input
  int32_t accumulator() const { return m_.core.acc; }
  int tick_phase_us() const { return phase_us_; }
  bool homed() const { return (m_.status & PA_FLAG_HOMED) != 0; }
  int duty() const { return duty_; }

 private:
  pa_module m_;
  pa_can_filters filt_;
  Actuator act_;
  Drive drive_ = Drive::Coast;
  int duty_ = 0;
  int phase_us_;
  bool lo_hit_ = false;
  int32_t lo_hit_enc_ = 0;
};

}  // namespace pinarray::sim
