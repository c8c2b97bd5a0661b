/* Fixed-point evaluation of every broadcast term form at one module (shared host/AVR code). */
#include "pinarray/term_eval.h" /* pa_geom, pa_eval, pa_eval_data, pa_amp_scale, pa_cos_q15 */
#include "term_tables.h"        /* pa_cos_table, pa_gauss_table, PA_ROM_I16 */

/* floor(num * 2^32 / den + 1/2) mod 2^32 for num < den <= 2^24, by long division: the AVR has
 * no divider and this runs only when the geometry is configured. */
static uint32_t pa_frac32(uint32_t num, uint32_t den) {
  uint32_t q = 0, rem = num;
  uint8_t i;
  for (i = 0; i < 32u; ++i) {
    rem <<= 1;
    q <<= 1;
    if (rem >= den) {
      rem -= den;
      q |= 1u;
    }
  }
  if ((rem << 1) >= den) ++q; /* round to nearest */
  return q;
}

int pa_geom_init(pa_geom* g, uint8_t x, uint8_t y, uint16_t cols, uint16_t rows) {
  uint32_t n, total;
  g->x = 0;
  g->y = 0;
  g->cols = 0;
  g->rows = 0;
  g->n = 0;
  g->n_total = 0;
  g->k_dct1d = g->k_dct_x = g->k_dct_y = 0;
  g->p_frac = 0;
  g->x2 = g->y2 = 0;
  g->x64 = g->y64 = 0;
  if (cols == 0u || rows == 0u || cols > 256u || rows > 256u || x >= cols || y >= rows) return -1;
  n = (uint32_t)y * cols + x;
  total = (uint32_t)rows * cols;
  g->x = x;
  g->y = y;
  g->cols = cols;
  g->rows = rows;
  g->n = (uint16_t)n;
  g->n_total = total;
  g->k_dct1d = pa_frac32(2u * n + 1u, 4u * total);
  g->k_dct_x = pa_frac32(2u * (uint32_t)x + 1u, 4u * (uint32_t)cols);
  g->k_dct_y = pa_frac32(2u * (uint32_t)y + 1u, 4u * (uint32_t)rows);
  /* n / N of the period in Q32 (rounded): Gabor1D distances are exact to 2^-33 period. */
  g->p_frac = pa_frac32(n, total);
  /* The coordinates in the units of the Gabor2D (half module) and RBF (1/64 module) centres. */
  g->x2 = (uint16_t)(2u * x);
  g->y2 = (uint16_t)(2u * y);
  g->x64 = (int16_t)(64 * (int16_t)x);
  g->y64 = (int16_t)(64 * (int16_t)y);
  return 0;
}

/*
 * AVR cost notes (16 MHz ATmega328P, avr-gcc 5.4): the evaluation runs once per received term
 * frame, so on a saturated 1 Mbit/s bus it has a few hundred cycles. There is an 8x8 hardware
 * multiplier (2 cycles) but avr-gcc's widening 16x16 -> 32 multiplies are library calls with
 * register shuffling around them, and there is no barrel shifter (a 32-bit shift costs 4
 * cycles per bit, variable shifts loop). So: the products are inline MUL sequences
 * (pa_mulu16 & co. below, with the plain C product beside them for every other compiler, and
 * tests/firmware checking the AVR build against the host bit for bit); every shift is either
 * a byte move or a short 16-bit one, or a multiply by a power of two; the tables are
 * monotonic so an interpolation step is an 8x8 multiply.
 *
 * Every result is bit for bit what the straightforward evaluation (kept as the reference in
 * tests/firmware/term_eval_ref.c) gives: the golden vectors and the error bounds in
 * docs/protocol.md are those of the reference.
 */
#if defined(__GNUC__)
#define PA_INLINE static inline __attribute__((always_inline))
#define PA_NOINLINE static __attribute__((noinline))
#else
#define PA_INLINE static inline
#define PA_NOINLINE static
#endif

#if defined(__AVR__) && defined(__AVR_HAVE_MUL__)
/* a * b, unsigned 16 x 16 -> 32: four MULs, 18 cycles (__umulhisi3 and its call: ~40). */
PA_INLINE uint32_t pa_mulu16(uint16_t a, uint16_t b) {
  uint32_t r;
  uint8_t z;
  __asm__(
      "mul %A2, %A3\n\t"
      "movw %A0, r0\n\t"
      "mul %B2, %B3\n\t"
      "movw %C0, r0\n\t"
      "clr %1\n\t"
      "mul %B2, %A3\n\t"
      "add %B0, r0\n\t"
      "adc %C0, r1\n\t"
      "adc %D0, %1\n\t"
      "mul %A2, %B3\n\t"
      "add %B0, r0\n\t"
      "adc %C0, r1\n\t"
      "adc %D0, %1\n\t"
      "clr __zero_reg__"
      : "=&r"(r), "=&r"(z)
      : "r"(a), "r"(b));
  return r;
}
/* a * b, signed 16 x 16 -> 32 (Atmel AVR201). MULSU needs r16..r23: constraint "a". */
PA_INLINE int32_t pa_muls16(int16_t a, int16_t b) {
  int32_t r;
  uint8_t z;
  __asm__(
      "muls %B2, %B3\n\t"
      "movw %C0, r0\n\t"
      "mul %A2, %A3\n\t"
      "movw %A0, r0\n\t"
      "clr %1\n\t"
      "mulsu %B2, %A3\n\t"
      "sbc %D0, %1\n\t"
      "add %B0, r0\n\t"
      "adc %C0, r1\n\t"
      "adc %D0, %1\n\t"
      "mulsu %B3, %A2\n\t"
      "sbc %D0, %1\n\t"
      "add %B0, r0\n\t"
      "adc %C0, r1\n\t"
      "adc %D0, %1\n\t"
      "clr __zero_reg__"
      : "=&r"(r), "=&r"(z)
      : "a"(a), "a"(b));
  return r;
}
/* a * b, unsigned 8 x 16 -> 24 (in a uint32_t). */
PA_INLINE uint32_t pa_mulu8x16(uint8_t a, uint16_t b) {
  uint32_t r;
  __asm__(
      "mul %1, %A2\n\t"
      "movw %A0, r0\n\t"
      "mul %1, %B2\n\t"
      "clr %C0\n\t"
      "clr %D0\n\t"
      "add %B0, r0\n\t"
      "adc %C0, r1\n\t"
      "clr __zero_reg__"
      : "=&r"(r)
      : "r"(a), "r"(b));
  return r;
}
/* a * b mod 2^16, 8 x 16 bits: two MULs (the high byte of the second is not needed). */
PA_INLINE uint16_t pa_mulu8x16_lo(uint8_t a, uint16_t b) {
  uint16_t r;
  __asm__(
      "mul %1, %A2\n\t"
      "movw %A0, r0\n\t"
      "mul %1, %B2\n\t"
      "add %B0, r0\n\t"
      "clr __zero_reg__"
      : "=&r"(r)
      : "r"(a), "r"(b));
  return r;
}
/* floor(x * m / 256) for x * m < 2^32 (x >> k as a multiply by 2^(8-k), no shift loop). */
PA_INLINE uint32_t pa_mulu32x8_shr8(uint32_t x, uint8_t m) {
  uint32_t r;
  __asm__(
      "mul %A1, %2\n\t"
      "mov %A0, r1\n\t"
      "mul %C1, %2\n\t"
      "mov %B0, r0\n\t"
      "mov %C0, r1\n\t"
      "mul %B1, %2\n\t"
      "add %A0, r0\n\t"
      "adc %B0, r1\n\t"
      "clr %D0\n\t"
      "adc %C0, %D0\n\t"
      "mul %D1, %2\n\t"
      "add %C0, r0\n\t"
      "clr __zero_reg__"
      : "=&r"(r)
      : "r"(x), "r"(m));
  return r;
}
/* p[0], p[1] from flash in one Z+ walk. */
PA_INLINE void pa_rom_pair(const int16_t* p, uint16_t* a, uint16_t* b) {
  uint16_t x, y;
  __asm__(
      "lpm %A0, Z+\n\t"
      "lpm %B0, Z+\n\t"
      "lpm %A1, Z+\n\t"
      "lpm %B1, Z"
      : "=&r"(x), "=&r"(y), "+z"(p));
  *a = x;
  *b = y;
}
#else
PA_INLINE uint32_t pa_mulu16(uint16_t a, uint16_t b) {
  return (uint32_t)a * (uint32_t)b;
}
PA_INLINE int32_t pa_muls16(int16_t a, int16_t b) {
  return (int32_t)a * (int32_t)b;
}
PA_INLINE uint32_t pa_mulu8x16(uint8_t a, uint16_t b) {
  return (uint32_t)a * (uint32_t)b;
}
PA_INLINE uint16_t pa_mulu8x16_lo(uint8_t a, uint16_t b) {
  return (uint16_t)((unsigned)a * b);
}
PA_INLINE uint32_t pa_mulu32x8_shr8(uint32_t x, uint8_t m) {
  return (uint32_t)(((uint64_t)x * m) >> 8);
}
PA_INLINE void pa_rom_pair(const int16_t* p, uint16_t* a, uint16_t* b) {
  *a = (uint16_t)PA_ROM_I16(p);
  *b = (uint16_t)PA_ROM_I16(p + 1);
}
#endif

#if defined(__AVR__)
/* floor(p / 2^k), k = 11, 12, 13: the top three bytes (a move), k - 8 single-bit steps of 24
 * bits, the sign into the top byte; 15-21 cycles where avr-gcc's 32-bit shifts take ~40. */
#define PA_ASR_STEP "asr %C0\n\tror %B0\n\tror %A0\n\t"
#define PA_ASR_FN(k, steps)                                          \
  PA_INLINE int32_t pa_asr##k(int32_t p) {                           \
    int32_t r;                                                       \
    __asm__("mov %A0, %B1\n\tmov %B0, %C1\n\tmov %C0, %D1\n\t" steps \
            "mov %D0, %C0\n\tlsl %D0\n\tsbc %D0, %D0"                \
            : "=&r"(r)                                               \
            : "r"(p));                                               \
    return r;                                                        \
  }
PA_ASR_FN(11, PA_ASR_STEP PA_ASR_STEP PA_ASR_STEP)
PA_ASR_FN(12, PA_ASR_STEP PA_ASR_STEP PA_ASR_STEP PA_ASR_STEP)
PA_ASR_FN(13, PA_ASR_STEP PA_ASR_STEP PA_ASR_STEP PA_ASR_STEP PA_ASR_STEP)
#define PA_ASR(p, k) pa_asr##k(p)
/* (int16_t)(p >> 15) for |p| < 2^30: one 32-bit left step, then the top half. */
PA_INLINE int16_t pa_hi15(int32_t p) {
  __asm__("lsl %B0\n\trol %C0\n\trol %D0" : "+r"(p));
  return (int16_t)((uint32_t)p >> 16);
}
#else
/* floor(p / 2^k) for constant 8 < k < 16, from the 16-bit halves of p. */
#define PA_ASR(p, k)                                                                      \
  ((int32_t)((uint32_t)(int32_t)(int16_t)(uint16_t)((uint32_t)(p) >> 16) << (16 - (k))) + \
   (int32_t)((uint16_t)(uint32_t)(p) >> (k)))
PA_INLINE int16_t pa_hi15(int32_t p) {
  return (int16_t)((uint16_t)((uint16_t)(p >> 16) << 1) | (uint16_t)((uint16_t)p >> 15));
}
#endif

/* Table value at idx + frac / 256, linearly interpolated. Both tables fall monotonically by
 * less than 256 per step (tested), so the step times the fraction is an 8 x 8 multiply. */
PA_INLINE uint16_t pa_interp(const int16_t* t, uint16_t idx, uint8_t frac) {
  uint16_t a, b;
  if (!frac) return (uint16_t)PA_ROM_I16(&t[idx]);
  pa_rom_pair(&t[idx], &a, &b);
  return (uint16_t)(a - (uint8_t)((uint16_t)((uint16_t)(uint8_t)(a - b) * frac + 128u) >> 8));
}

/* cos(2 pi phase / 2^32) in Q15 from hi = phase >> 16 and mid = (phase >> 8) & 0xFF: the top
 * 2 bits are the quadrant, the next 9 the table index in it, the next 8 the interpolation;
 * the rest does not matter. */
PA_INLINE int16_t pa_cos_hm(uint16_t hi, uint8_t mid) {
  uint8_t quad = (uint8_t)((uint8_t)(hi >> 8) >> 6);
  uint16_t idx = (uint16_t)((hi & 0x3FFFu) >> 5);
  uint8_t frac = (uint8_t)(((uint8_t)hi << 3) | (uint8_t)(mid >> 5));
  uint16_t v;
  if (quad & 1u) { /* cos(q pi/2 + t) for odd q mirrors t -> pi/2 - t */
    if (frac) {
      idx = (uint16_t)(511u - idx);
      frac = (uint8_t)(0u - frac);
    } else {
      idx = (uint16_t)(512u - idx);
    }
  }
  v = pa_interp(pa_cos_table, idx, frac);
  /* Quadrants 1 and 2 are negative. */
  return (quad == 1u || quad == 2u) ? (int16_t)(-(int16_t)v) : (int16_t)v;
}

/* cos(2 pi turns / 256): the phase has no bits below the quadrant's 6th, so no interpolation;
 * pa_cos_turns_table holds the quarter table's entries mirrored and signed (gen_tables.py). */
PA_INLINE int16_t pa_cos_turns(uint8_t turns) {
  return PA_ROM_I16(&pa_cos_turns_table[turns]);
}

/* exp(-x^2) in Q15 at x = (idx + frac / 256) / 128, idx < 512. */
PA_INLINE int16_t pa_gauss_at(uint16_t idx, uint8_t frac) {
  return (int16_t)pa_interp(pa_gauss_table, idx, frac);
}

int16_t pa_cos_q15(uint32_t phase) {
  return pa_cos_hm((uint16_t)(phase >> 16), (uint8_t)(phase >> 8));
}
int16_t pa_gauss_q15(uint32_t x) {
  uint16_t xh = (uint16_t)(x >> 16), xl = (uint16_t)x;
  if (xh >= 4u) return 0;
  return pa_gauss_at((uint16_t)((xh << 7) | (xl >> 9)), (uint8_t)(xl >> 1));
}

/* Q15 product, rounded. */
PA_INLINE int16_t pa_mul_q15(int16_t a, int16_t b) {
  return pa_hi15(pa_muls16(a, b) + (int32_t)0x4000);
}

/* a (units of 4 hu) * c (Q15) * w, w = 2^log2w in 1..4: result in hu, rounded. */
PA_INLINE int32_t pa_amp_cos(int16_t a, int16_t c, uint8_t log2w) {
  int32_t p = pa_muls16(a, c);
  switch (log2w) {
    case 0:
      return PA_ASR(p + (int32_t)0x1000, 13);
    case 1:
      return PA_ASR(p + (int32_t)0x0800, 12);
    default:
      return PA_ASR(p + (int32_t)0x0400, 11);
  }
}

/* The phase k * K mod 2^32 of a 16-bit index times a Q32 wave number, as pa_cos_hm's inputs. */
PA_INLINE int16_t pa_cos_of_product(uint16_t k, uint32_t kk) {
  uint32_t lo = pa_mulu16(k, (uint16_t)kk);
  uint16_t hi = (uint16_t)((uint16_t)(lo >> 16) + (uint16_t)(k * (uint16_t)(kk >> 16)));
  return pa_cos_hm(hi, (uint8_t)(lo >> 8));
}
/* The same for an 8-bit index. */
#if defined(__AVR__) && defined(__AVR_HAVE_MUL__)
PA_INLINE int16_t pa_cos_of_product8(uint8_t k, uint32_t kk) {
  /* bytes 1..3 of k * kk mod 2^32 in one pass: four MULs, no byte 0 kept */
  uint16_t hi;
  uint8_t mid, z;
  __asm__(
      "mul %3, %A4\n\t"
      "mov %1, r1\n\t"
      "mul %3, %C4\n\t"
      "movw %A0, r0\n\t"
      "mul %3, %B4\n\t"
      "clr %2\n\t"
      "add %1, r0\n\t"
      "adc %A0, r1\n\t"
      "adc %B0, %2\n\t"
      "mul %3, %D4\n\t"
      "add %B0, r0\n\t"
      "clr __zero_reg__"
      : "=&r"(hi), "=&r"(mid), "=&r"(z)
      : "r"(k), "r"(kk));
  return pa_cos_hm(hi, mid);
}
#else
PA_INLINE int16_t pa_cos_of_product8(uint8_t k, uint32_t kk) {
  uint32_t lo = pa_mulu8x16(k, (uint16_t)kk);
  uint16_t hi = (uint16_t)((uint16_t)(lo >> 16) + pa_mulu8x16_lo(k, (uint16_t)(kk >> 16)));
  return pa_cos_hm(hi, (uint8_t)(lo >> 8));
}
#endif

/* |a - b| of two 16-bit values whose difference is below 2^16 in size. */
PA_INLINE uint16_t pa_absdiff(int16_t a, int16_t b) {
  return a >= b ? (uint16_t)((uint16_t)a - (uint16_t)b) : (uint16_t)((uint16_t)b - (uint16_t)a);
}

/* --- the forms ----------------------------------------------------------------------------- */
/* The arithmetic of each form, on its fields narrowed to their width. */

PA_INLINE int32_t pa_eval_dct1d(const pa_geom* g, int16_t a, uint16_t k) {
  return pa_amp_cos(a, pa_cos_of_product(k, g->k_dct1d), k ? 1u : 0u);
}

PA_INLINE int32_t pa_eval_dct2d(const pa_geom* g, int16_t a, uint8_t u, uint8_t v) {
  int16_t cu = pa_cos_of_product8(u, g->k_dct_x);
  int16_t cv = pa_cos_of_product8(v, g->k_dct_y);
  return pa_amp_cos(a, pa_mul_q15(cu, cv), (uint8_t)((u ? 1u : 0u) + (v ? 1u : 0u)));
}

/* 2^(16 - e) for 1 <= e <= 15: hi16(ad) * mant / 256 below it can still give x < 4 (see
 * pa_gauss_period); for e = 0 every distance can. */
/* Not static: the AVR assembly of pa_gauss_period (term_gauss_avr.S) reads them too. */
extern const uint16_t pa_period_limit[16] PA_ROM;
extern const uint8_t pa_period_mul[16] PA_ROM;
const uint16_t pa_period_limit[16] PA_ROM = {
    0, 1u << 15, 1u << 14, 1u << 13, 4096, 2048, 1024, 512, 256, 128, 64, 32, 16, 8, 4, 2};
/* The multiplier that makes ad >> (13 - e) a multiply (see pa_gauss_period); 0: no multiply. */
const uint8_t pa_period_mul[16] PA_ROM = {8, 16, 32, 64, 128, 0, 2, 4, 8, 16, 32, 64, 128, 0, 0, 0};

#ifdef __AVR__
#define PA_ROM_U8(p) pgm_read_byte(p)
#else
#define PA_ROM_U8(p) (*(p))
#endif

/*
 * Gaussian of x = ad * M / 2^32 for a period-fraction distance ad (Q32) and the Gabor1D
 * envelope M = mant * 2^(e - 6), 256 <= mant < 512, 0 <= e <= 15. A first test on the top half
 * of ad drops far modules; the rest have ad < 2^(32-e), so ad' = floor(ad / 2^(13-e)) < 2^19
 * keeps x to 2^-16 and ad' * mant fits 32 bits, with x_Q16 = ad' * mant / 2^9.
 * ad' without a shift loop: e <= 4: (ad >> 8) * 2^(e+3) >> 8; e = 5: ad >> 8; 6 <= e <= 12:
 * ad * 2^(e-5) >> 8 (below 2^27: no overflow); e = 13: ad; e = 14, 15: ad << (e - 13).
 */
PA_INLINE int16_t pa_gauss_period(uint32_t ad, uint8_t m8, uint8_t e) {
  uint32_t adp, p;
  uint16_t adh = (uint16_t)(ad >> 16), idx;
  uint8_t mul;
  /* hi16(ad) * mant < 2^(24 - e), mant = 256 + m8; hi16(ad) <= 2^15 so the product is below
   * 2^24 (always true for e = 0) and its top 16 bits, adh + adh * m8 / 256, decide. */
  if (e != 0u && (uint16_t)(adh + (uint16_t)(pa_mulu8x16(m8, adh) >> 8)) >=
                     (uint16_t)PA_ROM_I16((const int16_t*)&pa_period_limit[e])) {
    return 0;
  }
  mul = PA_ROM_U8(&pa_period_mul[e]);
  if (e <= 4u) {
    adp = pa_mulu32x8_shr8(ad >> 8, mul);
  } else if (e == 5u) {
    adp = ad >> 8;
  } else if (e <= 12u) {
    adp = pa_mulu32x8_shr8(ad, mul);
  } else if (e == 13u) {
    adp = ad;
  } else {
    adp = ad << (uint8_t)(e - 13u);
  }
  /* adp * mant < 2^28; x_Q16 = that / 2^9: idx = p >> 18, frac = bits 17..10. Only
   * p >> 8 = adp + floor(adp * m8 / 256) (mant = 256 + m8, exact) is needed: < 2^20. */
  p = adp + pa_mulu32x8_shr8(adp, m8);
  idx = (uint16_t)((uint16_t)(p >> 8) >> 2);
  if (idx >= 512u) return 0;
  return pa_gauss_at(idx, (uint8_t)((uint16_t)p >> 2));
}

/* On the AVR the envelope is the assembly of term_gauss_avr.S (avr-gcc needed ten saved
 * registers for the C below; the assembly needs none and half the cycles). The C stays the
 * reference: it is what the host runs, what -DPA_GAUSS_PERIOD_C builds on the AVR, and what
 * the simavr test pa-gauss-check.elf (PA_GAUSS_CHECK) compares the assembly with. */
#if defined(__AVR__) && !defined(PA_GAUSS_PERIOD_C)
#define PA_GAUSS_ASM 1
#else
#define PA_GAUSS_ASM 0
#endif

#if !PA_GAUSS_ASM || defined(PA_GAUSS_CHECK)
/* The Gaussian of one image as a leaf of its own. */
PA_NOINLINE int16_t pa_gauss_period_c(uint32_t ad, uint8_t m8, uint8_t e) {
  return pa_gauss_period(ad, m8, e);
}

/* The widest envelopes (e = 0): both images (the other is at least half a period away, so
 * x >= M / 2 >= 4 and it is 0 unless e == 0). Out of line: the common case does not pay for
 * the registers it keeps across the first image. */
PA_NOINLINE int16_t pa_gabor1d_env_wide_c(uint32_t ad, uint8_t m8) {
  int16_t e1 = pa_gauss_period_c(ad, m8, 0);
  int16_t e2 = ad ? pa_gauss_period_c((uint32_t)0u - ad, m8, 0) : 0;
  int32_t e = (int32_t)e1 + e2;
  return (int16_t)(e > 32767 ? 32767 : e);
}

/* The periodic envelope of eq. 3 at this module, Q15 (w != 0). Out of line, apart from the
 * carrier; both of its cases end in a tail call. */
PA_NOINLINE int16_t pa_gabor1d_env_c(uint32_t p_frac, uint16_t pp, uint16_t w) {
  /* Distance to the atom as a fraction of the period in Q32: wrapping modulo 2^32 is the
   * periodic envelope of eq. 3. */
  uint32_t d = p_frac - ((uint32_t)pp << 16);
  uint32_t ad = (d & 0x80000000u) ? (uint32_t)0u - d : d; /* <= 2^31 */
  uint8_t m8 = (uint8_t)w;
  uint8_t ex = (uint8_t)(w >> 8);
  if (ex == 0u) return pa_gabor1d_env_wide_c(ad, m8);
  return pa_gauss_period_c(ad, m8, ex);
}
#endif

#if PA_GAUSS_ASM
/* term_gauss_avr.S: pa_gauss_period_avr = pa_gauss_period_c, pa_gabor1d_env_avr =
 * pa_gabor1d_env_c; the e = 0 case jumps back to pa_gabor1d_env_wide here. */
int16_t pa_gauss_period_avr(uint32_t ad, uint8_t m8, uint8_t e);
int16_t pa_gabor1d_env_avr(uint32_t p_frac, uint16_t pp, uint16_t w);
int16_t pa_gabor1d_env_wide(uint32_t ad, uint8_t m8);
int16_t pa_gabor1d_env_wide(uint32_t ad, uint8_t m8) {
  int16_t e1 = pa_gauss_period_avr(ad, m8, 0);
  int16_t e2 = ad ? pa_gauss_period_avr((uint32_t)0u - ad, m8, 0) : 0;
  int32_t e = (int32_t)e1 + e2;
  return (int16_t)(e > 32767 ? 32767 : e);
}
#define pa_gabor1d_env pa_gabor1d_env_avr
#else
#define pa_gabor1d_env pa_gabor1d_env_c
#endif

#if defined(PA_GAUSS_CHECK)
/* For pa-gauss-check.elf: the C reference, callable from outside. */
int16_t pa_check_period_c(uint32_t ad, uint8_t m8, uint8_t e);
int16_t pa_check_env_c(uint32_t p_frac, uint16_t pp, uint16_t w);
int16_t pa_check_period_c(uint32_t ad, uint8_t m8, uint8_t e) {
  return pa_gauss_period_c(ad, m8, e);
}
int16_t pa_check_env_c(uint32_t p_frac, uint16_t pp, uint16_t w) {
  return pa_gabor1d_env_c(p_frac, pp, w);
}
#endif

PA_INLINE int32_t pa_eval_gabor1d(const pa_geom* g, int16_t a, uint16_t pp, uint16_t k, uint16_t w,
                                  uint8_t phi) {
  int16_t env = 32767;
  uint16_t hi;
  if (w != 0u) {
    env = pa_gabor1d_env(g->p_frac, pp, w);
    if (env == 0) return 0;
  }
  /* phase = (n k mod 2^13) 2^19 + phi 2^24: its top half only. */
  hi = (uint16_t)((uint16_t)((uint16_t)(g->n * k) << 3) + (uint16_t)((uint16_t)phi << 8));
  return pa_amp_cos(a, pa_mul_q15(pa_cos_hm(hi, 0), env), 0);
}

/* Gaussian of a Gabor2D distance: x_Q16 = dist * mant * 2^sh with dist in half modules, i.e.
 * P = dist * (mant 2^(sh-1)) in Q17: table index P >> 8, fraction P & 255, 0 from x >= 4.
 * Out of line: twice per term. */
PA_INLINE int16_t pa_gauss_half(uint16_t dist, uint16_t mh) {
  /* dist < 512: one 8 x 16 product and the ninth bit as an add */
  uint32_t p = pa_mulu8x16((uint8_t)dist, mh);
  if (dist & 0x100u) p += (uint32_t)mh << 8;
  if ((uint16_t)(p >> 16) >= 2u) return 0;
  return pa_gauss_at((uint16_t)(p >> 8), (uint8_t)p);
}

PA_INLINE int32_t pa_eval_gabor2d(const pa_geom* g, int16_t a, uint8_t w, int8_t ky, uint16_t px,
                                  uint16_t py, uint8_t kx, uint8_t phi) {
  int16_t env = 32767;
  uint8_t turns;
  if (w != 0u) {
    /* mant * 2^(sh - 1), mant = 32 + (w & 31), sh = (w >> 5) + 4: below 2^16 (a table) */
    uint16_t mh = (uint16_t)PA_ROM_I16((const int16_t*)&pa_gabor2d_scale_table[w]);
    int16_t gx = pa_gauss_half(pa_absdiff((int16_t)g->x2, (int16_t)px), mh);
    int16_t gy;
    if (gx == 0) return 0;
    gy = pa_gauss_half(pa_absdiff((int16_t)g->y2, (int16_t)py), mh);
    if (gy == 0) return 0;
    env = pa_mul_q15(gx, gy);
  }
  /* The phase has 8 bits (1/256 turn) and only they matter: byte arithmetic modulo 256. */
  turns = (uint8_t)((uint8_t)(kx * g->x) + (uint8_t)((uint8_t)ky * g->y) + (uint8_t)(phi << 1));
  return pa_amp_cos(a, pa_mul_q15(pa_cos_turns(turns), env), 0);
}

/* Gaussian of x in Q20 (RBF: distance in 1/64 module times W); 0 for x >= 4. */
PA_INLINE int16_t pa_gauss_q20(uint32_t x) {
  uint16_t m = (uint16_t)(x >> 8); /* x < 2^22: index bits 21..13, fraction bits 12..5 */
  if ((uint8_t)(x >> 24) || m >= 0x4000u) return 0;
  return pa_gauss_at((uint16_t)(m >> 5), (uint8_t)((uint16_t)x >> 5));
}

PA_INLINE int32_t pa_eval_rbf(const pa_geom* g, int16_t a, uint16_t w, int16_t dx, int16_t dy) {
  int16_t env = 32767;
  if (w != 0u) {
    /* Distances in 1/64 module times W: x in Q20 (sigma = 16384 / W modules). */
    int16_t gx = pa_gauss_q20(pa_mulu16(pa_absdiff(g->x64, dx), w));
    int16_t gy;
    if (gx == 0) return 0;
    gy = pa_gauss_q20(pa_mulu16(pa_absdiff(g->y64, dy), w));
    if (gy == 0) return 0;
    env = pa_mul_q15(gx, gy);
  }
  return pa_amp_cos(a, env, 0);
}

PA_INLINE int32_t pa_eval_wave(const pa_geom* g, uint32_t k, int16_t a, int16_t b) {
  /* phase = n k mod 2^32, as its top half and the byte below */
  uint32_t lo = pa_mulu16(g->n, (uint16_t)k);
  uint16_t hi = (uint16_t)((uint16_t)(lo >> 16) + (uint16_t)(g->n * (uint16_t)(k >> 16)));
  uint8_t mid = (uint8_t)(lo >> 8);
  /* sin = cos a quarter turn earlier: the same table position, mirrored the other way, so
   * the index is worked out once (the same values as two pa_cos_hm calls). */
  uint8_t quad = (uint8_t)((uint8_t)(hi >> 8) >> 6);
  uint16_t idx = (uint16_t)((hi & 0x3FFFu) >> 5);
  uint8_t frac = (uint8_t)(((uint8_t)hi << 3) | (uint8_t)(mid >> 5));
  uint16_t direct = pa_interp(pa_cos_table, idx, frac);
  uint16_t mirror = frac ? pa_interp(pa_cos_table, (uint16_t)(511u - idx), (uint8_t)(0u - frac))
                         : (uint16_t)PA_ROM_I16(&pa_cos_table[512u - idx]);
  uint16_t cv = (quad & 1u) ? mirror : direct, sv = (quad & 1u) ? direct : mirror;
  int16_t c = (quad == 1u || quad == 2u) ? (int16_t)(-(int16_t)cv) : (int16_t)cv;
  int16_t s = (quad >= 2u) ? (int16_t)(-(int16_t)sv) : (int16_t)sv;
  /* |a s + b c| <= 2^31 - 2^16: one sum, one rounding, one shift. */
  int32_t p = pa_muls16(a, s) + pa_muls16(b, c);
  return PA_ASR(p + (int32_t)0x1000, 13);
}

/* Little-endian field bytes of a term frame. */
#define PA_U16(d, i) ((uint16_t)((d)[i] | ((uint16_t)(d)[(i) + 1] << 8)))

/* Little-endian field bytes of a term frame. */
#define PA_U16(d, i) ((uint16_t)((d)[i] | ((uint16_t)(d)[(i) + 1] << 8)))

/* One function per form, taking the frame's data bytes (bit positions from PA_FIELDS_T_* in
 * protocol.h; tests/firmware checks them against pa_decode): each saves only the registers
 * it uses, and pa_eval_data() reaches it by a tail jump. */
PA_NOINLINE int32_t pa_evd_dct1d(const pa_geom* g, const uint8_t* d) {
  if (d[4] | d[5] | d[6] | d[7]) return PA_EVAL_INVALID; /* reserved */
  return pa_eval_dct1d(g, (int16_t)PA_U16(d, 0), PA_U16(d, 2));
}
PA_NOINLINE int32_t pa_evd_dct2d(const pa_geom* g, const uint8_t* d) {
  if (d[4] | d[5] | d[6] | d[7]) return PA_EVAL_INVALID; /* reserved */
  return pa_eval_dct2d(g, (int16_t)PA_U16(d, 0), d[2], d[3]);
}
/* A 0:16 P 16:16 K 32:12 W 44:12 PHI 56:8 */
PA_NOINLINE int32_t pa_evd_gabor1d(const pa_geom* g, const uint8_t* d) {
  return pa_eval_gabor1d(g, (int16_t)PA_U16(d, 0), PA_U16(d, 2), (uint16_t)(PA_U16(d, 4) & 0x0FFFu),
                         (uint16_t)(PA_U16(d, 5) >> 4), d[7]);
}
/* A 0:16 W 16:8 KY 24:8 PX 32:9 PY 41:9 KX 50:7 PHI 57:7 */
PA_NOINLINE int32_t pa_evd_gabor2d(const pa_geom* g, const uint8_t* d) {
  return pa_eval_gabor2d(g, (int16_t)PA_U16(d, 0), d[2], (int8_t)d[3],
                         (uint16_t)(PA_U16(d, 4) & 0x01FFu),
                         (uint16_t)((PA_U16(d, 5) >> 1) & 0x01FFu),
                         (uint8_t)((PA_U16(d, 6) >> 2) & 0x7Fu), (uint8_t)(d[7] >> 1));
}
/* A 0:16 W 16:16 DX 32:16 DY 48:16 */
PA_NOINLINE int32_t pa_evd_rbf(const pa_geom* g, const uint8_t* d) {
  return pa_eval_rbf(g, (int16_t)PA_U16(d, 0), PA_U16(d, 2), (int16_t)PA_U16(d, 4),
                     (int16_t)PA_U16(d, 6));
}
/* K 0:32 A 32:16 B 48:16 */
PA_NOINLINE int32_t pa_evd_wave(const pa_geom* g, const uint8_t* d) {
  return pa_eval_wave(g, (uint32_t)PA_U16(d, 0) | ((uint32_t)PA_U16(d, 2) << 16),
                      (int16_t)PA_U16(d, 4), (int16_t)PA_U16(d, 6));
}

int32_t pa_eval_data(const pa_geom* g, uint8_t form, const uint8_t* d) {
  /* DCT2D and Gabor1D first: the planners' dct2d and mp plans are made of them. */
  if (form == 2u) return pa_evd_dct2d(g, d);
  if (form == 3u) return pa_evd_gabor1d(g, d);
  switch (form) {
    case 1u:
      return pa_evd_dct1d(g, d);
    case 4u:
      return pa_evd_gabor2d(g, d);
    case 5u:
      return pa_evd_rbf(g, d);
    case 6u:
      return pa_evd_wave(g, d);
    default:
      return PA_EVAL_INVALID;
  }
}

/* Forms 1..6 are the consecutive kinds T_DCT1D..T_WAVE (pa_eval_data's numbering). */
typedef char pa_assert_form_order[(PA_K_T_WAVE - PA_K_T_DCT1D == 5) ? 1 : -1];

/* A pa_msg term is evaluated as the frame that carries it: its fields packed into the data
 * bytes (each taken modulo its width, as pa_encode does for fields in range), so the host's
 * prediction and the module run the very same code. */
uint8_t pa_term_data(const pa_msg* t, uint8_t d[8]) {
  uint32_t v;
  const int32_t* f = t->f;
  uint8_t i;
  for (i = 0; i < 8u; ++i) d[i] = 0;
  switch (t->kind) {
    case PA_K_T_DCT1D:
    case PA_K_T_DCT2D:
    case PA_K_T_RBF:
      /* A 0:16, then 16-bit fields (DCT1D T; RBF W DX DY) or bytes (DCT2D U V) */
      d[0] = (uint8_t)f[0];
      d[1] = (uint8_t)((uint32_t)f[0] >> 8);
      if (t->kind == PA_K_T_DCT2D) {
        d[2] = (uint8_t)f[PA_T_DCT2D_U];
        d[3] = (uint8_t)f[PA_T_DCT2D_V];
      } else {
        for (i = 1; i < (t->kind == PA_K_T_RBF ? 4u : 2u); ++i) {
          d[2 * i] = (uint8_t)f[i];
          d[2 * i + 1] = (uint8_t)((uint32_t)f[i] >> 8);
        }
      }
      break;
    case PA_K_T_GABOR1D:
      d[0] = (uint8_t)f[PA_T_GABOR1D_A];
      d[1] = (uint8_t)((uint32_t)f[PA_T_GABOR1D_A] >> 8);
      d[2] = (uint8_t)f[PA_T_GABOR1D_P];
      d[3] = (uint8_t)((uint32_t)f[PA_T_GABOR1D_P] >> 8);
      v = ((uint32_t)f[PA_T_GABOR1D_K] & 0xFFFu) | (((uint32_t)f[PA_T_GABOR1D_W] & 0xFFFu) << 12);
      d[4] = (uint8_t)v;
      d[5] = (uint8_t)(v >> 8);
      d[6] = (uint8_t)(v >> 16);
      d[7] = (uint8_t)f[PA_T_GABOR1D_PHI];
      break;
    case PA_K_T_GABOR2D:
      d[0] = (uint8_t)f[PA_T_GABOR2D_A];
      d[1] = (uint8_t)((uint32_t)f[PA_T_GABOR2D_A] >> 8);
      d[2] = (uint8_t)f[PA_T_GABOR2D_W];
      d[3] = (uint8_t)f[PA_T_GABOR2D_KY];
      v = ((uint32_t)f[PA_T_GABOR2D_PX] & 0x1FFu) | (((uint32_t)f[PA_T_GABOR2D_PY] & 0x1FFu) << 9) |
          (((uint32_t)f[PA_T_GABOR2D_KX] & 0x7Fu) << 18) |
          (((uint32_t)f[PA_T_GABOR2D_PHI] & 0x7Fu) << 25);
      d[4] = (uint8_t)v;
      d[5] = (uint8_t)(v >> 8);
      d[6] = (uint8_t)(v >> 16);
      d[7] = (uint8_t)(v >> 24);
      break;
    case PA_K_T_WAVE:
      for (i = 0; i < 4u; ++i) d[i] = (uint8_t)((uint32_t)f[PA_T_WAVE_K] >> (8u * i));
      d[4] = (uint8_t)f[PA_T_WAVE_A];
      d[5] = (uint8_t)((uint32_t)f[PA_T_WAVE_A] >> 8);
      d[6] = (uint8_t)f[PA_T_WAVE_B];
      d[7] = (uint8_t)((uint32_t)f[PA_T_WAVE_B] >> 8);
      break;
    default:
      return 0;
  }
  return (uint8_t)(t->kind - PA_K_T_DCT1D + 1u);
}

int32_t pa_eval(const pa_geom* g, const pa_msg* t) {
  uint8_t d[8];
  const uint8_t form = pa_term_data(t, d);
  return form ? pa_eval_data(g, form, d) : 0;
}

#ifndef __AVR__
/* pa_eval_gabor2d over a rectangle, its two envelope factors and two phase bytes once per
 * column and per row: the same primitives in the same order per module (the byte sum of the
 * phase is modulo 256 whatever the grouping). Columns and rows beyond 256 cannot occur: the
 * caller's geometry is a valid array's. */
void pa_eval_gabor2d_rect(const uint8_t* d, const pa_geom* geom, uint16_t x0, uint16_t y0,
                          uint16_t w, uint16_t h, int32_t* out) {
  const int16_t a = (int16_t)PA_U16(d, 0);
  const uint8_t ew = d[2], ky = d[3], kx = (uint8_t)((PA_U16(d, 6) >> 2) & 0x7Fu);
  const uint16_t px = (uint16_t)(PA_U16(d, 4) & 0x01FFu);
  const uint16_t py = (uint16_t)((PA_U16(d, 5) >> 1) & 0x01FFu);
  const uint8_t phi2 = (uint8_t)((uint8_t)(d[7] >> 1) << 1);
  const uint16_t cols = geom[0].cols;
  const uint16_t mh = ew ? (uint16_t)PA_ROM_I16((const int16_t*)&pa_gabor2d_scale_table[ew]) : 0u;
  int16_t gx[256], gy;
  uint8_t tx[256], ty;
  uint16_t i, j;
  for (i = 0; i < w; ++i) {
    const pa_geom* g = &geom[(uint32_t)y0 * cols + x0 + i];
    gx[i] = ew ? pa_gauss_half(pa_absdiff((int16_t)g->x2, (int16_t)px), mh) : (int16_t)32767;
    tx[i] = (uint8_t)(kx * g->x);
  }
  for (j = 0; j < h; ++j) {
    const pa_geom* g = &geom[(uint32_t)(y0 + j) * cols + x0];
    int32_t* o = out + (uint32_t)j * w;
    gy = ew ? pa_gauss_half(pa_absdiff((int16_t)g->y2, (int16_t)py), mh) : (int16_t)32767;
    ty = (uint8_t)((uint8_t)(ky * g->y) + phi2);
    for (i = 0; i < w; ++i) {
      int16_t env = 32767;
      if (ew) {
        if (gx[i] == 0 || gy == 0) {
          o[i] = 0;
          continue;
        }
        env = pa_mul_q15(gx[i], gy);
      }
      o[i] = pa_amp_cos(a, pa_mul_q15(pa_cos_turns((uint8_t)(tx[i] + ty)), env), 0);
    }
  }
}

/* Every term but the wave ends in pa_amp_cos(a, c, w) = floor((a c 2^w + 2^12) / 2^13), and
 * its value at a = 2^13 is r = c 2^w exactly, so the scaling needs neither c nor w (64 bits:
 * |a c 2^w| reaches 2^32; floor division spelled out, as >> of a negative value is not C99's). */
int32_t pa_amp_scale(int16_t a, int32_t r) {
  const int64_t v = (int64_t)a * r + 4096;
  return (int32_t)(v >= 0 ? v / 8192 : -((-v + 8191) / 8192));
}
#endif
