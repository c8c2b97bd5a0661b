/* SPI master setup: mode 0,0, MSB first, SCK = F_CPU / 2 (the MCP2515 takes up to 10 MHz). */
#include "spi.h" /* pa_spi_init, board pins */

void pa_spi_init(void) {
  PA_CS_PORT |= _BV(PA_CS_BIT); /* CS high before it becomes an output: no false select */
  PA_CS_DDR |= _BV(PA_CS_BIT);  /* PB2 is also SS: as an output it cannot drop us to slave */
  DDRB |= _BV(PB3) | _BV(PB5);  /* MOSI, SCK */
  DDRB &= (uint8_t)~_BV(PB4);   /* MISO */
  SPCR = _BV(SPE) | _BV(MSTR);  /* SPR1:0 = 00 ... */
  SPSR = _BV(SPI2X);            /* ... with SPI2X: F_CPU / 2 */
}
