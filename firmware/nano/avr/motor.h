/* DRV8871 H-bridge on two PWM inputs (Timer0, 62.5 kHz fast PWM on OC0A/OC0B). */
#ifndef PA_NANO_MOTOR_H
#define PA_NANO_MOTOR_H

#include <stdint.h> /* int16_t */

void pa_motor_init(void);
/* duty -255..255: > 0 up (IN1 PWM, IN2 low), < 0 down (IN2 PWM, IN1 low), 0 coast. brake:
 * IN1 = IN2 = high (the DRV8871's brake), duty ignored. */
void pa_motor_set(int16_t duty, uint8_t brake);
/* Stop at once if the present command drives into a pressed switch (called in the main loop
 * between PID periods, so a switch stops the motor within microseconds, not 16 ms). */
void pa_motor_guard(uint8_t lim_lo, uint8_t lim_hi);
int16_t pa_motor_duty(void);

#endif /* PA_NANO_MOTOR_H */
