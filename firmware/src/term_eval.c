/* Fixed-point evaluation of every broadcast term form at one module (shared host/AVR code). */
#include "pinarray/term_eval.h" /* pa_geom, pa_eval, pa_cos_q15, pa_gauss_q15 */
#include "term_tables.h"         /* pa_cos_table, pa_gauss_table, PA_ROM_I16 */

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
  return 0;
}

int16_t pa_cos_q15(uint32_t phase) {
  uint16_t idx = (uint16_t)(phase >> (32 - PA_COS_BITS));
  uint16_t frac = (uint16_t)(phase >> (16 - PA_COS_BITS)); /* next 16 bits */
  int16_t a = PA_ROM_I16(&pa_cos_table[idx]);
  int16_t b = PA_ROM_I16(&pa_cos_table[idx + 1u]);
  return (int16_t)(a + (int16_t)((((int32_t)(b - a)) * (int32_t)frac + (int32_t)0x8000) >> 16));
}

int16_t pa_gauss_q15(uint32_t x) {
  uint16_t idx;
  uint16_t frac;
  int16_t a, b;
  if (x >= ((uint32_t)4u << 16)) return 0;
  idx = (uint16_t)(x >> (18 - PA_GAUSS_BITS));
  frac = (uint16_t)(x & ((1u << (18 - PA_GAUSS_BITS)) - 1u));
  a = PA_ROM_I16(&pa_gauss_table[idx]);
  b = PA_ROM_I16(&pa_gauss_table[idx + 1u]);
  return (int16_t)(a + (int16_t)((((int32_t)(b - a)) * (int32_t)frac +
                                  ((int32_t)1 << (17 - PA_GAUSS_BITS))) >>
                                 (18 - PA_GAUSS_BITS)));
}

/* Gaussian of dist * M where M = mant << sh (sh >= 0) or mant >> -sh, without overflow:
 * anything at or beyond x = 4.0 is 0. dist < 2^16, mant < 2^9 for the callers. */
static int16_t pa_gauss_scaled(uint32_t dist, uint16_t mant, int8_t sh) {
  uint32_t p = dist * (uint32_t)mant;
  if (sh >= 0) {
    if (p >= (((uint32_t)1u << 18) >> sh)) return 0;
    return pa_gauss_q15(p << sh);
  }
  return pa_gauss_q15(p >> (uint8_t)(-sh));
}

/* Gaussian of a period-fraction distance ad (Q32) times M = mant * 2^(sh + 13 - 6):
 * p = ad * mant / 2^9 keeps 7 fractional bits of x_Q16; then x_Q16 = p * 2^sh. */
static int16_t pa_gauss_period(uint32_t ad, uint16_t mant, int8_t sh) {
  uint32_t hi = ad >> 16, lo = ad & 0xFFFFu;
  uint32_t p;
  if (hi * mant >= ((uint32_t)1u << 24)) return 0;   /* x >= 2^(24+7-16+sh) >= 4 for sh >= -13 */
  p = ((hi * mant) << 7) + ((lo * mant) >> 9);
  if (sh >= 0) {
    if (p >= (((uint32_t)1u << 18) >> sh)) return 0;
    return pa_gauss_q15(p << sh);
  }
  return pa_gauss_q15(p >> (uint8_t)(-sh));
}

/* a (units of 4 hu) * c (Q15) * w, w a power of two 1..4 given as log2: result in hu, rounded. */
static int32_t pa_amp_cos(int16_t a, int16_t c, uint8_t log2w) {
  uint8_t sh = (uint8_t)(13u - log2w);
  return (((int32_t)a * c) + ((int32_t)1 << (sh - 1u))) >> sh;
}

/* a (units of 4 hu) * c (Q15) * g (Q15): result in hu. r keeps one extra bit (Q1 of a). */
static int32_t pa_amp_cos_env(int16_t a, int16_t c, int16_t g, uint8_t log2w) {
  int32_t r = (((int32_t)a * c) + (int32_t)0x2000) >> 14; /* |r| <= 2^16 */
  uint8_t sh = (uint8_t)(14u - log2w);
  return ((r * g) + ((int32_t)1 << (sh - 1u))) >> sh;
}

/* |v| for |v| < 2^16. */
static uint16_t pa_absu16(int32_t v) { return (uint16_t)(v < 0 ? -v : v); }

int32_t pa_eval(const pa_geom* g, const pa_msg* t) {
  switch (t->kind) {
    case PA_K_T_DCT1D: {
      uint16_t k = (uint16_t)t->f[PA_T_DCT1D_T];
      int16_t c = pa_cos_q15((uint32_t)k * g->k_dct1d);
      return pa_amp_cos((int16_t)t->f[PA_T_DCT1D_A], c, k ? 1u : 0u);
    }
    case PA_K_T_DCT2D: {
      uint8_t u = (uint8_t)t->f[PA_T_DCT2D_U];
      uint8_t v = (uint8_t)t->f[PA_T_DCT2D_V];
      int16_t cu = pa_cos_q15((uint32_t)u * g->k_dct_x);
      int16_t cv = pa_cos_q15((uint32_t)v * g->k_dct_y);
      return pa_amp_cos_env((int16_t)t->f[PA_T_DCT2D_A], cu, cv,
                            (uint8_t)((u ? 1u : 0u) + (v ? 1u : 0u)));
    }
    case PA_K_T_GABOR1D: {
      uint16_t w = (uint16_t)t->f[PA_T_GABOR1D_W];
      int16_t env = 32767;
      uint32_t phase;
      if (w != 0u) {
        /* Distance to the atom as a fraction of the period in Q32: wrapping modulo 2^32 is the
         * periodic envelope of eq. 3. x = dist * M with M = mant * 2^(e-6); in Q16 that is
         * |d| * mant * 2^(e-22), computed from the 16-bit halves of |d| to stay in 32 bits
         * while keeping 7 fractional bits until the final shift. */
        uint32_t d = g->p_frac - ((uint32_t)t->f[PA_T_GABOR1D_P] << 16);
        uint32_t ad = (d & 0x80000000u) ? (uint32_t)0u - d : d; /* <= 2^31 */
        uint16_t mant = (uint16_t)(256u + (w & 0xFFu));
        int8_t sh = (int8_t)((int8_t)(w >> 8) - 13);
        int32_t e = (int32_t)pa_gauss_period(ad, mant, sh);
        if (ad != 0u) e += pa_gauss_period((uint32_t)0u - ad, mant, sh); /* nearest other image */
        if (e == 0) return 0;
        env = (int16_t)(e > 32767 ? 32767 : e);
      }
      phase = (((uint32_t)g->n * (uint32_t)t->f[PA_T_GABOR1D_K]) << 19) +
              ((uint32_t)t->f[PA_T_GABOR1D_PHI] << 24);
      return pa_amp_cos_env((int16_t)t->f[PA_T_GABOR1D_A], pa_cos_q15(phase), env, 0);
    }
    case PA_K_T_GABOR2D: {
      uint8_t w = (uint8_t)t->f[PA_T_GABOR2D_W];
      int16_t env = 32767;
      uint32_t phase;
      if (w != 0u) {
        uint16_t mant = (uint16_t)(32u + (w & 31u));
        int8_t sh = (int8_t)((w >> 5) + 4);
        uint32_t dx = (uint32_t)pa_absu16(2 * (int32_t)g->x - t->f[PA_T_GABOR2D_PX]);
        uint32_t dy = (uint32_t)pa_absu16(2 * (int32_t)g->y - t->f[PA_T_GABOR2D_PY]);
        int16_t gx = pa_gauss_scaled(dx, mant, sh);
        int16_t gy;
        if (gx == 0) return 0;
        gy = pa_gauss_scaled(dy, mant, sh);
        if (gy == 0) return 0;
        env = (int16_t)((((int32_t)gx * gy) + (int32_t)0x4000) >> 15);
      }
      phase = ((uint32_t)(t->f[PA_T_GABOR2D_KX] * (int32_t)g->x +
                          t->f[PA_T_GABOR2D_KY] * (int32_t)g->y)
               << 24) +
              ((uint32_t)t->f[PA_T_GABOR2D_PHI] << 25);
      return pa_amp_cos_env((int16_t)t->f[PA_T_GABOR2D_A], pa_cos_q15(phase), env, 0);
    }
    case PA_K_T_RBF: {
      uint16_t w = (uint16_t)t->f[PA_T_RBF_W];
      int16_t env = 32767;
      if (w != 0u) {
        /* Distances in 1/64 module; x = |d| * w / 2^20 modules-over-sigma, in Q16. */
        uint32_t dx = (uint32_t)pa_absu16(64 * (int32_t)g->x - t->f[PA_T_RBF_DX]);
        uint32_t dy = (uint32_t)pa_absu16(64 * (int32_t)g->y - t->f[PA_T_RBF_DY]);
        int16_t gx = pa_gauss_q15((dx * w) >> 4);
        int16_t gy;
        if (gx == 0) return 0;
        gy = pa_gauss_q15((dy * w) >> 4);
        if (gy == 0) return 0;
        env = (int16_t)((((int32_t)gx * gy) + (int32_t)0x4000) >> 15);
      }
      return pa_amp_cos((int16_t)t->f[PA_T_RBF_A], env, 0);
    }
    case PA_K_T_WAVE: {
      uint32_t phase = (uint32_t)g->n * (uint32_t)t->f[PA_T_WAVE_K];
      int16_t s = pa_cos_q15(phase - 0x40000000u); /* sin = cos shifted by a quarter turn */
      int16_t c = pa_cos_q15(phase);
      return pa_amp_cos((int16_t)t->f[PA_T_WAVE_A], s, 0) +
             pa_amp_cos((int16_t)t->f[PA_T_WAVE_B], c, 0);
    }
    default:
      return 0;
  }
}
