/* Position PID on encoder counts at a fixed 16 ms period, with anti-windup (integer only). */
/*
 * Gains are the CFG_PID fields (Q8.8): KP in PWM/count, KI in PWM/(count s), KD in PWM s/count.
 * The output is a signed duty -255..255. Anti-windup by conditional integration: the integrator
 * does not grow while the output is saturated (or blocked by a limit switch) in the direction
 * of the error, and the integral term itself is bounded by the full duty. The derivative acts
 * on the measurement, so a setpoint step gives no derivative kick.
 */
#ifndef PA_NANO_PID_H
#define PA_NANO_PID_H

#include <stdint.h> /* int32_t, int16_t, uint16_t */

#ifdef __cplusplus
extern "C" {
#endif

#define PA_PID_PERIOD_MS 16 /* 62.5 Hz, the paper's controller rate */
#define PA_PID_MAX 255      /* full duty */

typedef struct pa_pid {
  uint16_t kp, ki, kd; /* Q8.8 */
  int32_t integ;       /* sum of errors, counts x ticks */
  int32_t prev_pos;
  uint8_t primed; /* prev_pos valid */
} pa_pid;

void pa_pid_init(pa_pid* p, uint16_t kp, uint16_t ki, uint16_t kd);
/* Forget the integrator and the derivative history (after enable, homing, e-stop). */
void pa_pid_reset(pa_pid* p);
/* One period: duty for target and measured position (counts). block_neg/block_pos: a limit
 * switch forbids that direction (the output is forced to 0 there, and counts as saturated). */
int16_t pa_pid_update(pa_pid* p, int32_t target, int32_t pos, uint8_t block_neg, uint8_t block_pos);

#ifdef __cplusplus
}
#endif
#endif /* PA_NANO_PID_H */
