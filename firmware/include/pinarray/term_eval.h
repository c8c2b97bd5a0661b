/* The module's term evaluation: one decoded term -> this module's contribution, in fixed point. */
/*
 * The same C99 code runs on the AVR (once per received term frame), in the daemon's simulated
 * modules, in the simulator and in the planners' prediction of the displayed shape, so a
 * planner's prediction is bit for bit what the modules show. Integer arithmetic only, every
 * intermediate explicitly 32-bit (int is 16-bit on the AVR), tables in flash on the AVR.
 *
 * Result unit: hu (2^-16 stroke). Documented error bounds against a float64 evaluation of the
 * paper's equations with the decoded parameters are in docs/protocol.md and tested in
 * tests/protocol/test_term_eval.cpp.
 */
#ifndef PINARRAY_TERM_EVAL_H
#define PINARRAY_TERM_EVAL_H

#include <stdint.h>            /* int32_t, uint32_t, INT32_MIN */
#include "pinarray/protocol.h" /* pa_msg, PA_K_T_* */

#ifdef __cplusplus
extern "C" {
#endif

/* What a module knows about its place in the array; computed once from CFG_GEOMETRY. */
typedef struct pa_geom {
  uint8_t x, y;        /* column, row */
  uint16_t cols, rows; /* 1..256 each */
  uint16_t n;          /* raster index y * cols + x */
  uint32_t n_total;    /* N = rows * cols, 1..65536 */
  uint32_t k_dct1d;    /* (2n+1) / (4N) turns, Q32: phase of DCT1D term t is t * k_dct1d */
  uint32_t k_dct_x;    /* (2x+1) / (4 cols) turns, Q32 */
  uint32_t k_dct_y;    /* (2y+1) / (4 rows) turns, Q32 */
  uint32_t p_frac;     /* n / N of the period, Q32: this module's Gabor1D position */
  uint16_t x2, y2;     /* 2x, 2y: the coordinates in Gabor2D centre units (half modules) */
  int16_t x64, y64;    /* 64x, 64y: the coordinates in RBF centre units (1/64 module) */
} pa_geom;

/* Returns 0, or -1 if x >= cols, y >= rows or a size is 0 or > 256 (g is then zeroed). */
int pa_geom_init(pa_geom* g, uint8_t x, uint8_t y, uint16_t cols, uint16_t rows);

/* Contribution of a term (kind PA_K_T_*) at this module, in hu. Non-term kinds give 0. */
int32_t pa_eval(const pa_geom* g, const pa_msg* term);

/* No term value is this (every |contribution| < 2^20). */
#define PA_EVAL_INVALID INT32_MIN
/* The receive fast path: the same contribution straight from a term frame's 8 data bytes,
 * form = identifier bits [5:0] (1 = DCT1D .. 6 = WAVE), without pa_decode. Returns
 * PA_EVAL_INVALID where pa_decode would reject the frame's data (unknown form, reserved bits
 * set); the caller then takes the general path, which rejects it. Otherwise equal to
 * pa_eval(g, m) for m = pa_decode(frame) (tested over random frames). */
int32_t pa_eval_data(const pa_geom* g, uint8_t form, const uint8_t* data);

/* A term's 8 data bytes as its frame carries them (fields modulo their widths, as pa_encode
 * packs fields in range) and its form for pa_eval_data; 0 for a kind that is not a term (d then
 * unspecified). pa_eval(g, m) is pa_eval_data(g, form, d): a host evaluating one term at many
 * modules packs it once. */
uint8_t pa_term_data(const pa_msg* term, uint8_t d[8]);

#ifndef __AVR__
/* Host only (the planners' amplitude search). For every term kind but the wave the value at
 * amplitude A is floor((A r + 2^12) / 2^13), r the value at A = PA_AMP_UNIT = 2^13 (exact
 * there): pa_amp_scale(A, r), so a term is evaluated once for all the amplitudes tried. Equal to
 * pa_eval with the amplitude field set to A (tested over random terms, modules, amplitudes). */
#define PA_AMP_UNIT 8192
int32_t pa_amp_scale(int16_t a, int32_t r);

/* Host only (the planners' evaluation of one Gabor2D frame at many modules): out[j * w + i] =
 * pa_eval_data(&geom[(y0 + j) * cols + x0 + i], form of T_GABOR2D, d) for the w x h rectangle
 * at (x0, y0) of the array whose row-major geometry is geom (cols = geom[0].cols; the rectangle
 * inside the array, w <= 256). The envelope factors per column and per row, not per module
 * (tested against pa_eval over random frames and rectangles). */
void pa_eval_gabor2d_rect(const uint8_t* d, const pa_geom* geom, uint16_t x0, uint16_t y0,
                          uint16_t w, uint16_t h, int32_t* out);
#endif

/* Fixed-point primitives, exposed for tests and benchmarks. */
int16_t pa_cos_q15(uint32_t phase); /* cos(2 pi phase / 2^32), Q15 */
int16_t pa_gauss_q15(uint32_t x);   /* exp(-(x / 65536)^2), Q15; 0 for x >= 4.0 */

#ifdef __cplusplus
}
#endif
#endif /* PINARRAY_TERM_EVAL_H */
