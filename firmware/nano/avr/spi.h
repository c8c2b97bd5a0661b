/* Hardware SPI master at F_CPU / 2 (8 MHz) for the MCP2515. */
#ifndef PA_NANO_SPI_H
#define PA_NANO_SPI_H

#include <avr/io.h> /* SPDR, SPSR, SPIF */
#include <stdint.h> /* uint8_t */
#include "board.h"  /* PA_CS_* */

void pa_spi_init(void);

/* One byte each way; 16 CPU cycles on the wire. Inline: it is the receive path's inner loop. */
static inline uint8_t pa_spi_xfer(uint8_t b) {
  SPDR = b;
  while (!(SPSR & _BV(SPIF))) {
  }
  return SPDR;
}
static inline void pa_spi_select(void) {
  PA_CS_PORT &= (uint8_t)~_BV(PA_CS_BIT);
}
static inline void pa_spi_deselect(void) {
  PA_CS_PORT |= _BV(PA_CS_BIT);
}

#endif /* PA_NANO_SPI_H */
