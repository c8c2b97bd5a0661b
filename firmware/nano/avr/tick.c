/* Timer1 compare-match interrupt counting 16 ms periods for the PID. */
#include "tick.h"          /* pa_tick_* */
#include <avr/interrupt.h> /* ISR */
#include <util/atomic.h>   /* ATOMIC_BLOCK */

static volatile uint8_t ticks;

void pa_tick_init(void) {
  TCCR1A = 0;
  TCCR1B = _BV(WGM12) | _BV(CS12); /* CTC on OCR1A, clk / 256 = 62.5 kHz */
  OCR1A = 999;                     /* 1000 counts: 16.000 ms */
  TIMSK1 = _BV(OCIE1A);
}

ISR(TIMER1_COMPA_vect) {
  ++ticks;
}

uint8_t pa_tick_take(void) {
  uint8_t t;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    t = ticks;
    ticks = 0;
  }
  return t;
}
