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

/* The interrupt counts in 16 bits (two registers to save instead of four: the interrupt runs
 * 14,000 times a second at full speed); pa_enc_count() extends that to 32 bits, which is exact
 * as long as it is called at least every 32,767 counts (the 16 ms tick sees at most ~900). */
volatile int32_t pa_enc_counter; /* extended count; the simavr harness reads it by symbol */
static volatile uint16_t count16;
static uint16_t count16_seen;
static volatile uint8_t errors;
static uint8_t prev;
static uint8_t prev_lim = _BV(PA_LIM_LO_BIT); /* switch open (pin high) */
static volatile uint8_t lo_hit;
static volatile uint16_t lo_hit_count16;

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
      lo_hit_count16 = count16;
      lo_hit = 1;
    }
  }
  if (d == 2) {
    if (errors != 255u) ++errors;
  } else {
    count16 = (uint16_t)(count16 + (uint16_t)(int16_t)d);
  }
}

int32_t pa_enc_count(void) {
  uint16_t c;
  int32_t v;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    c = count16;
  }
  v = pa_enc_counter + (int16_t)(uint16_t)(c - count16_seen);
  count16_seen = c;
  pa_enc_counter = v;
  return v;
}

uint8_t pa_enc_errors(void) {
  return errors;
}

uint8_t pa_enc_take_lo_hit(int32_t* count) {
  uint8_t hit;
  uint16_t at;
  int32_t now = pa_enc_count();
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    hit = lo_hit;
    at = lo_hit_count16;
    lo_hit = 0;
  }
  /* The latched count is at most one tick old: the same 16-bit extension applies. */
  *count = now - (int16_t)(uint16_t)(count16_seen - at);
  return hit;
}
