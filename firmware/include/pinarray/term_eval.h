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

#include <stdint.h>            /* int32_t, uint32_t */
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
} pa_geom;

/* Returns 0, or -1 if x >= cols, y >= rows or a size is 0 or > 256 (g is then zeroed). */
int pa_geom_init(pa_geom* g, uint8_t x, uint8_t y, uint16_t cols, uint16_t rows);

/* Contribution of a term (kind PA_K_T_*) at this module, in hu. Non-term kinds give 0. */
int32_t pa_eval(const pa_geom* g, const pa_msg* term);

/* Fixed-point primitives, exposed for tests and benchmarks. */
int16_t pa_cos_q15(uint32_t phase); /* cos(2 pi phase / 2^32), Q15 */
int16_t pa_gauss_q15(uint32_t x);   /* exp(-(x / 65536)^2), Q15; 0 for x >= 4.0 */

#ifdef __cplusplus
}
#endif
#endif /* PINARRAY_TERM_EVAL_H */
