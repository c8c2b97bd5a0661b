/* The pre-optimization term evaluation, kept as the bit-exact reference for the tests. */
#ifndef PA_TEST_TERM_EVAL_REF_H
#define PA_TEST_TERM_EVAL_REF_H

#include <stdint.h>             /* int32_t */
#include "pinarray/term_eval.h" /* pa_geom, pa_msg */

#ifdef __cplusplus
extern "C" {
#endif

int32_t pa_ref_eval(const pa_geom* g, const pa_msg* t);
int16_t pa_ref_cos_q15(uint32_t phase);
int16_t pa_ref_gauss_q15(uint32_t x);

#ifdef __cplusplus
}
#endif
#endif /* PA_TEST_TERM_EVAL_REF_H */
