/* Model of the paper's actuator for the tests: N20 1:10 motor, 2.5 mm lead screw, 70 mm stroke. */
/*
 * First-order speed response to the duty (50 rev/s of the screw at full duty, time constant
 * tau), static friction below a duty threshold, hard stops just beyond both limit switches,
 * and a quadrature encoder of cpr counts per screw revolution. Used by the host PID tests and by
 * the simavr harness, which turns its encoder count into pin edges.
 */
#ifndef PA_TEST_MOTOR_MODEL_H
#define PA_TEST_MOTOR_MODEL_H

#include <stdint.h> /* int32_t */

#ifdef __cplusplus
extern "C" {
#endif

typedef struct pa_motor_model {
  double theta;       /* screw revolutions above the lower switch */
  double omega;       /* rev/s */
  double omega_max;   /* rev/s at full duty: 50 (paper: 125 mm/s) */
  double tau;         /* s, driven and braked */
  double tau_coast;   /* s, bridge open */
  double deadband;    /* duty fraction static friction holds */
  double pitch_mm;    /* 2.5 */
  double stroke_mm;   /* 70 */
  double cpr;         /* encoder counts per screw revolution */
  int32_t enc_offset; /* encoder count at theta = 0 (power-up position is arbitrary) */
  int stuck;          /* test hook: a jam holds the slider */
} pa_motor_model;

void pa_mm_init(pa_motor_model* m, double cpr, double theta0);
/* Advance dt seconds with duty in -1..1 (brake: both bridge inputs high). */
void pa_mm_step(pa_motor_model* m, double duty, int brake, double dt);
int32_t pa_mm_count(const pa_motor_model* m);
int pa_mm_lim_lo(const pa_motor_model* m);
int pa_mm_lim_hi(const pa_motor_model* m);
double pa_mm_mm(const pa_motor_model* m); /* slider height above the lower switch, mm */

#ifdef __cplusplus
}
#endif
#endif /* PA_TEST_MOTOR_MODEL_H */
