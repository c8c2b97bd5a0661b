/* DRV8871 drive: sign-magnitude PWM with coast on the off phase (IN1/IN2 truth table). */
#include "motor.h"  /* pa_motor_* */
#include <avr/io.h> /* TCCR0A, OCR0A, ... */

static int16_t duty_now;

void pa_motor_init(void) {
  PORTD &= (uint8_t) ~(_BV(PD5) | _BV(PD6));
  DDRD |= _BV(PD5) | _BV(PD6);
  TCCR0A = _BV(WGM01) | _BV(WGM00); /* fast PWM, outputs disconnected until a duty is set */
  TCCR0B = _BV(CS00);               /* no prescaler: 16 MHz / 256 = 62.5 kHz, inaudible */
  OCR0A = 0;
  OCR0B = 0;
  duty_now = 0;
}

void pa_motor_set(int16_t duty, uint8_t brake) {
  uint8_t a = TCCR0A & (uint8_t) ~(_BV(COM0A1) | _BV(COM0A0) | _BV(COM0B1) | _BV(COM0B0));
  if (duty > 255) duty = 255;
  if (duty < -255) duty = -255;
  if (brake) {
    TCCR0A = a;
    PORTD |= _BV(PD5) | _BV(PD6);
    duty_now = 0;
    return;
  }
  PORTD &= (uint8_t) ~(_BV(PD5) | _BV(PD6));
  if (duty > 0) {
    OCR0A = (uint8_t)duty;
    a |= _BV(COM0A1); /* non-inverting on IN1 */
  } else if (duty < 0) {
    OCR0B = (uint8_t)-duty;
    a |= _BV(COM0B1); /* non-inverting on IN2 */
  }
  /* duty 0: both disconnected and low: coast (fast PWM at OCR = 0 would still pulse). */
  TCCR0A = a;
  duty_now = duty;
}

void pa_motor_guard(uint8_t lim_lo, uint8_t lim_hi) {
  if ((duty_now < 0 && lim_lo) || (duty_now > 0 && lim_hi)) pa_motor_set(0, 0);
}

int16_t pa_motor_duty(void) {
  return duty_now;
}
