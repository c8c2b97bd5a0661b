/* Actuator model (first-order motor, friction, lead screw, stops, encoder) for the tests. */
#include "motor_model.h" /* pa_motor_model */
#include <math.h>        /* floor, fabs */

void pa_mm_init(pa_motor_model* m, double cpr, double theta0) {
  m->theta = theta0;
  m->omega = 0;
  m->omega_max = 50.0;
  m->tau = 0.030;
  m->tau_coast = 0.100;
  m->deadband = 0.08;
  m->pitch_mm = 2.5;
  m->stroke_mm = 70.0;
  m->cpr = cpr;
  m->enc_offset = 12345;
  m->stuck = 0;
}

void pa_mm_step(pa_motor_model* m, double duty, int brake, double dt) {
  double stop_lo = -0.5 / m->pitch_mm; /* 0.5 mm of switch travel */
  double stop_hi = (m->stroke_mm + 0.5) / m->pitch_mm;
  double target, tau;
  if (duty > 1) duty = 1;
  if (duty < -1) duty = -1;
  if (brake) {
    target = 0;
    tau = m->tau;
  } else if (fabs(duty) <= m->deadband) {
    target = 0;
    tau = duty == 0 ? m->tau_coast : m->tau;
  } else {
    double eff = (fabs(duty) - m->deadband) / (1 - m->deadband);
    target = (duty > 0 ? 1 : -1) * eff * m->omega_max;
    tau = m->tau;
  }
  m->omega += (target - m->omega) * (dt / (tau + dt)); /* implicit Euler: stable for any dt */
  if (m->stuck) m->omega = 0;
  m->theta += m->omega * dt;
  if (m->theta < stop_lo) {
    m->theta = stop_lo;
    m->omega = 0;
  }
  if (m->theta > stop_hi) {
    m->theta = stop_hi;
    m->omega = 0;
  }
}

int32_t pa_mm_count(const pa_motor_model* m) {
  return (int32_t)floor(m->theta * m->cpr) + m->enc_offset;
}
int pa_mm_lim_lo(const pa_motor_model* m) {
  return m->theta <= 0;
}
int pa_mm_lim_hi(const pa_motor_model* m) {
  return m->theta * m->pitch_mm >= m->stroke_mm;
}
double pa_mm_mm(const pa_motor_model* m) {
  return m->theta * m->pitch_mm;
}
