/* AVR assembly of pa_gauss_period (term_eval.c): the Gabor1D envelope's Gaussian in call-clobbered registers only. */
/*
 * int16_t pa_gauss_period_avr(uint32_t ad, uint8_t m8, uint8_t e)   (avr-gcc ABI)
 *   ad: r25:r24:r23:r22, m8: r20, e: r18 (0..15); result r25:r24.
 * Bit for bit the C pa_gauss_period (the reference; tests/firmware compares them): the same
 * first test on hi16(ad) * mant, adp = floor(ad / 2^(13 - e)) (ad << (e - 13) above 13), then
 * q = adp + floor(adp * m8 / 256) = floor(adp * mant / 256), idx = q >> 10, frac = bits 9..2.
 * Only the low three bytes of adp are formed: past the first test (and for e = 0, ad <= 2^31)
 * adp < 2^19. Uses r0, r18-r21, r26, r27, r30, r31 (no saves; r1 is zero again on return).
 */
#define A0 r22
#define A1 r23
#define A2 r24
#define A3 r25
#define M8 r20
#define E r18
#define MUL r19
#define R0 r26
#define R1 r27
#define R2 r21

  .section .text.pa_gauss_period_avr, "ax", @progbits
  .global pa_gauss_period_avr
  .type pa_gauss_period_avr, @function
pa_gauss_period_avr:
  tst E
  breq 1f
  /* hi16(ad) + floor(hi16(ad) * m8 / 256) >= 2^(16 - e): 0 */
  mul M8, A2
  mov R0, r1
  mul M8, A3            /* r1:r0 = m8 * A3 */
  clr R1
  add r0, R0
  adc r1, R1            /* r1:r0 = floor(adh * m8 / 256) */
  movw R0, r0
  clr r1
  add R0, A2
  adc R1, A3
  ldi r30, lo8(pa_period_limit)
  ldi r31, hi8(pa_period_limit)
  add r30, E
  adc r31, r1
  add r30, E
  adc r31, r1
  lpm r0, Z+
  lpm MUL, Z
  cp R0, r0
  cpc R1, MUL
  brlo 1f
  rjmp 9f
1:
  ldi r30, lo8(pa_period_mul)
  ldi r31, hi8(pa_period_mul)
  add r30, E
  adc r31, r1
  lpm MUL, Z
  cpi E, 5
  brlo 2f               /* e <= 4: floor((ad >> 8) * mul / 256) */
  breq 3f               /* e = 5: ad >> 8 */
  cpi E, 13
  brlo 4f               /* 6 <= e <= 12: floor(ad * mul / 256) */
  movw R0, A0           /* e >= 13: ad << (e - 13) */
  mov R2, A2
  cpi E, 13
  breq 5f
  lsl R0
  rol R1
  rol R2
  cpi E, 14
  breq 5f
  lsl R0
  rol R1
  rol R2
  rjmp 5f
2:
  mul A1, MUL
  mov R0, r1
  mul A2, MUL
  clr R2
  add R0, r0
  mov R1, r1
  adc R1, R2
  mul A3, MUL
  add R1, r0
  adc R2, r1
  rjmp 5f
3:
  mov R0, A1
  mov R1, A2
  mov R2, A3
  rjmp 5f
4:
  mul A0, MUL
  mov R0, r1
  mul A1, MUL
  clr R2
  add R0, r0
  mov R1, r1
  adc R1, R2
  mul A2, MUL
  add R1, r0
  adc R2, r1
  mul A3, MUL
  add R2, r0
5:
  /* q = adp + floor(adp * m8 / 256), adp = R2:R1:R0 (< 2^19, q < 2^20): into A2:A1:A0 */
  mul R0, M8
  mov A0, r1
  mul R1, M8
  clr A2
  add A0, r0
  mov A1, r1
  adc A1, A2
  mul R2, M8
  add A1, r0
  adc A2, r1
  clr r1
  add A0, R0
  adc A1, R1
  adc A2, R2
  /* idx = q >> 10 (>= 512: 0), frac = (q >> 2) & 255 */
  cpi A2, 8
  brsh 9f
  lsr A2
  ror A1
  ror A0
  lsr A2
  ror A1
  ror A0                /* A2:A1 = idx, A0 = frac */
  mov r30, A1
  mov r31, A2
  lsl r30
  rol r31
  subi r30, lo8(-(pa_gauss_table))
  sbci r31, hi8(-(pa_gauss_table))
  lpm r24, Z+
  lpm r25, Z+
  tst A0
  breq 8f
  lpm R0, Z             /* low byte of the next entry: the step is < 256 */
  mov R1, r24
  sub R1, R0            /* (uint8_t)(a - b) */
  mul R1, A0
  ldi R0, 0x80
  add r0, R0
  ldi R0, 0             /* ldi keeps the carry */
  adc r1, R0            /* r1 = (step * frac + 128) >> 8 */
  sub r24, r1
  sbc r25, R0
  clr r1
8:
  ret
9:
  clr r24
  clr r25
  ret
  .size pa_gauss_period_avr, .-pa_gauss_period_avr

/*
 * int16_t pa_gabor1d_env_avr(uint32_t p_frac, uint16_t pp, uint16_t w)
 *   p_frac: r25..r22, pp: r21:r20, w: r19:r18 (mant - 256, exponent); result r25:r24.
 * pa_gabor1d_env of term_eval.c: ad = |p_frac - pp 2^16| (mod 2^32), then one image
 * (pa_gauss_period_avr) or, for e = 0, both (pa_gabor1d_env_wide, C). avr-gcc spent four
 * saved registers and ~25 cycles of moves on these few lines.
 */
  .section .text.pa_gabor1d_env_avr, "ax", @progbits
  .global pa_gabor1d_env_avr
  .type pa_gabor1d_env_avr, @function
pa_gabor1d_env_avr:
  sub r24, r20
  sbc r25, r21          /* d = p_frac - (pp << 16) */
  sbrs r25, 7
  rjmp 1f
  com r25
  com r24
  com r23
  neg r22
  sbci r23, 0xFF
  sbci r24, 0xFF
  sbci r25, 0xFF        /* ad = -d */
1:
  mov M8, r18
  mov E, r19
  tst E
  breq 2f
  jmp pa_gauss_period_avr
2:
  jmp pa_gabor1d_env_wide
  .size pa_gabor1d_env_avr, .-pa_gabor1d_env_avr
