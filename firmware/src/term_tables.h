/* Declarations of the term evaluation's lookup tables (flash on the AVR, const on hosts). */
#ifndef PINARRAY_TERM_TABLES_H
#define PINARRAY_TERM_TABLES_H

#include <stdint.h> /* int16_t, uint16_t */

#ifdef __AVR__
#include <avr/pgmspace.h> /* PROGMEM, pgm_read_word */
#define PA_ROM PROGMEM
#define PA_ROM_I16(p) ((int16_t)pgm_read_word(p))
#define PA_ROM_U32(p) ((uint32_t)pgm_read_dword(p))
#else
#define PA_ROM
#define PA_ROM_I16(p) (*(p))
#define PA_ROM_U32(p) (*(p))
#endif

#define PA_COS_BITS 9   /* 512 entries per quarter turn */
#define PA_GAUSS_BITS 9 /* 512 entries over [0, 4) */

extern const int16_t pa_cos_table[(1 << PA_COS_BITS) + 1] PA_ROM;
extern const int16_t pa_gauss_table[(1 << PA_GAUSS_BITS) + 1] PA_ROM;
extern const int16_t pa_cos_turns_table[256] PA_ROM;
extern const uint16_t pa_gabor2d_scale_table[256] PA_ROM;

#endif /* PINARRAY_TERM_TABLES_H */
