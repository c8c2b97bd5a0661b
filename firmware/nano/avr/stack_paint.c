/* Fills the free RAM with a pattern before main, so the deepest stack use can be read back. */
/*
 * .init3 runs after the stack pointer is set (.init2) and before .data/.bss are initialised
 * (.init4), straight-line code without a call. Everything from the end of .bss (_end) to the
 * top of RAM gets PA_STACK_PAINT; bytes the stack ever touched differ from it afterwards. The
 * simavr harness reads RAM to find the high-water mark; pa_stack_unused() does it on the chip.
 */
#include <stdint.h> /* uint8_t, uint16_t */

#define PA_STACK_PAINT 0xC5u

extern uint8_t _end;    /* linker: end of .bss */
extern uint8_t __stack; /* linker: top of RAM (RAMEND) */

void pa_stack_paint(void) __attribute__((naked, used, section(".init3")));
void pa_stack_paint(void) {
  __asm__ volatile(
      "ldi r30, lo8(_end)\n\t"
      "ldi r31, hi8(_end)\n\t"
      "ldi r24, %0\n\t"
      "ldi r25, hi8(__stack)\n\t"
      "1: st Z+, r24\n\t"
      "cpi r30, lo8(__stack)\n\t"
      "cpc r31, r25\n\t"
      "brlo 1b\n\t" ::"M"(PA_STACK_PAINT)
      : "r24", "r25", "r30", "r31", "memory");
}

/* Bytes above .bss the stack has never reached. */
uint16_t pa_stack_unused(void) {
  const uint8_t* p = &_end;
  uint16_t n = 0;
  while (p < &__stack && *p == PA_STACK_PAINT) {
    ++p;
    ++n;
  }
  return n;
}
