/* 16 ms control period from Timer1 (CTC, 16 MHz / 256 / 1000 = 62.5 Hz exactly). */
#ifndef PA_NANO_TICK_H
#define PA_NANO_TICK_H

#include <stdint.h> /* uint8_t */

void pa_tick_init(void);
/* Periods elapsed since the last call (0 if none; > 1 means the main loop fell behind). */
uint8_t pa_tick_take(void);

#endif /* PA_NANO_TICK_H */
