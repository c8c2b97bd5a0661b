/* MCP2515 CAN controller driver: setup, interrupt-driven receive, transmit, error counters. */
#ifndef PA_NANO_MCP2515_H
#define PA_NANO_MCP2515_H

#include <stdint.h>            /* uint8_t */
#include "pinarray/protocol.h" /* pa_frame */
#include "can_setup.h"         /* pa_can_timing, pa_can_filters */

/* SPI instructions (datasheet DS20001801, table 12-1). */
#define MCP_RESET 0xC0u
#define MCP_READ 0x03u
#define MCP_WRITE 0x02u
#define MCP_BIT_MODIFY 0x05u
#define MCP_READ_STATUS 0xA0u
#define MCP_RX_STATUS 0xB0u
#define MCP_READ_RXB0 0x90u /* READ RX BUFFER from RXB0SIDH; 0x94 from RXB1SIDH */
#define MCP_READ_RXB1 0x94u
#define MCP_LOAD_TXB(n) (uint8_t)(0x40u + 2u * (n)) /* from TXBnSIDH */
#define MCP_RTS(n) (uint8_t)(0x80u | (1u << (n)))

/* Registers. */
#define MCP_RXF0SIDH 0x00u
#define MCP_BFPCTRL 0x0Cu
#define MCP_TXRTSCTRL 0x0Du
#define MCP_CANSTAT 0x0Eu
#define MCP_CANCTRL 0x0Fu
#define MCP_TEC 0x1Cu
#define MCP_REC 0x1Du
#define MCP_RXM0SIDH 0x20u
#define MCP_CNF3 0x28u
#define MCP_CNF2 0x29u
#define MCP_CNF1 0x2Au
#define MCP_CANINTE 0x2Bu
#define MCP_CANINTF 0x2Cu
#define MCP_EFLG 0x2Du
#define MCP_TXB0CTRL 0x30u
#define MCP_RXB0CTRL 0x60u
#define MCP_RXB1CTRL 0x70u

#define MCP_MODE_NORMAL 0x00u
#define MCP_MODE_CONFIG 0x80u
#define MCP_MODE_MASK 0xE0u
#define MCP_RX0IF 0x01u
#define MCP_RX1IF 0x02u
#define MCP_EFLG_RX0OVR 0x40u
#define MCP_EFLG_RX1OVR 0x80u
#define MCP_RXB0_BUKT 0x04u

typedef void (*pa_mcp_rx_fn)(const pa_frame* fr);

/* Reset, bit timing, filters, RXB0 rollover, RX interrupts, normal mode; received frames go
 * to on_frame. 0 or -1 (no chip answering, or it would not change mode). */
int pa_mcp_init(const pa_can_timing* t, const pa_can_filters* f, pa_mcp_rx_fn on_frame);
/* Body of the INT0 interrupt (falling edge of the MCP2515's INT). */
void pa_mcp_isr(void);
/* From the main loop: serve frames whose edge was swallowed while the bus was locked. */
void pa_mcp_poll(void);
/* Reprogram the filters (node id changed): config mode, filters, normal mode. */
int pa_mcp_set_filters(const pa_can_filters* f);
/* Queue a frame in a free TX buffer (LOAD TX BUFFER + RTS). 0, or -1 if all three are busy. */
int pa_mcp_send(const pa_frame* fr);
/* Read and clear the RX overflow flags: number of overflow flags that were set (0..2). */
uint8_t pa_mcp_take_overflows(void);
uint8_t pa_mcp_read(uint8_t reg);
void pa_mcp_write(uint8_t reg, uint8_t v);
void pa_mcp_modify(uint8_t reg, uint8_t mask, uint8_t v);

#endif /* PA_NANO_MCP2515_H */
