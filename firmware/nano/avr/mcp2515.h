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

/* Receive ring between the INT0 interrupt (producer, mcp2515.c) and the main loop (consumer,
 * the inline functions below: they run once per frame on a saturated bus, so no calls). */
#define PA_MCP_RING 16u /* slots, a power of two: 16 x 16 B of RAM, 28 ms of a full bus */

/* A slot is a pa_frame the drain fills in place: DLC and data land where pa_frame keeps them,
 * SIDH/SIDL after it; pa_mcp_rx_peek() turns those into the id. No copy on either side. */
typedef union pa_mcp_slot {
  pa_frame fr;
  uint8_t b[16];
} pa_mcp_slot;
#define PA_MCP_SLOT_DLC 2u
#define PA_MCP_SLOT_SIDH 11u
#define PA_MCP_SLOT_SIDL 12u

extern pa_mcp_slot pa_mcp_ring[PA_MCP_RING];
extern volatile uint8_t pa_mcp_rx_head;    /* next slot the drain fills (interrupt only) */
extern volatile uint8_t pa_mcp_rx_tail;    /* next slot the main loop takes (main loop only) */
extern volatile uint8_t pa_mcp_rx_stalled; /* the drain stopped on a full ring */
extern volatile uint8_t pa_mcp_rx_hwm;     /* deepest ring fill seen (frames) */
void pa_mcp_rx_restart(void);              /* drain again after a stall (main loop) */

/* Reset, bit timing, filters, RXB0 rollover, RX interrupts, normal mode. 0 or -1 (no chip
 * answering, or it would not change mode). */
int pa_mcp_init(const pa_can_timing* t, const pa_can_filters* f);

/* Release the oldest slot; restarts a drain that the full ring had stopped. */
static inline void pa_mcp_rx_pop(void) {
  __asm__ volatile("" ::: "memory"); /* done with the slot before it is given back */
  pa_mcp_rx_tail = (uint8_t)(pa_mcp_rx_tail + 1u);
  if (pa_mcp_rx_stalled) pa_mcp_rx_restart(); /* INT stayed low without an edge */
}

/* The oldest received frame, or 0 if the ring is empty. It stays valid in place (no copy)
 * until pa_mcp_rx_pop(). Remote and extended frames are dropped here. */
static inline const pa_frame* pa_mcp_rx_peek(void) {
  for (;;) {
    uint8_t t = pa_mcp_rx_tail, sidl;
    pa_mcp_slot* s;
    if (t == pa_mcp_rx_head) return 0;
    __asm__ volatile("" ::: "memory"); /* the slot is read after the index that publishes it */
    s = &pa_mcp_ring[t & (PA_MCP_RING - 1u)];
    sidl = s->b[PA_MCP_SLOT_SIDL];
    /* SIDL bit 4 (SRR): standard remote frame; bit 3 (IDE): extended. Neither is in the
     * layout; the acceptance filters pass standard frames only, this is the second line. */
    if (!(sidl & 0x18u)) {
      uint8_t n = (uint8_t)(s->b[PA_MCP_SLOT_DLC] & 0x0Fu), i;
      s->fr.id = (uint16_t)(((uint16_t)s->b[PA_MCP_SLOT_SIDH] << 3) | (uint8_t)(sidl >> 5));
      s->fr.dlc = n; /* > 8 stays, so pa_decode rejects it as the chip reported it */
      for (i = n; i < 8u; ++i) s->fr.data[i] = 0; /* bytes past the DLC are not the frame's */
      return &s->fr;
    }
    pa_mcp_rx_pop();
  }
}

/* A term frame taken in the receive interrupt (the ring empty, see mcp2515.c): evaluate and
 * accumulate it now. Defined by the application (main.c); runs with interrupts enabled and
 * the SPI bus held by the drain. */
void pa_mcp_on_term(const pa_frame* fr);

/* From the main loop: serve frames whose edge was swallowed while the bus was locked. */
void pa_mcp_poll(void);
/* Reprogram the filters (node id changed): config mode, filters, normal mode. */
int pa_mcp_set_filters(const pa_can_filters* f);
/* Queue a frame in a free TX buffer (LOAD TX BUFFER + RTS). 0, or -1 if all three are busy. */
int pa_mcp_send(const pa_frame* fr);
/* Read and clear the RX overflow flags: number of overflow flags that were set (0..2). */
uint8_t pa_mcp_take_overflows(void);
/* The controller's error state for STATS: TEC, REC (one READ) and EFLG, with the bus held. */
void pa_mcp_read_errors(uint8_t* tec, uint8_t* rec, uint8_t* eflg);
uint8_t pa_mcp_read(uint8_t reg);
void pa_mcp_write(uint8_t reg, uint8_t v);
void pa_mcp_modify(uint8_t reg, uint8_t mask, uint8_t v);

#endif /* PA_NANO_MCP2515_H */
