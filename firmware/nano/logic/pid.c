/* Integer position PID with conditional-integration anti-windup (host and AVR). */
#include "pid.h" /* pa_pid, PA_PID_* */

#define PA_TERM_MAX ((int32_t)1 << 24) /* each term clamped before the sum: no int32 overflow */
#define PA_INTEG_MAX 16383L            /* ki (< 2^16) x integ stays below 2^30 */

static int32_t clamp32(int32_t v, int32_t lim) {
  return v > lim ? lim : (v < -lim ? -lim : v);
}

void pa_pid_init(pa_pid* p, uint16_t kp, uint16_t ki, uint16_t kd) {
  p->kp = kp;
  p->ki = ki;
  p->kd = kd;
  pa_pid_reset(p);
}

void pa_pid_reset(pa_pid* p) {
  p->integ = 0;
  p->prev_pos = 0;
  p->primed = 0;
}

/* Integral term in Q8 duty: ki * integ * dt = ki * integ * 16 / 1000. */
static int32_t i_term(const pa_pid* p, int32_t integ) {
  return clamp32((int32_t)p->ki * integ / 125 * 2, (int32_t)PA_PID_MAX << 8);
}

int16_t pa_pid_update(pa_pid* p, int32_t target, int32_t pos, uint8_t block_neg,
                      uint8_t block_pos) {
  int32_t e = clamp32(target - pos, 32767);
  int32_t dpos = p->primed ? clamp32(pos - p->prev_pos, 512) : 0;
  int32_t pt = clamp32((int32_t)p->kp * e, PA_TERM_MAX);
  /* -kd * dpos / dt in Q8 duty: dt = 16 ms, so x 1000 / 16 = x 125 / 2. */
  int32_t dt = clamp32(-((int32_t)p->kd * dpos / 2) * 125, PA_TERM_MAX);
  int32_t integ = clamp32(p->integ + e, PA_INTEG_MAX);
  int32_t u = pt + i_term(p, integ) + dt;
  const int32_t umax = (int32_t)PA_PID_MAX << 8;
  uint8_t sat_pos = (uint8_t)(u > umax || block_pos);
  uint8_t sat_neg = (uint8_t)(u < -umax || block_neg);
  /* Anti-windup: keep the new integral only if it does not push further into saturation. */
  if ((sat_pos && e > 0) || (sat_neg && e < 0)) {
    integ = p->integ;
    u = pt + i_term(p, integ) + dt;
  }
  p->integ = integ;
  p->prev_pos = pos;
  p->primed = 1;
  u = clamp32((u + 128) >> 8, PA_PID_MAX);
  if ((u < 0 && block_neg) || (u > 0 && block_pos)) u = 0;
  return (int16_t)u;
}
