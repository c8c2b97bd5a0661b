/* Pin assignment of the Nano module (ATmega328P): one place for every wire. */
/*
 *  D2  PD2 INT0   MCP2515 INT (active low, level-triggered receive interrupt)
 *  D10 PB2        MCP2515 CS;  D11 MOSI, D12 MISO, D13 SCK (hardware SPI)
 *  D6  PD6 OC0A   DRV8871 IN1 (PWM: drives up)
 *  D5  PD5 OC0B   DRV8871 IN2 (PWM: drives down)
 *  A0  PC0 PCINT8 encoder A;  A1 PC1 PCINT9 encoder B (both edges: x4 decoding)
 *  A2  PC2        lower limit switch (to ground, pull-up: low = pressed)
 *  A3  PC3        upper limit switch (to ground, pull-up: low = pressed)
 *  A4  PC4        trace: toggles after each received frame is accumulated (scope / simavr)
 *  A5  PC5        trace: high while the receive interrupt runs
 */
#ifndef PA_NANO_BOARD_H
#define PA_NANO_BOARD_H

#include <avr/io.h> /* PORTx, DDRx, PINx, bit names */

#define PA_CS_PORT PORTB
#define PA_CS_DDR DDRB
#define PA_CS_BIT PB2

#define PA_ENC_PIN PINC
#define PA_ENC_MASK (_BV(PC0) | _BV(PC1))

#define PA_LIM_PIN PINC
#define PA_LIM_LO_BIT PC2
#define PA_LIM_HI_BIT PC3

#define PA_TRACE_FRAME_BIT PC4
#define PA_TRACE_ISR_BIT PC5

#endif /* PA_NANO_BOARD_H */
