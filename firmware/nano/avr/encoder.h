/* Quadrature encoder on PC0/PC1 by pin-change interrupt, x4 decoding. */
#ifndef PA_NANO_ENCODER_H
#define PA_NANO_ENCODER_H

#include <stdint.h> /* int32_t, uint8_t */

extern volatile int32_t pa_enc_counter; /* as of the last pa_enc_count() */

void pa_enc_init(void);
/* Count (atomic read). Positive = up. Call at least every 32,767 counts. */
int32_t pa_enc_count(void);
/* Transitions where both channels changed between two interrupts (a missed edge): saturating. */
uint8_t pa_enc_errors(void);
/* 1 if the lower limit switch closed since the last call, with the count at that edge. */
uint8_t pa_enc_take_lo_hit(int32_t* count);

#endif /* PA_NANO_ENCODER_H */
