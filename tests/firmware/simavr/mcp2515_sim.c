/* Simulated MCP2515: SPI command state machine, filters, receive buffers, INT pin. */
#include "mcp2515_sim.h"       /* mcp_sim */
#include <string.h>            /* memset, memcpy */
#include <simavr/avr_ioport.h> /* AVR_IOCTL_IOPORT_GETIRQ */
#include <simavr/avr_spi.h>    /* AVR_IOCTL_SPI_GETIRQ, SPI_IRQ_* */

enum {
  R_CANSTAT = 0x0E,
  R_CANCTRL = 0x0F,
  R_CNF3 = 0x28,
  R_CNF2 = 0x29,
  R_CNF1 = 0x2A,
  R_CANINTE = 0x2B,
  R_CANINTF = 0x2C,
  R_TEC = 0x1C,
  R_REC = 0x1D,
  R_EFLG = 0x2D,
  R_TXB0CTRL = 0x30,
  R_RXB0CTRL = 0x60,
  R_RXB1CTRL = 0x70
};

/* The harness drives PD2 (it keeps simavr's external-pin state in step). */
void (*mcp_sim_int_driver)(avr_t* avr, int level);
static void h_pin_hook(avr_t* avr, int level) {
  mcp_sim_int_driver(avr, level);
}

static void update_int(mcp_sim* m) {
  int level = (m->reg[R_CANINTE] & m->reg[R_CANINTF]) ? 0 : 1;
  if (level != m->int_level) {
    m->int_level = level;
    if (!level) m->last_int_fall = m->avr->cycle;
    h_pin_hook(m->avr, level);
  }
}

static void reset(mcp_sim* m) {
  memset(m->reg, 0, sizeof m->reg);
  m->reg[R_CANCTRL] = 0x87; /* REQOP = configuration, CLKEN, CLKPRE = 8 */
  m->reg[R_CANSTAT] = 0x80;
  update_int(m);
}

void mcp_sim_set_errors(mcp_sim* m, uint8_t tec, uint8_t rec, uint8_t eflg) {
  m->reg[R_TEC] = tec;
  m->reg[R_REC] = rec;
  m->reg[R_EFLG] = (uint8_t)((m->reg[R_EFLG] & 0xC0) | (eflg & 0x3F)); /* RXnOVR stay the chip's */
}

int mcp_sim_mode(const mcp_sim* m) {
  return m->reg[R_CANSTAT] >> 5;
}

/* Registers only writable in configuration mode: filters, masks, CNF1-3. */
static int locked(const mcp_sim* m, uint8_t a) {
  if (mcp_sim_mode(m) == 4) return 0;
  return a < 0x0C || (a >= 0x10 && a < 0x1C) || (a >= 0x20 && a < 0x28) ||
         (a >= R_CNF3 && a <= R_CNF1);
}

static void write_reg(mcp_sim* m, uint8_t a, uint8_t v) {
  a &= 0x7F;
  if (locked(m, a)) return;
  switch (a) {
    case R_CANSTAT:
    case R_CANSTAT + 0x10:
    case R_CANSTAT + 0x20:
    case R_CANSTAT + 0x30:
    case R_CANSTAT + 0x40:
    case R_CANSTAT + 0x50:
    case R_CANSTAT + 0x60:
    case R_CANSTAT + 0x70:
      return; /* read only (CANSTAT is mirrored at xE) */
    case R_CANCTRL:
      m->reg[a] = v;
      m->reg[R_CANSTAT] = (uint8_t)((m->reg[R_CANSTAT] & 0x1F) | (v & 0xE0)); /* mode at once */
      return;
    case R_EFLG:
      m->reg[a] = (uint8_t)(m->reg[a] & (v | 0x3F)); /* only RXnOVR are clearable */
      return;
    case R_TEC:
    case R_REC:
      return; /* read only: the chip's error counters (mcp_sim_set_errors) */
    default:
      m->reg[a] = v;
  }
  if (a == R_CANINTE || a == R_CANINTF) update_int(m);
}

static uint8_t read_reg(const mcp_sim* m, uint8_t a) {
  a &= 0x7F;
  if ((a & 0x0F) == 0x0E) return m->reg[R_CANSTAT];
  if ((a & 0x0F) == 0x0F) return m->reg[R_CANCTRL];
  return m->reg[a];
}

static uint8_t read_status(const mcp_sim* m) {
  uint8_t f = m->reg[R_CANINTF];
  return (uint8_t)((f & 0x01) | (f & 0x02) | ((m->reg[0x30] & 0x08) ? 0x04 : 0) |
                   ((f & 0x04) ? 0x08 : 0) | ((m->reg[0x40] & 0x08) ? 0x10 : 0) |
                   ((f & 0x08) ? 0x20 : 0) | ((m->reg[0x50] & 0x08) ? 0x40 : 0) |
                   ((f & 0x10) ? 0x80 : 0));
}

static uint8_t rx_status(const mcp_sim* m) {
  uint8_t f = m->reg[R_CANINTF] & 3;
  uint8_t filt = (f & 1) ? (m->reg[R_RXB0CTRL] & 1) : (f & 2) ? (m->reg[R_RXB1CTRL] & 7) : 0;
  return (uint8_t)((f << 6) | filt); /* standard data frames only */
}

static void transmit(mcp_sim* m, int n) {
  uint8_t* b = &m->reg[0x30 + 0x10 * n];
  mcp_tx* t;
  if (!(b[0] & 0x08)) return;
  if (m->ntx < MCP_SIM_TX_LOG) {
    t = &m->tx[m->ntx++];
    t->cycle = m->avr->cycle;
    t->id = (uint16_t)((b[1] << 3) | (b[2] >> 5));
    t->dlc = b[5] & 0x0F;
    memcpy(t->data, &b[6], 8);
  }
  b[0] = (uint8_t)(b[0] & ~0x08); /* sent at once: the harness is the only other node */
  m->reg[R_CANINTF] |= (uint8_t)(0x04 << n);
  update_int(m);
}

/* One byte from the AVR (MOSI); returns what the MCP2515 shifts out during it (MISO). */
static uint8_t spi_byte(mcp_sim* m, uint8_t in) {
  int k = m->nbyte++;
  ++m->spi_bytes;
  if (k == 0) {
    m->cmd = in;
    m->rx_read = 0;
    if (in == 0xC0) reset(m);
    if ((in & 0xF8) == 0x80) { /* RTS */
      int n;
      for (n = 0; n < 3; ++n) {
        if (in & (1 << n)) m->reg[0x30 + 0x10 * n] |= 0x08;
      }
      for (n = 0; n < 3; ++n) transmit(m, n);
    }
    if ((in & 0xF9) == 0x90) { /* READ RX BUFFER */
      int n = (in >> 2) & 1;
      m->addr = (uint8_t)(0x61 + 0x10 * n + ((in & 2) ? 5 : 0));
      m->rx_read = n + 1;
    }
    if ((in & 0xF8) == 0x40) { /* LOAD TX BUFFER */
      int abc = in & 7;
      m->addr = (uint8_t)(0x31 + 0x10 * (abc >> 1) + ((abc & 1) ? 5 : 0));
    }
    return 0xFF;
  }
  switch (m->cmd) {
    case 0x03: /* READ */
      if (k == 1) {
        m->addr = in;
        return 0xFF;
      }
      return read_reg(m, m->addr++);
    case 0x02: /* WRITE */
      if (k == 1) {
        m->addr = in;
      } else {
        write_reg(m, m->addr++, in);
      }
      return 0xFF;
    case 0x05: /* BIT MODIFY */
      if (k == 1) m->addr = in;
      if (k == 2) m->mask_byte = in;
      if (k == 3) {
        uint8_t a = m->addr & 0x7F;
        uint8_t v = (uint8_t)((read_reg(m, a) & ~m->mask_byte) | (in & m->mask_byte));
        if (a == R_EFLG) {
          m->reg[a] = v; /* BIT MODIFY is how the RXnOVR flags are cleared */
        } else {
          write_reg(m, a, v);
        }
      }
      return 0xFF;
    case 0xA0:
      return read_status(m);
    case 0xB0:
      return rx_status(m);
    default:
      if ((m->cmd & 0xF9) == 0x90) return m->reg[m->addr++ & 0x7F];
      if ((m->cmd & 0xF8) == 0x40) {
        m->reg[m->addr++ & 0x7F] = in;
        return 0xFF;
      }
      return 0xFF;
  }
}

static void on_spi(struct avr_irq_t* irq, uint32_t value, void* param) {
  mcp_sim* m = (mcp_sim*)param;
  uint8_t out;
  (void)irq;
  if (!m->cs) return;
  out = spi_byte(m, (uint8_t)value);
  avr_raise_irq(m->spi_in, out);
}

static void on_cs(struct avr_irq_t* irq, uint32_t value, void* param) {
  mcp_sim* m = (mcp_sim*)param;
  (void)irq;
  if (value) { /* deselect: a READ RX BUFFER releases the buffer now */
    if (m->cs && m->rx_read) {
      m->reg[R_CANINTF] = (uint8_t)(m->reg[R_CANINTF] & ~(m->rx_read == 1 ? 0x01 : 0x02));
      update_int(m);
    }
    m->cs = 0;
    m->rx_read = 0;
  } else {
    m->cs = 1;
    m->nbyte = 0;
  }
}

void mcp_sim_init(mcp_sim* m, avr_t* avr) {
  memset(m, 0, sizeof *m);
  m->avr = avr;
  m->spi_in = avr_io_getirq(avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_INPUT);
  m->int_pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_OUTPUT), on_spi, m);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 2), on_cs, m);
  m->int_level = 0;
  reset(m); /* power-on: INT high */
  m->int_level = -1;
  update_int(m);
}

static int match(const mcp_sim* m, uint8_t mask_reg, uint8_t filt_reg, uint16_t id) {
  uint16_t mask = (uint16_t)((m->reg[mask_reg] << 3) | (m->reg[mask_reg + 1] >> 5));
  uint16_t filt = (uint16_t)((m->reg[filt_reg] << 3) | (m->reg[filt_reg + 1] >> 5));
  if (m->reg[filt_reg + 1] & 0x08) return 0; /* EXIDE: extended frames only */
  return ((id ^ filt) & mask) == 0;
}

static void store(mcp_sim* m, int n, int filhit, uint16_t id, uint8_t dlc, const uint8_t* d) {
  uint8_t* b = &m->reg[0x60 + 0x10 * n];
  b[0] = (uint8_t)((b[0] & (n ? 0xF8 : 0xFE)) | filhit);
  b[1] = (uint8_t)(id >> 3);
  b[2] = (uint8_t)((id & 7) << 5);
  b[3] = 0;
  b[4] = 0;
  b[5] = dlc & 0x0F;
  memcpy(&b[6], d, 8);
  m->reg[R_CANINTF] |= (uint8_t)(1 << n);
}

int mcp_sim_receive(mcp_sim* m, uint16_t id, uint8_t dlc, const uint8_t* data) {
  int mode = mcp_sim_mode(m);
  int hit0 = -1, hit1 = -1, i;
  static const uint8_t f1[4] = {0x08, 0x10, 0x14, 0x18};
  ++m->received;
  if (mode != 0 && mode != 3) return 0; /* configuration/sleep: not on the bus */
  if (((m->reg[R_RXB0CTRL] >> 5) & 3) == 3) hit0 = 0;
  if (match(m, 0x20, 0x00, id))
    hit0 = 0;
  else if (match(m, 0x20, 0x04, id))
    hit0 = 1;
  for (i = 0; i < 4 && hit1 < 0; ++i) {
    if (match(m, 0x24, f1[i], id)) hit1 = i + 2;
  }
  if (((m->reg[R_RXB1CTRL] >> 5) & 3) == 3 && hit1 < 0) hit1 = 2;
  if (hit0 >= 0) {
    if (!(m->reg[R_CANINTF] & 1)) {
      store(m, 0, hit0, id, dlc, data);
    } else if (m->reg[R_RXB0CTRL] & 0x04) { /* BUKT: roll over into RXB1 */
      if (!(m->reg[R_CANINTF] & 2)) {
        store(m, 1, hit0, id, dlc, data);
      } else {
        m->reg[R_EFLG] |= 0x80;
        ++m->overflows;
        update_int(m);
        return -1;
      }
    } else {
      m->reg[R_EFLG] |= 0x40;
      ++m->overflows;
      return -1;
    }
  } else if (hit1 >= 0) {
    if (!(m->reg[R_CANINTF] & 2)) {
      store(m, 1, hit1, id, dlc, data);
    } else {
      m->reg[R_EFLG] |= 0x80;
      ++m->overflows;
      return -1;
    }
  } else {
    ++m->filtered;
    return 0;
  }
  ++m->accepted;
  update_int(m);
  return 1;
}
