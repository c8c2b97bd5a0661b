/* Encoder interrupt: each edge of A or B looks up (previous, present) state in a 16-entry table. */
/*
 * Worst case the edges come every 1/(50 rev/s x CPR): 71 us (1143 cycles) at CPR 280. The
 * interrupt is about 50 cycles; the CAN receive interrupt, the only long one, re-enables
 * interrupts right after its prologue, and the main loop's atomic sections are short, so an
 * edge waits at most a few dozen cycles. The simavr test drives edges at full speed
 * during a saturated bus and checks that not one count is lost.
 */
#include "encoder.h"       /* pa_enc_* */
#include <avr/interrupt.h> /* ISR, cli/sei */
#include <util/atomic.h>   /* ATOMIC_BLOCK */
#include "board.h"         /* PA_ENC_* */

volatile int32_t pa_enc_counter; /* extern linkage: the simavr harness reads it by symbol */
static volatile uint8_t errors;
static uint8_t prev;
static uint8_t prev_lim = _BV(PA_LIM_LO_BIT); /* switch open (pin high) */
static volatile uint8_t lo_hit;
static volatile int32_t lo_hit_count;

/* Index (prev << 2) | now, states as B:A; +1 for A leading B. 2 = invalid (both changed). */
static const int8_t step[16] = {0, 1, -1, 2, -1, 0, 2, 1, 1, 2, 0, -1, 2, -1, 1, 0};

void pa_enc_init(void) {
  DDRC &= (uint8_t)~PA_ENC_MASK;
  PORTC |= PA_ENC_MASK; /* pull-ups: Hall sensors are open collector */
  prev = (uint8_t)(PA_ENC_PIN & PA_ENC_MASK);
  /* The lower switch shares the vector: its closing edge latches the count for homing. */
  PCMSK1 |= _BV(PCINT8) | _BV(PCINT9) | _BV(PCINT10);
  PCIFR = _BV(PCIF1);
  PCICR |= _BV(PCIE1);
}

ISR(PCINT1_vect) {
  uint8_t pins = PA_ENC_PIN;
  uint8_t now = (uint8_t)(pins & PA_ENC_MASK);
  uint8_t lim = (uint8_t)(pins & _BV(PA_LIM_LO_BIT));
  int8_t d = step[(uint8_t)(prev << 2) | now];
  prev = now;
  if (lim != prev_lim) {
    prev_lim = lim;
    if (!lim) { /* closed: low */
      lo_hit_count = pa_enc_counter;
      lo_hit = 1;
    }
  }
  if (d == 2) {
    if (errors != 255u) ++errors;
  } else {
    pa_enc_counter += d;
  }
}

int32_t pa_enc_count(void) {
  int32_t c;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    c = pa_enc_counter;
  }
  return c;
}

uint8_t pa_enc_errors(void) {
  return errors;
}

uint8_t pa_enc_take_lo_hit(int32_t* count) {
  uint8_t hit;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    hit = lo_hit;
    *count = lo_hit_count;
    lo_hit = 0;
  }
  return hit;
}
