/* The term evaluation as it was before the AVR fast path (commit 64f71cb): the bit-exact
 * reference the optimized firmware/src/term_eval.c is tested against (test_term_fast.cpp). */
/* Kept verbatim apart from the names, so "same result" means the same as the code that
 * generated the golden vectors and the documented error bounds. */
#include "term_eval_ref.h" /* pa_ref_eval, pa_ref_cos_q15, pa_ref_gauss_q15 */
#include "term_tables.h"   /* pa_cos_table, pa_gauss_table, PA_ROM_I16 */

/*
 * AVR cost notes (16 MHz ATmega328P, avr-gcc): there is an 8x8 hardware multiplier but no barrel
 * shifter, and avr-gcc shifts a 32-bit value one bit per loop iteration (a plain `p >> 13` is
 * ~100 cycles). So wide shifts are split into a free 16-bit half move plus a short 16-bit shift,
 * and both tables are monotonic over their range: every interpolation step is an unsigned
 * difference below 2^8 times an 8-bit fraction, i.e. 16-bit arithmetic.
 */

/* The primitives are inlined into each form's case: calls and register saves would otherwise
 * cost as much as the arithmetic. */
#if defined(__GNUC__)
#define PA_INLINE static inline __attribute__((always_inline))
#define PA_NOINLINE static __attribute__((noinline))
#else
#define PA_INLINE static inline
#define PA_NOINLINE static
#endif

/* Widening 16x16 products: written so avr-gcc picks its 16x16->32 helpers, not __mulsi3. */
/* Out of line on purpose: inlined, avr-gcc loses that both operands are 16-bit and calls
 * __mulsi3 (32x32, about twice the cycles of its 16x16 helper). */
PA_NOINLINE uint32_t pa_mulu16(uint16_t a, uint16_t b) {
  return (uint32_t)a * (uint32_t)b;
}
PA_INLINE int32_t pa_muls16(int16_t a, int16_t b) {
  return (int32_t)a * (int32_t)b;
}

/* floor(p / 2^k) for constant 8 < k < 16, from the 16-bit halves of p. */
#define PA_ASR(p, k)                                                                      \
  ((int32_t)((uint32_t)(int32_t)(int16_t)(uint16_t)((uint32_t)(p) >> 16) << (16 - (k))) + \
   (int32_t)((uint16_t)(uint32_t)(p) >> (k)))

PA_INLINE int16_t pa_cos_inl(uint32_t phase) {
  /* Top 2 bits: quadrant; next 9: table index in the quadrant; next 8: interpolation. */
  uint16_t hi = (uint16_t)(phase >> 16);
  uint8_t quad = (uint8_t)(hi >> 14);
  uint16_t idx = (uint16_t)((hi & 0x3FFFu) >> 5);
  uint8_t frac = (uint8_t)(((uint8_t)hi << 3) | ((uint8_t)(phase >> 8) >> 5));
  uint16_t a, v;
  if (quad & 1u) { /* cos(q pi/2 + t) for odd q mirrors t -> pi/2 - t */
    if (frac) {
      idx = (uint16_t)(511u - idx);
      frac = (uint8_t)(0u - frac);
    } else {
      idx = (uint16_t)(512u - idx);
    }
  }
  a = (uint16_t)PA_ROM_I16(&pa_cos_table[idx]);
  v = a;
  if (frac) {
    uint16_t diff = (uint16_t)(a - (uint16_t)PA_ROM_I16(&pa_cos_table[idx + 1u])); /* <= 101 */
    v = (uint16_t)(a - (uint16_t)((uint16_t)(diff * frac + 128u) >> 8));
  }
  /* Quadrants 1 and 2 are negative. */
  return (quad == 1u || quad == 2u) ? (int16_t)(-(int16_t)v) : (int16_t)v;
}

/* exp(-x^2) in Q15 at x = (idx + frac / 256) / 128, idx < 512. */
PA_INLINE int16_t pa_gauss_at(uint16_t idx, uint8_t frac) {
  uint16_t a = (uint16_t)PA_ROM_I16(&pa_gauss_table[idx]);
  uint16_t diff;
  if (!frac) return (int16_t)a;
  diff = (uint16_t)(a - (uint16_t)PA_ROM_I16(&pa_gauss_table[idx + 1u])); /* <= 221 */
  return (int16_t)(a - (uint16_t)((uint16_t)(diff * frac + 128u) >> 8));
}

PA_INLINE int16_t pa_gauss_inl(uint32_t x) {
  uint16_t xh = (uint16_t)(x >> 16), xl = (uint16_t)x;
  if (xh >= 4u) return 0;
  return pa_gauss_at((uint16_t)((xh << 7) | (xl >> 9)), (uint8_t)(xl >> 1));
}

int16_t pa_ref_cos_q15(uint32_t phase) {
  return pa_cos_inl(phase);
}
int16_t pa_ref_gauss_q15(uint32_t x) {
  return pa_gauss_inl(x);
}

/* Q15 product, rounded. */
PA_INLINE int16_t pa_mul_q15(int16_t a, int16_t b) {
  int32_t p = pa_muls16(a, b) + (int32_t)0x4000;
  return (int16_t)((uint16_t)((uint16_t)(p >> 16) << 1) | (uint16_t)((uint16_t)p >> 15));
}

/* Gaussian of x_Q16 = v << sh, v = distance x mantissa (< 2^16), 4 <= sh <= 11 (Gabor2D). */
PA_INLINE int16_t pa_gauss_shl(uint16_t v, uint8_t sh) {
  if (v >= (uint16_t)(0x4000u >> (sh - 4u))) return 0; /* v << sh >= 4.0 in Q16 */
  if (sh >= 9u) return pa_gauss_at((uint16_t)(v << (sh - 9u)), 0);
  return pa_gauss_at((uint16_t)(v >> (9u - sh)), (uint8_t)(v << (sh - 1u)));
}

/* 2^(24 - e): below it, hi16(ad) * mant can still give x < 4 (see pa_gauss_period). */
static const uint32_t pa_period_limit[16] PA_ROM = {
    1ul << 24, 1ul << 23, 1ul << 22, 1ul << 21, 1ul << 20, 1ul << 19, 1ul << 18, 1ul << 17,
    1ul << 16, 1ul << 15, 1ul << 14, 1ul << 13, 1ul << 12, 1ul << 11, 1ul << 10, 1ul << 9};

/* Gaussian of x = ad * M / 2^32 for a period-fraction distance ad (Q32) and the Gabor1D
 * envelope M = mant * 2^(e - 6), 256 <= mant < 512, 0 <= e <= 15. A first test on the top half
 * of ad drops far modules; the rest have ad < 2^(32-e), so ad' = ad * 2^(e-13) < 2^19 keeps
 * x to 2^-16 and ad' * mant fits 32 bits, with x_Q16 = ad' * mant / 2^9. */

PA_INLINE int16_t pa_gauss_period(uint32_t ad, uint16_t mant, uint8_t e) {
  uint32_t p;
  uint16_t idx;
  if (pa_mulu16((uint16_t)(ad >> 16), mant) >= PA_ROM_U32(&pa_period_limit[e])) return 0;
  if (e <= 13u) {
    uint8_t r = (uint8_t)(13u - e);
    if (r >= 8u) {
      ad >>= 8;
      r = (uint8_t)(r - 8u);
    }
    while (r--) ad >>= 1;
  } else {
    ad <<= (uint8_t)(e - 13u);
  }
  /* the top half of ad' is below 8: that product fits 16 bits */
  p = ((uint32_t)(uint16_t)((uint16_t)(ad >> 16) * mant) << 16) + pa_mulu16((uint16_t)ad, mant);
  idx = (uint16_t)((uint16_t)(p >> 16) >> 2);
  if (idx >= 512u) return 0;
  return pa_gauss_at(idx, (uint8_t)((uint16_t)(p >> 8) >> 2));
}

/* Gaussian of x in Q20 (RBF: distance in 1/64 module times W). */
PA_INLINE int16_t pa_gauss_q20(uint32_t x) {
  uint16_t xh = (uint16_t)(x >> 16), xl = (uint16_t)x;
  if (xh >= 64u) return 0;
  return pa_gauss_at((uint16_t)((xh << 3) | (xl >> 13)), (uint8_t)(xl >> 5));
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

/* a (units of 4 hu) * c (Q15) * g (Q15) * w: result in hu. */
PA_INLINE int32_t pa_amp_cos_env(int16_t a, int16_t c, int16_t g, uint8_t log2w) {
  return pa_amp_cos(a, pa_mul_q15(c, g), log2w);
}

/* |v| for |v| < 2^16. */
PA_INLINE uint16_t pa_absu16(int32_t v) {
  return (uint16_t)(v < 0 ? -v : v);
}

/* One function per form, so each saves only the registers it uses; fields are narrowed to
 * their real width before any multiply (an int32 x int32 product is a library call). */

PA_NOINLINE int32_t pa_eval_dct1d(const pa_geom* g, int16_t a, uint16_t k) {
  return pa_amp_cos(a, pa_cos_inl((uint32_t)k * g->k_dct1d), k ? 1u : 0u);
}

PA_NOINLINE int32_t pa_eval_dct2d(const pa_geom* g, int16_t a, uint8_t u, uint8_t v) {
  int16_t cu = pa_cos_inl((uint32_t)(uint16_t)u * g->k_dct_x);
  int16_t cv = pa_cos_inl((uint32_t)(uint16_t)v * g->k_dct_y);
  return pa_amp_cos_env(a, cu, cv, (uint8_t)((u ? 1u : 0u) + (v ? 1u : 0u)));
}

PA_NOINLINE int32_t pa_eval_gabor1d(const pa_geom* g, const pa_msg* t) {
  uint16_t w = (uint16_t)t->f[PA_T_GABOR1D_W];
  int16_t env = 32767;
  uint32_t phase;
  if (w != 0u) {
    /* Distance to the atom as a fraction of the period in Q32: wrapping modulo 2^32 is the
     * periodic envelope of eq. 3. */
    uint32_t d = g->p_frac - ((uint32_t)(uint16_t)t->f[PA_T_GABOR1D_P] << 16);
    uint32_t ad = (d & 0x80000000u) ? (uint32_t)0u - d : d; /* <= 2^31 */
    uint16_t mant = (uint16_t)(256u + (w & 0xFFu));
    uint8_t ex = (uint8_t)(w >> 8);
    int16_t e1 = pa_gauss_period(ad, mant, ex);
    /* The other image is at least half a period away: x >= M / 2 >= 4 unless ex == 0. */
    int16_t e2 = (ad && ex == 0u) ? pa_gauss_period((uint32_t)0u - ad, mant, 0) : 0;
    int32_t e = (int32_t)e1 + e2;
    if (e == 0) return 0;
    env = (int16_t)(e > 32767 ? 32767 : e);
  }
  phase = (pa_mulu16(g->n, (uint16_t)t->f[PA_T_GABOR1D_K]) << 19) +
          ((uint32_t)(uint8_t)t->f[PA_T_GABOR1D_PHI] << 24);
  return pa_amp_cos_env((int16_t)t->f[PA_T_GABOR1D_A], pa_cos_inl(phase), env, 0);
}

PA_NOINLINE int32_t pa_eval_gabor2d(const pa_geom* g, const pa_msg* t) {
  uint8_t w = (uint8_t)t->f[PA_T_GABOR2D_W];
  int16_t env = 32767;
  uint8_t turns;
  if (w != 0u) {
    uint8_t mant = (uint8_t)(32u + (w & 31u));
    uint8_t sh = (uint8_t)((w >> 5) + 4u);
    /* Distances in half modules (<= 1022) times the mantissa (< 64): below 2^16. */
    uint16_t dx =
        (uint16_t)(pa_absu16(2 * (int16_t)g->x - (int16_t)t->f[PA_T_GABOR2D_PX]) * (uint16_t)mant);
    uint16_t dy =
        (uint16_t)(pa_absu16(2 * (int16_t)g->y - (int16_t)t->f[PA_T_GABOR2D_PY]) * (uint16_t)mant);
    int16_t gx = pa_gauss_shl(dx, sh);
    int16_t gy;
    if (gx == 0) return 0;
    gy = pa_gauss_shl(dy, sh);
    if (gy == 0) return 0;
    env = pa_mul_q15(gx, gy);
  }
  /* The phase has 8 bits (1/256 turn) and only they matter: byte arithmetic modulo 256. */
  turns = (uint8_t)((uint8_t)((uint8_t)t->f[PA_T_GABOR2D_KX] * g->x) +
                    (uint8_t)((uint8_t)(int8_t)t->f[PA_T_GABOR2D_KY] * g->y) +
                    (uint8_t)((uint8_t)t->f[PA_T_GABOR2D_PHI] << 1));
  return pa_amp_cos_env((int16_t)t->f[PA_T_GABOR2D_A], pa_cos_inl((uint32_t)turns << 24), env, 0);
}

PA_NOINLINE int32_t pa_eval_rbf(const pa_geom* g, const pa_msg* t) {
  uint16_t w = (uint16_t)t->f[PA_T_RBF_W];
  int16_t env = 32767;
  if (w != 0u) {
    /* Distances in 1/64 module times W: x in Q20 (sigma = 16384 / W modules). */
    uint32_t dx = pa_mulu16(pa_absu16(64 * (int32_t)g->x - t->f[PA_T_RBF_DX]), w);
    uint32_t dy = pa_mulu16(pa_absu16(64 * (int32_t)g->y - t->f[PA_T_RBF_DY]), w);
    int16_t gx = pa_gauss_q20(dx);
    int16_t gy;
    if (gx == 0) return 0;
    gy = pa_gauss_q20(dy);
    if (gy == 0) return 0;
    env = pa_mul_q15(gx, gy);
  }
  return pa_amp_cos((int16_t)t->f[PA_T_RBF_A], env, 0);
}

PA_NOINLINE int32_t pa_eval_wave(const pa_geom* g, const pa_msg* t) {
  uint32_t phase = (uint32_t)g->n * (uint32_t)t->f[PA_T_WAVE_K];
  int16_t s = pa_cos_inl(phase - 0x40000000u); /* sin = cos shifted by a quarter turn */
  int16_t c = pa_cos_inl(phase);
  /* |a s + b c| <= 2^31 - 2^16: one sum, one rounding, one shift. */
  int32_t p = pa_muls16((int16_t)t->f[PA_T_WAVE_A], s) + pa_muls16((int16_t)t->f[PA_T_WAVE_B], c);
  return PA_ASR(p + (int32_t)0x1000, 13);
}

int32_t pa_ref_eval(const pa_geom* g, const pa_msg* t) {
  switch (t->kind) {
    case PA_K_T_DCT1D:
      return pa_eval_dct1d(g, (int16_t)t->f[PA_T_DCT1D_A], (uint16_t)t->f[PA_T_DCT1D_T]);
    case PA_K_T_DCT2D:
      return pa_eval_dct2d(g, (int16_t)t->f[PA_T_DCT2D_A], (uint8_t)t->f[PA_T_DCT2D_U],
                           (uint8_t)t->f[PA_T_DCT2D_V]);
    case PA_K_T_GABOR1D:
      return pa_eval_gabor1d(g, t);
    case PA_K_T_GABOR2D:
      return pa_eval_gabor2d(g, t);
    case PA_K_T_RBF:
      return pa_eval_rbf(g, t);
    case PA_K_T_WAVE:
      return pa_eval_wave(g, t);
    default:
      return 0;
  }
}
