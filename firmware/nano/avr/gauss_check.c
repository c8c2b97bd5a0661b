/* Test firmware for simavr: the Gabor1D envelope's AVR assembly against its C reference. */
/*
 * Built as pa-gauss-check.elf (term_eval.c with PA_GAUSS_CHECK); nano_sim_test's "gauss" mode
 * runs it and reads the counters below by symbol. Every exponent e (0..15) and every
 * mantissa byte m8 (0..255), each with ad at 0, 2^31 and 256 points over 0 .. 2^(33 - e) (the
 * first test's boundary lies inside, near 2^(32 - e) * 256 / mant) plus a pseudo-random low
 * part; the envelope (distance, sign, the e = 0 pair) at the same (e, m8) with random p_frac
 * and pp. A mismatch keeps its inputs.
 */
#include <stdint.h> /* uint32_t */

int16_t pa_gauss_period_avr(uint32_t ad, uint8_t m8, uint8_t e);
int16_t pa_gabor1d_env_avr(uint32_t p_frac, uint16_t pp, uint16_t w);
int16_t pa_check_period_c(uint32_t ad, uint8_t m8, uint8_t e);
int16_t pa_check_env_c(uint32_t p_frac, uint16_t pp, uint16_t w);

volatile uint32_t pa_check_n;       /* comparisons made */
volatile uint32_t pa_check_bad;     /* of them unequal */
volatile uint32_t pa_check_nonzero; /* of them with a nonzero value (the test sees the table) */
volatile uint32_t
    pa_check_first[3]; /* first mismatch: ad or p_frac, m8 | e << 8 | pp << 16, kind */
volatile uint8_t pa_check_done;

/* The harness looks this table up at load time (the module's probes); nothing here to probe. */
static uint8_t no_probe[4];
__attribute__((used)) const void* const pa_probe[7] = {no_probe, no_probe, no_probe, no_probe,
                                                       no_probe, no_probe, no_probe};

static uint32_t lcg = 12345u;
static uint32_t rnd(void) {
  lcg = lcg * 1664525u + 1013904223u;
  return lcg;
}

static void check(int16_t a, int16_t c, uint32_t x, uint32_t y, uint32_t kind) {
  ++pa_check_n;
  if (c != 0) ++pa_check_nonzero;
  if (a != c) {
    if (pa_check_bad == 0) {
      pa_check_first[0] = x;
      pa_check_first[1] = y;
      pa_check_first[2] = kind;
    }
    ++pa_check_bad;
  }
}

int main(void) {
  uint8_t e = 0;
  do {
    uint8_t m8 = 0;
    do {
      uint16_t k;
      uint32_t span = e <= 1u ? 0x80000000u : ((uint32_t)1u << (33u - e));
      uint32_t ad;
      check(pa_gauss_period_avr(0, m8, e), pa_check_period_c(0, m8, e), 0, m8 | (uint32_t)e << 8,
            0);
      ad = 0x80000000u;
      check(pa_gauss_period_avr(ad, m8, e), pa_check_period_c(ad, m8, e), ad, m8 | (uint32_t)e << 8,
            0);
      for (k = 0; k < 256u; ++k) {
        ad = (span >> 8) * k + (rnd() & ((span >> 8) - 1u));
        if (ad > 0x80000000u) ad = 0x80000000u - (ad & 0xFFFFu); /* ad <= 2^31 by construction */
        check(pa_gauss_period_avr(ad, m8, e), pa_check_period_c(ad, m8, e), ad,
              m8 | (uint32_t)e << 8, 0);
      }
      for (k = 0; k < 32u; ++k) {
        uint32_t pf = rnd();
        uint16_t pp = (uint16_t)(pf >> 16) ^ (uint16_t)(rnd() & (k < 16u ? 0x00FFu : 0xFFFFu));
        uint16_t w = (uint16_t)(m8 | (uint16_t)e << 8);
        check(pa_gabor1d_env_avr(pf, pp, w), pa_check_env_c(pf, pp, w), pf,
              m8 | (uint32_t)e << 8 | (uint32_t)pp << 16, 1);
      }
    } while (++m8 != 0u);
  } while (++e < 16u);
  pa_check_done = 1;
  for (;;) {
  }
}
