/* MCP2515 over SPI: the register-level half of the CAN link (setup, RX drain, TX). */
#include "mcp2515.h"       /* MCP_*, pa_mcp_* */
#include <avr/interrupt.h> /* sei, cli */
#include <avr/io.h>        /* PIND */
#include <util/delay.h>    /* _delay_us: oscillator start-up after RESET */
#include "spi.h"           /* pa_spi_xfer, pa_spi_select, pa_spi_deselect */

/*
 * Sharing the SPI bus between the receive interrupt and the main loop. The interrupt must not
 * block the encoder, so it re-enables interrupts while it drains; INT0 stays enabled (edge
 * triggered) and a nested INT0 returns at once while rx_busy is set. The main loop sets
 * rx_busy around its own transactions instead of masking INT0 (a masked edge would have to be
 * caught up later anyway), then serves whatever arrived meanwhile. INT is the chip's "frame
 * waiting" level, so checking it with interrupts off before giving up the bus loses nothing.
 */
static volatile uint8_t rx_busy;
static pa_mcp_rx_fn rx_handler;

static void drain(void);

/* Called with interrupts off and rx_busy clear; returns with interrupts off. */
static void rx_service(void) {
  rx_busy = 1;
  for (;;) {
    sei();
    drain();
    cli();
    if (PIND & _BV(PD2)) break; /* INT high: nothing waiting */
  }
  rx_busy = 0;
}

void pa_mcp_isr(void) {
  if (rx_busy) return; /* the drain in progress will find the frame */
  rx_service();
}

static void lock(void) {
  rx_busy = 1;
} /* main loop only: no drain can be running */

static void unlock(void) {
  cli();
  rx_busy = 0;
  if (!(PIND & _BV(PD2))) rx_service();
  sei();
}

void pa_mcp_poll(void) {
  lock();
  unlock();
}

uint8_t pa_mcp_read(uint8_t reg) {
  uint8_t v;
  pa_spi_select();
  pa_spi_xfer(MCP_READ);
  pa_spi_xfer(reg);
  v = pa_spi_xfer(0);
  pa_spi_deselect();
  return v;
}

void pa_mcp_write(uint8_t reg, uint8_t v) {
  pa_spi_select();
  pa_spi_xfer(MCP_WRITE);
  pa_spi_xfer(reg);
  pa_spi_xfer(v);
  pa_spi_deselect();
}

void pa_mcp_modify(uint8_t reg, uint8_t mask, uint8_t v) {
  pa_spi_select();
  pa_spi_xfer(MCP_BIT_MODIFY);
  pa_spi_xfer(reg);
  pa_spi_xfer(mask);
  pa_spi_xfer(v);
  pa_spi_deselect();
}

static uint8_t read_status(void) {
  uint8_t v;
  pa_spi_select();
  pa_spi_xfer(MCP_READ_STATUS);
  v = pa_spi_xfer(0);
  pa_spi_deselect();
  return v;
}

/* Standard-identifier register pair (SIDH, SIDL) at reg: the filter/mask layout. */
static void write_sid(uint8_t reg, uint16_t id) {
  pa_spi_select();
  pa_spi_xfer(MCP_WRITE);
  pa_spi_xfer(reg);
  pa_spi_xfer((uint8_t)(id >> 3));
  pa_spi_xfer((uint8_t)((id & 7u) << 5)); /* EXIDE = 0: standard frames only */
  pa_spi_xfer(0);                         /* EID8, EID0: masks 0, so data bytes do not filter */
  pa_spi_xfer(0);
  pa_spi_deselect();
}

static int set_mode(uint8_t mode) {
  uint8_t i;
  pa_mcp_modify(MCP_CANCTRL, MCP_MODE_MASK, mode);
  for (i = 0; i < 100u; ++i) {
    if ((pa_mcp_read(MCP_CANSTAT) & MCP_MODE_MASK) == mode) return 0;
    _delay_us(10);
  }
  return -1;
}

static void write_filters(const pa_can_filters* f) {
  static const uint8_t filt_reg[6] = {0x00, 0x04, 0x08, 0x10, 0x14, 0x18};
  uint8_t i;
  write_sid(MCP_RXM0SIDH, f->mask[0]);
  write_sid(MCP_RXM0SIDH + 4u, f->mask[1]);
  for (i = 0; i < 6u; ++i) write_sid(filt_reg[i], f->filt[i]);
}

int pa_mcp_init(const pa_can_timing* t, const pa_can_filters* f, pa_mcp_rx_fn on_frame) {
  rx_handler = on_frame;
  pa_spi_select();
  pa_spi_xfer(MCP_RESET);
  pa_spi_deselect();
  _delay_us(50); /* oscillator start-up: 128 OSC1 cycles after reset, plus margin */
  if ((pa_mcp_read(MCP_CANSTAT) & MCP_MODE_MASK) != MCP_MODE_CONFIG) return -1;
  pa_mcp_write(MCP_CNF1, t->cnf1);
  pa_mcp_write(MCP_CNF2, t->cnf2);
  pa_mcp_write(MCP_CNF3, t->cnf3);
  if (pa_mcp_read(MCP_CNF2) != t->cnf2) return -1; /* nobody there: MISO floats */
  write_filters(f);
  pa_mcp_write(MCP_RXB0CTRL, MCP_RXB0_BUKT); /* RXM = 00: filters on; rollover into RXB1 */
  pa_mcp_write(MCP_RXB1CTRL, 0x00u);
  pa_mcp_write(MCP_BFPCTRL, 0x00u);
  pa_mcp_write(MCP_TXRTSCTRL, 0x00u);
  pa_mcp_write(MCP_CANINTF, 0x00u);
  pa_mcp_write(MCP_CANINTE, MCP_RX0IF | MCP_RX1IF); /* INT only for received frames */
  return set_mode(MCP_MODE_NORMAL);
}

int pa_mcp_set_filters(const pa_can_filters* f) {
  int r;
  lock();
  r = set_mode(MCP_MODE_CONFIG);
  if (r == 0) {
    write_filters(f);
    r = set_mode(MCP_MODE_NORMAL);
  }
  unlock();
  return r;
}

/* READ RX BUFFER (instruction 0x90/0x94): 13 bytes from SIDH; raising CS clears RXnIF. */
static uint8_t read_rx(uint8_t instr, pa_frame* fr) {
  uint8_t sidh, sidl, n, i;
  pa_spi_select();
  pa_spi_xfer(instr);
  sidh = pa_spi_xfer(0);
  sidl = pa_spi_xfer(0);
  pa_spi_xfer(0); /* EID8 */
  pa_spi_xfer(0); /* EID0 */
  n = (uint8_t)(pa_spi_xfer(0) & 0x0Fu);
  fr->dlc = n;
  if (n > 8u) n = 8u;
  for (i = 0; i < n; ++i) fr->data[i] = pa_spi_xfer(0);
  for (; i < 8u; ++i) fr->data[i] = 0;
  pa_spi_deselect();
  fr->id = (uint16_t)(((uint16_t)sidh << 3) | (sidl >> 5));
  /* SIDL bit 4 (SRR): standard remote frame; bit 3 (IDE): extended. Neither is in the layout. */
  return (uint8_t)((sidl & 0x18u) == 0u);
}

/* Arrival order: a frame only goes to RXB1 while RXB0 is full, so whatever RXB1 holds after
 * RXB0 was read is older than anything RXB0 receives next: read RXB0, then RXB1, repeat. */
static void drain(void) {
  pa_frame fr;
  pa_mcp_rx_fn on_frame = rx_handler;
  for (;;) {
    uint8_t st = read_status();
    if (!(st & (MCP_RX0IF | MCP_RX1IF))) return;
    if (st & MCP_RX0IF) {
      if (read_rx(MCP_READ_RXB0, &fr)) on_frame(&fr);
      st = read_status();
    }
    if (st & MCP_RX1IF) {
      if (read_rx(MCP_READ_RXB1, &fr)) on_frame(&fr);
    }
  }
}

int pa_mcp_send(const pa_frame* fr) {
  uint8_t st, n, i;
  lock(); /* the receive interrupt shares the SPI bus */
  st = read_status();
  /* READ STATUS bits 2, 4, 6: TXREQ of TXB0, TXB1, TXB2. */
  if (!(st & 0x04u)) {
    n = 0;
  } else if (!(st & 0x10u)) {
    n = 1;
  } else if (!(st & 0x40u)) {
    n = 2;
  } else {
    unlock();
    return -1;
  }
  pa_spi_select();
  pa_spi_xfer(MCP_LOAD_TXB(n));
  pa_spi_xfer((uint8_t)(fr->id >> 3));
  pa_spi_xfer((uint8_t)((fr->id & 7u) << 5));
  pa_spi_xfer(0);
  pa_spi_xfer(0);
  pa_spi_xfer((uint8_t)(fr->dlc & 0x0Fu));
  for (i = 0; i < fr->dlc && i < 8u; ++i) pa_spi_xfer(fr->data[i]);
  pa_spi_deselect();
  pa_spi_select();
  pa_spi_xfer(MCP_RTS(n));
  pa_spi_deselect();
  unlock();
  return 0;
}

uint8_t pa_mcp_take_overflows(void) {
  uint8_t e, n = 0;
  lock();
  e = pa_mcp_read(MCP_EFLG);
  if (e & MCP_EFLG_RX0OVR) ++n;
  if (e & MCP_EFLG_RX1OVR) ++n;
  if (n) pa_mcp_modify(MCP_EFLG, MCP_EFLG_RX0OVR | MCP_EFLG_RX1OVR, 0);
  unlock();
  return n;
}
