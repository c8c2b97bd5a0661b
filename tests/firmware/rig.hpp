// Host test rig: a pa_module driving the actuator model at 1 kHz, PID every 16 ms.
#pragma once

#include <cmath>    // std::floor
#include <cstdint>  // int32_t
#include <vector>   // std::vector

extern "C" {
#include "module.h"       // pa_module, pa_module_*
#include "motor_model.h"  // pa_motor_model
}

namespace rig {

inline pa_frame control(uint8_t op, uint8_t node = 0, uint8_t b1 = 0, uint8_t b2 = 0) {
  pa_frame f{};
  f.id = PA_ID(PA_FC_CONTROL, node);
  f.dlc = 8;
  f.data[0] = op;
  f.data[1] = b1;
  f.data[2] = b2;
  return f;
}

inline pa_frame encode(const pa_msg& m) {
  pa_frame f{};
  pa_encode(&m, &f, nullptr);
  return f;
}

inline pa_msg msg(uint8_t kind, uint8_t node = 0) {
  pa_msg m{};
  m.kind = kind;
  m.node = node;
  return m;
}

inline pa_frame setpoint(uint8_t node, int32_t hu) {
  pa_msg m = msg(PA_K_SETPOINT, node);
  m.f[PA_SETPOINT_VALUE] = hu;
  return encode(m);
}

struct Rig {
  pa_nano_cfg cfg{};
  pa_module mod{};
  pa_motor_model mm{};
  pa_module_out out{};
  std::vector<pa_frame> sent;  // frames the module asked to transmit
  uint8_t lo_hit = 0;
  int32_t lo_hit_enc = 0;
  uint8_t tec = 0, rec = 0, eflg = 0;  // the controller's error registers, as the firmware reads
  uint16_t rx_overflows = 0;
  long ms = 0;

  explicit Rig(double theta0 = 4.0, uint8_t node = 1) {
    pa_cfg_defaults(&cfg, 0xC0FFEEu);
    cfg.node = node;
    cfg.level = 0;  // hu = height above the lower switch
    pa_module_init(&mod, &cfg);
    pa_mm_init(&mm, cfg.cpr, theta0);
  }
  void rx(const pa_frame& f) { pa_module_rx(&mod, &f); }
  void tick() {
    pa_module_in in{pa_mm_count(&mm),
                    (uint8_t)pa_mm_lim_lo(&mm),
                    (uint8_t)pa_mm_lim_hi(&mm),
                    lo_hit,
                    lo_hit_enc,
                    tec,
                    rec,
                    eflg,
                    rx_overflows};
    lo_hit = 0;
    pa_module_sync(&mod);
    pa_module_tick(&mod, &in, &out);
    for (uint8_t b = PA_TX_FEEDBACK; b <= PA_TX_STATS; b = (uint8_t)(b << 1)) {
      pa_frame f{};
      if ((out.tx & b) && pa_module_frame(&mod, b, &f) == 0) sent.push_back(f);
    }
  }
  // Advance t milliseconds: the model at 1 kHz, the module every 16 ms.
  void run_ms(long t) {
    for (long i = 0; i < t; ++i, ++ms) {
      if (ms % PA_PID_PERIOD_MS == 0) tick();
      int was = pa_mm_lim_lo(&mm);
      pa_mm_step(&mm, out.pwm / 255.0, out.brake, 0.001);
      if (!was && pa_mm_lim_lo(&mm)) {  // the encoder interrupt latches the count at closure
        lo_hit = 1;
        lo_hit_enc = mm.enc_offset;  // theta = 0 exactly
      }
    }
  }
  void enable_and_home(long max_ms = 5000) {
    rx(control(4));
    rx(control(3));
    for (long t = 0; t < max_ms && !(mod.status & PA_FLAG_HOMED); t += 16) run_ms(16);
  }
  double mm_pos() const { return pa_mm_mm(&mm); }
};

}  // namespace rig
