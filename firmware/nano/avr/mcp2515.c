/* MCP2515 over SPI: the register-level half of the CAN link (setup, RX drain, TX). */
#include "mcp2515.h"       /* MCP_*, pa_mcp_* */
#include <avr/interrupt.h> /* sei, cli */
#include <avr/io.h>        /* PIND */
#include <util/delay.h>    /* _delay_us: oscillator start-up after RESET */
#include "spi.h"           /* pa_spi_xfer, pa_spi_select, pa_spi_deselect */

#include <stddef.h> /* offsetof: the ring slot overlays pa_frame */
#include "board.h"  /* PA_TRACE_ISR_BIT */

/*
 * Receive path. The MCP2515 has two receive buffers and a saturated 1 Mbit/s bus delivers an
 * 8-byte frame every 1776-2160 cycles. The INT0 interrupt copies each frame out of the chip
 * (about 250 cycles of SPI a frame); a term frame that finds the RAM ring empty it evaluates
 * and accumulates at once (pa_mcp_on_term, at most ~550 cycles: well inside a frame time), any
 * other frame, or a term behind one, goes into the ring for the main loop. A burst of
 * non-term frames or a long main-loop pass then costs ring slots, not lost frames; only a
 * sustained average above the frame time can overflow.
 *
 * Per frame the interrupt issues READ STATUS (2 bytes) and READ RX BUFFER (0x90/0x94, 14 bytes;
 * raising CS clears RXnIF, so no BIT MODIFY), then samples the INT pin: high means both
 * buffers are empty and the drain is over without a second READ STATUS. The status cannot be
 * skipped: the acceptance filters send terms and e-stops to RXB0 but this module's control,
 * setpoint and config frames straight to RXB1, so INT low does not say which buffer is full.
 * RXB0 is read first: a frame rolled over into RXB1 is younger than the one in RXB0.
 *
 * The drain starts a round only with room for two frames in the ring; with less it leaves
 * them in the chip (rx_stalled) and pa_mcp_rx_pop() restarts it when a slot frees up.
 *
 * Sharing the SPI bus between the receive interrupt and the main loop. The interrupt must not
 * block the encoder, so it re-enables interrupts while it drains; INT0 stays enabled (edge
 * triggered) and a nested INT0 returns at once while rx_busy is set. The main loop sets
 * rx_busy around its own transactions instead of masking INT0 (a masked edge would have to be
 * caught up later anyway), then serves whatever arrived meanwhile. INT is the chip's "frame
 * waiting" level, so checking it with interrupts off before giving up the bus loses nothing.
 */
#define INT_HIGH() (PIND & _BV(PD2))
#define RING_MASK (PA_MCP_RING - 1u)

typedef char rx_slot_layout[(offsetof(pa_frame, dlc) == PA_MCP_SLOT_DLC &&
                             offsetof(pa_frame, data) == PA_MCP_SLOT_DLC + 1u &&
                             sizeof(pa_frame) <= PA_MCP_SLOT_SIDH && sizeof(pa_mcp_slot) == 16u)
                                ? 1
                                : -1];
#define SLOT_DLC PA_MCP_SLOT_DLC
#define SLOT_SIDH PA_MCP_SLOT_SIDH
#define SLOT_SIDL PA_MCP_SLOT_SIDL
#define ring pa_mcp_ring
#define rx_head pa_mcp_rx_head
#define rx_tail pa_mcp_rx_tail
#define rx_stalled pa_mcp_rx_stalled

pa_mcp_slot pa_mcp_ring[PA_MCP_RING];
volatile uint8_t pa_mcp_rx_head;
volatile uint8_t pa_mcp_rx_tail;
volatile uint8_t pa_mcp_rx_stalled;
static volatile uint8_t rx_busy;
volatile uint8_t pa_mcp_rx_hwm;

#define BARRIER() __asm__ volatile("" ::: "memory") /* slot bytes before/after the index */

static inline __attribute__((always_inline)) void spi_wait(void) {
  while (!(SPSR & _BV(SPIF))) {
  }
}
/* Unrolled SPI steps: the next byte starts the moment the last one is in (SPIF, then SPDR).
 * The poll loop tests SPIF every 4 cycles; the byte takes 16 after the SPDR write, and the
 * store of the previous byte (2 cycles) put the polls at 3, 7, 11, 15, 19: one nop moves them
 * to 4 .. 16, so the byte is seen at 16, not 19 (3 cycles x 11 bytes per frame). Still a
 * poll: a chip whose SPIF comes a cycle later only costs one more turn of the loop. */
#define SPI_KEEP(dst)                     \
  do {                                    \
    uint8_t v_;                           \
    spi_wait();                           \
    v_ = SPDR;                            \
    SPDR = 0;                             \
    (dst) = v_;                           \
    __asm__ volatile("nop" ::: "memory"); \
  } while (0)
#define SPI_SKIP()                                      \
  do {                                                  \
    spi_wait();                                         \
    SPDR = 0;                                           \
    __asm__ volatile("nop\n\tnop\n\tnop" ::: "memory"); \
  } while (0) /* polls at 4 .. 16, as in SPI_KEEP */

/* READ RX BUFFER from SIDH (0x90 RXB0, 0x94 RXB1): SIDH, SIDL, EID8, EID0, DLC, D0..D7. All
 * eight data bytes are read whatever the DLC: fixed straight-line code, and 8 is what every
 * term frame carries. Raising CS clears the buffer's RXnIF. */
#if defined(PA_SPI_POLLED)
static inline __attribute__((always_inline)) void read_rx(uint8_t instr, uint8_t* p) {
  pa_spi_select();
  SPDR = instr;
  SPI_SKIP();
  SPI_KEEP(p[SLOT_SIDH]);
  SPI_KEEP(p[SLOT_SIDL]);
  SPI_SKIP(); /* EID8 */
  SPI_SKIP(); /* EID0 */
  SPI_KEEP(p[SLOT_DLC]);
  SPI_KEEP(p[3]);
  SPI_KEEP(p[4]);
  SPI_KEEP(p[5]);
  SPI_KEEP(p[6]);
  SPI_KEEP(p[7]);
  SPI_KEEP(p[8]);
  SPI_KEEP(p[9]);
  spi_wait();
  p[10] = SPDR;
  pa_spi_deselect();
}

static inline __attribute__((always_inline)) uint8_t read_status(void) {
  pa_spi_select();
  SPDR = MCP_READ_STATUS;
  SPI_SKIP();
  spi_wait();
  pa_spi_deselect();
  return SPDR;
}
#else
/*
 * Cycle-timed drain (default; -DPA_SPI_POLLED builds the SPIF-polled one above). At F_CPU/2
 * a byte is on the wire 16 cycles after its SPDR write. Here every SPDR write comes exactly
 * 18 cycles after the previous one (the byte's 16 cycles plus 2 of margin) and the received
 * byte is read on cycle 17, after the transfer ended: no SPIF poll, 18 cycles a byte where the
 * poll took ~20. It cannot collide (write SPDR during a transfer, WCOL): the spacing is fixed
 * straight-line code (each step below counts 18 cycles: std 2, rjmp .+0 2, nop/in/out 1),
 * and the only thing that can change it is an interrupt (the drain runs with interrupts
 * enabled), which only makes a gap longer: the byte stays in SPDR until the next write. The
 * last byte is taken with the SPIF poll, which also clears SPIF (SPSR read, then SPDR), so
 * the polled transfers of the main loop never see a stale flag. Checked in simavr: the
 * harness counts SPDR writes during a transfer (simavr.cycles and every stream fail on one).
 */
#define D2 "rjmp .+0\n\t"
#define D14 D2 D2 D2 D2 D2 D2 D2
#define D16 D14 D2
#define NEXT "in %[t], %[spdr]\n\tout %[spdr], __zero_reg__\n\t" /* cycles 17, 18 */
#define KEEP(d) "std %a[p]+" #d ", %[t]\n\t" D14 NEXT            /* the last byte to p[d] */
static inline __attribute__((always_inline)) void read_rx(uint8_t instr, uint8_t* p) {
  uint8_t t;
  pa_spi_select();
  __asm__ volatile("out %[spdr], %[ins]\n\t"                  /* instruction */
                   D16 "nop\n\tout %[spdr], __zero_reg__\n\t" /* SIDH */
                   D16 NEXT                                   /* SIDL; t = SIDH */
                       KEEP(11)                               /* EID8; SIDH stored, t = SIDL */
                   KEEP(12)                                   /* EID0 */
                   D16 NEXT                                   /* DLC */
                       D16 NEXT                               /* D0; t = DLC */
                           KEEP(2) KEEP(3) KEEP(4) KEEP(5) KEEP(6) KEEP(7)
                               KEEP(8) /* D1 .. D7; t = D6 */
                   "std %a[p]+9, %[t]\n\t"
                   "1: in %[t], %[spsr]\n\t"
                   "sbrs %[t], %[spif]\n\t"
                   "rjmp 1b\n\t"
                   "in %[t], %[spdr]\n\t"
                   "std %a[p]+10, %[t]"
                   : [t] "=&r"(t)
                   : [p] "b"(p), [ins] "r"(instr), [spdr] "I"(_SFR_IO_ADDR(SPDR)),
                     [spsr] "I"(_SFR_IO_ADDR(SPSR)), [spif] "I"(SPIF)
                   : "memory");
  pa_spi_deselect();
}

static inline __attribute__((always_inline)) uint8_t read_status(void) {
  uint8_t t;
  pa_spi_select();
  __asm__ volatile("out %[spdr], %[ins]\n\t" D16
                   "nop\n\tout %[spdr], __zero_reg__\n\t"
                   "1: in %[t], %[spsr]\n\t"
                   "sbrs %[t], %[spif]\n\t"
                   "rjmp 1b\n\t"
                   "in %[t], %[spdr]"
                   : [t] "=&r"(t)
                   : [ins] "r"((uint8_t)MCP_READ_STATUS), [spdr] "I"(_SFR_IO_ADDR(SPDR)),
                     [spsr] "I"(_SFR_IO_ADDR(SPSR)), [spif] "I"(SPIF)
                   : "memory");
  pa_spi_deselect();
  return t;
}
#undef D2
#undef D14
#undef D16
#undef NEXT
#undef KEEP
#endif

/* A term frame (function code TERM, standard data frame, DLC 8) goes to pa_mcp_on_term()
 * right here, while the ring is empty: with an older frame still waiting in the ring it takes
 * its place behind it, so every frame reaches the core in bus order. 1: taken. */
static inline __attribute__((always_inline)) uint8_t take_term(uint8_t h, pa_mcp_slot* s) {
#if defined(PA_RX_TERMS_IN_MAIN)
  (void)h;
  (void)s;
  return 0;
#else
  uint8_t sidh = s->b[SLOT_SIDH], sidl = s->b[SLOT_SIDL];
  if (h != rx_tail || (uint8_t)(sidh & 0xF0u) != (uint8_t)(PA_FC_TERM << 4) || (sidl & 0x18u) ||
      s->b[SLOT_DLC] != 8u) {
    return 0;
  }
  s->fr.id = (uint16_t)(((uint16_t)sidh << 3) | (uint8_t)(sidl >> 5));
  pa_mcp_on_term(&s->fr);
  return 1;
#endif
}

/* Copy frames from the chip until INT is high or the ring lacks room for two. */
static inline __attribute__((always_inline)) void drain(void) {
  uint8_t h = rx_head;
  while (!INT_HIGH()) {
    uint8_t fill = (uint8_t)(h - rx_tail), st;
    if (fill > PA_MCP_RING - 2u) {
      rx_stalled = 1;
      break;
    }
    st = read_status();
    if (st & MCP_RX0IF) {
      read_rx(MCP_READ_RXB0, ring[h & RING_MASK].b);
      BARRIER();
      if (!take_term(h, &ring[h & RING_MASK])) rx_head = ++h;
    }
    if (st & MCP_RX1IF) {
      read_rx(MCP_READ_RXB1, ring[h & RING_MASK].b);
      BARRIER();
      if (!take_term(h, &ring[h & RING_MASK])) rx_head = ++h;
    }
    fill = (uint8_t)(h - rx_tail);
    if (fill > pa_mcp_rx_hwm) pa_mcp_rx_hwm = fill;
    if (!(st & (MCP_RX0IF | MCP_RX1IF))) break; /* INT rose after the pin was sampled */
  }
}

/* Called with interrupts off and rx_busy clear; returns with interrupts off. */
static inline __attribute__((always_inline)) void rx_service(void) {
  rx_busy = 1;
  rx_stalled = 0;
  for (;;) {
    sei(); /* the encoder and the tick never wait for the SPI transfers */
    drain();
    cli();
    if (INT_HIGH() || rx_stalled) break; /* a frame landed after the last check: go on */
  }
  rx_busy = 0;
}

ISR(INT0_vect) {
  PORTC |= _BV(PA_TRACE_ISR_BIT);
  if (!rx_busy) rx_service(); /* busy: the drain in progress (or the main loop) serves it */
  PORTC &= (uint8_t)~_BV(PA_TRACE_ISR_BIT);
}

static void lock(void) {
  rx_busy = 1;
} /* main loop only: no drain can be running */

static void unlock(void) {
  cli();
  rx_busy = 0;
  if (!INT_HIGH()) rx_service();
  sei();
}

void pa_mcp_poll(void) {
  lock();
  unlock();
}

void pa_mcp_rx_restart(void) {
  pa_mcp_poll();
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

int pa_mcp_init(const pa_can_timing* t, const pa_can_filters* f) {
  rx_head = rx_tail = 0;
  rx_stalled = 0;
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

void pa_mcp_read_errors(uint8_t* tec, uint8_t* rec, uint8_t* eflg) {
  lock(); /* the receive interrupt's drain cannot start inside these transactions */
  pa_spi_select();
  pa_spi_xfer(MCP_READ);
  pa_spi_xfer(MCP_TEC);
  *tec = pa_spi_xfer(0);
  *rec = pa_spi_xfer(0); /* READ goes on at the next address: REC follows TEC */
  pa_spi_deselect();
  *eflg = pa_mcp_read(MCP_EFLG);
  unlock();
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
