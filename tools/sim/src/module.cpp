// Simulated module: firmware module logic (pa_module) driving the actuator model.
#include "pinarray/sim/module.hpp"

namespace pinarray::sim {

SimModule::SimModule(const ModuleSetup& s, const MotorParams& p, double dt_s)
    : act_(p, dt_s, s.x0_mm), phase_us_(s.tick_phase_us) {
  pa_nano_cfg cfg;
  pa_cfg_defaults(&cfg, s.uid);
  cfg.node = s.node;
  cfg.col = s.col;
  cfg.row = s.row;
  cfg.cols_m1 = static_cast<uint8_t>(s.cols - 1u);
  cfg.rows_m1 = static_cast<uint8_t>(s.rows - 1u);
  // The module's idea of its drive train must match the model's (as the EEPROM would).
  cfg.cpr = static_cast<decltype(cfg.cpr)>(p.cpr);
  cfg.pitch_um = static_cast<decltype(cfg.pitch_um)>(p.pitch_mm * 1000.0 + 0.5);
  cfg.stroke_um = static_cast<decltype(cfg.stroke_um)>(p.stroke_mm * 1000.0 + 0.5);
  pa_module_init(&m_, &cfg);
  pa_can_filters_for(m_.core.node, &filt_);
}

void SimModule::step_actuator() {
  const bool was = act_.limit_lo();
  act_.step(drive_, duty_);
  if (!was && act_.limit_lo()) {
    lo_hit_ = true;
    lo_hit_enc_ = act_.encoder_at(0.0);  // the closing point
  }
}

bool SimModule::rx(const pa_frame& f) {
  if (!pa_can_filters_accept(&filt_, f.id)) return false;
  (void)pa_module_rx(&m_, &f);
  return true;
}

void SimModule::tick(std::vector<pa_frame>& tx) {
  pa_module_in in{};  // zeroed: fields the firmware adds later default to "nothing happened"
  in.enc = act_.encoder();
  in.lim_lo = act_.limit_lo() ? 1 : 0;
  in.lim_hi = act_.limit_hi() ? 1 : 0;
  // The encoder interrupt latches the count where the lower switch closed (the firmware homes
  // there, not where the slider stopped after overrunning it).
  in.lo_hit = lo_hit_ ? 1 : 0;
  in.lo_hit_enc = lo_hit_enc_;
  lo_hit_ = false;
  in.rx_overflows = m_.core.rx_overflows;  // a simulated controller has no error counters
  pa_module_out out{};
  pa_module_sync(&m_);
  pa_module_tick(&m_, &in, &out);
  if (out.brake) {
    drive_ = Drive::Brake;
    duty_ = 0;
  } else if (out.pwm == 0) {
    drive_ = Drive::Coast;  // both bridge inputs low (motor.c)
    duty_ = 0;
  } else {
    drive_ = Drive::Pwm;
    duty_ = out.pwm;
  }
  if (out.refilter) pa_can_filters_for(m_.core.node, &filt_);
  for (uint8_t b : {uint8_t{PA_TX_FEEDBACK}, uint8_t{PA_TX_HEARTBEAT}, uint8_t{PA_TX_IDENT},
                    uint8_t{PA_TX_STATS}}) {
    pa_frame fr;
    if ((out.tx & b) && pa_module_frame(&m_, b, &fr) == 0) tx.push_back(fr);
  }
}

}  // namespace pinarray::sim
