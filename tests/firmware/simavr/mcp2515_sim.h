/* A simulated MCP2515 on simavr's SPI bus: the command set and registers the firmware uses. */
/*
 * SPI: RESET, READ, WRITE, BIT MODIFY, READ STATUS, RX STATUS, READ RX BUFFER, LOAD TX BUFFER,
 * RTS. Registers: CNF1-3, CANCTRL/CANSTAT (modes; filters, masks and CNF writable only in
 * configuration mode, as on the chip), CANINTE/CANINTF, EFLG (RX overflows; the error bits as
 * the test sets them), TEC/REC (read only, set by the test), RXB0/RXB1 with
 * BUKT rollover and the six filters / two masks, TXB0-2. INT is low while
 * (CANINTE & CANINTF) != 0. Frames come from the harness (mcp_sim_receive) at exact cycles.
 */
#ifndef PA_MCP2515_SIM_H
#define PA_MCP2515_SIM_H

#include <stdint.h>         /* uint8_t */
#include <simavr/sim_avr.h> /* avr_t */
#include <simavr/sim_irq.h> /* avr_irq_t */

typedef struct mcp_tx {
  uint64_t cycle;
  uint16_t id;
  uint8_t dlc;
  uint8_t data[8];
} mcp_tx;

#define MCP_SIM_TX_LOG 4096

typedef struct mcp_sim {
  avr_t* avr;
  avr_irq_t* spi_in;  /* MISO into the AVR */
  avr_irq_t* int_pin; /* PD2 */
  uint8_t reg[128];
  int cs;    /* 1 = selected */
  int nbyte; /* bytes since CS fell */
  uint8_t cmd, addr;
  uint8_t mask_byte; /* BIT MODIFY mask */
  int rx_read;       /* READ RX BUFFER in progress: 0 none, 1 RXB0, 2 RXB1 */
  int int_level;
  /* Statistics (ground truth for the tests). */
  uint32_t received, overflows, accepted, filtered;
  uint32_t spi_bytes;
  mcp_tx tx[MCP_SIM_TX_LOG];
  uint32_t ntx;
  uint64_t last_int_fall;
} mcp_sim;

/* Drives the INT pin (set by the harness before mcp_sim_init). */
extern void (*mcp_sim_int_driver)(avr_t* avr, int level);

/* Attach to the AVR: SPI output IRQ, CS on PB2, INT on PD2. */
void mcp_sim_init(mcp_sim* m, avr_t* avr);
/* A frame finished on the bus now: filter it and store it as the MCP2515 would. Returns 1 if
 * stored, 0 if filtered out, -1 if it was lost to an overflow. */
int mcp_sim_receive(mcp_sim* m, uint16_t id, uint8_t dlc, const uint8_t* data);
/* The bus error state the firmware reads back: TEC, REC and EFLG bits 0-5 (EWARN .. TXBO). */
void mcp_sim_set_errors(mcp_sim* m, uint8_t tec, uint8_t rec, uint8_t eflg);
/* The mode field of CANSTAT (0 normal, 4 configuration, ...). */
int mcp_sim_mode(const mcp_sim* m);

#endif /* PA_MCP2515_SIM_H */
