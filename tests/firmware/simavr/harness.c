/* simavr harness core: load the .elf, step it, deliver frames, drive pins, time functions. */
#include "harness.h"           /* harness, h_* */
#include <stdio.h>             /* fprintf, printf */
#include <stdlib.h>            /* getenv */
#include <string.h>            /* strcmp, memset */
#include <simavr/avr_eeprom.h> /* AVR_IOCTL_EEPROM_SET */
#include <simavr/avr_extint.h> /* avr_extint_set_strict_lvl_trig */
#include <simavr/avr_ioport.h> /* AVR_IOCTL_IOPORT_GETIRQ */
#include <simavr/avr_spi.h>    /* avr_spi_t: clock-accurate SPI timing below */

#define DATA_OFS 0x800000u
#define R_SPL 0x5D
#define R_SPH 0x5E
#define R_PORTD 0x2B
#define R_TCCR0A 0x44
#define R_OCR0A 0x47
#define R_OCR0B 0x48
#define VECTORS_END 0x68 /* 26 vectors x 4 bytes on the ATmega328P */

static void no_sleep(avr_t* avr, avr_cycle_count_t how_long) {
  (void)avr;
  (void)how_long; /* simulated time only: never wait in real time */
}

static void on_trace(struct avr_irq_t* irq, uint32_t value, void* param) {
  harness* h = (harness*)param;
  (void)irq;
  (void)value;
  if (h->ndone < H_MAX_FRAMES) h->done_at[h->ndone] = h->avr->cycle;
  ++h->ndone;
}

/*
 * SPI timing. Debian's simavr 1.6 completes every SPI byte after a fixed 100 us ("should be
 * speed dependent" in its avr_spi.c), 100 times slower than the firmware's F_CPU/2 clock,
 * which would make every cycle count of the receive path meaningless. The harness installs
 * the clock-accurate behaviour of simavr 1.7 on SPDR: SPIF and the byte on MOSI after
 * 8 x the SCK divider (16 cycles at F_CPU/2).
 */
static avr_cycle_count_t spi_done(avr_t* avr, avr_cycle_count_t when, void* param) {
  avr_spi_t* p = (avr_spi_t*)param;
  (void)when;
  if (avr_regbit_get(avr, p->spe) && avr_regbit_get(avr, p->mstr)) {
    avr_raise_interrupt(avr, &p->spi);
    avr_raise_irq(p->io.irq + SPI_IRQ_OUTPUT, avr->data[p->r_spdr]);
  }
  return 0;
}

/* SPDR writes while a transfer is still on the wire (the AVR's WCOL: the byte is lost on real
 * silicon). The timed drain must never cause one; the tests check h_spi_collisions() == 0. */
static uint32_t spi_wcol;
static avr_cycle_count_t spi_busy_until;
uint32_t h_spi_collisions(void) {
  return spi_wcol;
}

static void spi_write(avr_t* avr, avr_io_addr_t addr, uint8_t v, void* param) {
  static const uint8_t div[4] = {4, 16, 64, 128};
  avr_spi_t* p = (avr_spi_t*)param;
  uint32_t d = div[avr->data[p->r_spcr] & 3];
  if (avr_regbit_get(avr, p->spr[2])) d >>= 1; /* SPI2X */
  if (avr->cycle < spi_busy_until) ++spi_wcol;
  spi_busy_until = avr->cycle + d * 8;
  avr_regbit_clear(avr, p->spi.raised);
  avr_core_watch_write(avr, addr, v);
  avr_cycle_timer_register(avr, d * 8, spi_done, p);
}

static void fix_spi_timing(avr_t* avr) {
  const int a = AVR_DATA_TO_IO(0x4E); /* SPDR */
  avr->io[a].w.c = spi_write;         /* param stays simavr's avr_spi_t */
}

uint32_t h_sym(const harness* h, const char* name) {
  uint32_t i;
  for (i = 0; i < h->fw.symbolcount; ++i) {
    if (!strcmp(h->fw.symbol[i]->symbol, name)) return h->fw.symbol[i]->addr;
  }
  fprintf(stderr, "symbol %s not in the .elf\n", name);
  return 0;
}

/* Pins the harness drives, per port: PC0-PC3 (encoder, switches), PD2 (MCP2515 INT). simavr
 * re-asserts an input's pull-up level on every write to its PORT register (the trace pins on
 * PORTC, the bridge on PORTD) unless the pin is declared externally driven, so the harness
 * keeps the declaration in step with the level it drives. */
static uint8_t ext_c, ext_d;

static void pin(harness* h, char port, int bit, int v) {
  avr_ioport_external_t e;
  uint8_t* ext = port == 'C' ? &ext_c : &ext_d;
  *ext = (uint8_t)(v ? (*ext | (1u << bit)) : (*ext & ~(1u << bit)));
  e.name = (unsigned)port;
  e.mask = port == 'C' ? 0x0Fu : 0x04u;
  e.value = *ext;
  avr_ioctl(h->avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(port), &e);
  avr_raise_irq(avr_io_getirq(h->avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit), (uint32_t)v);
}

void h_pin(harness* h, char port, int bit, int v) {
  pin(h, port, bit, v);
}

static harness* g_h;
static void drive_int(avr_t* avr, int level) {
  (void)avr;
  pin(g_h, 'D', 2, level);
}

static const int quad[4] = {0, 1, 3, 2}; /* B:A states for count & 3 */

void h_set_enc(harness* h, int32_t count) {
  int s;
  if (count == h->enc_count) return;
  h->enc_count = count;
  s = quad[count & 3];
  pin(h, 'C', 0, s & 1);
  pin(h, 'C', 1, (s >> 1) & 1);
}

void h_set_limits(harness* h, int lo, int hi) {
  if (lo != h->lim_lo) pin(h, 'C', 2, !lo); /* pressed = low */
  if (hi != h->lim_hi) pin(h, 'C', 3, !hi);
  h->lim_lo = lo;
  h->lim_hi = hi;
}

int h_init(harness* h, const char* elf, const uint8_t* eeprom, int eesize) {
  memset(h, 0, sizeof *h);
  if (elf_read_firmware(elf, &h->fw) != 0) {
    fprintf(stderr, "cannot read %s\n", elf);
    return -1;
  }
  h->avr = avr_make_mcu_by_name("atmega328p");
  if (!h->avr) return -1;
  avr_init(h->avr);
  h->avr->frequency = 16000000;
  h->avr->sleep = no_sleep;
  h->avr->log = 0;
  avr_load_firmware(h->avr, &h->fw);
  if (eeprom) {
    avr_eeprom_desc_t d;
    d.ee = (uint8_t*)eeprom;
    d.offset = 0;
    d.size = (uint32_t)eesize;
    avr_ioctl(h->avr, AVR_IOCTL_EEPROM_SET, &d);
  }
  /* INT0 in low-level mode fires for as long as the pin is low, as on the chip. */
  avr_extint_set_strict_lvl_trig(h->avr, 0, 1);
  fix_spi_timing(h->avr);
  g_h = h;
  mcp_sim_int_driver = drive_int;
  mcp_sim_init(&h->mcp, h->avr);
  avr_irq_register_notify(avr_io_getirq(h->avr, AVR_IOCTL_IOPORT_GETIRQ('C'), 4), on_trace, h);
  /* Switches open (pull-up high), encoder at count 0. */
  h->lim_lo = h->lim_hi = -1;
  h_set_limits(h, 0, 0);
  h->enc_count = 1;
  h_set_enc(h, 0);
  h->probe = h_sym(h, "pa_probe") - DATA_OFS;
  h->end_bss = h_sym(h, "_end") - DATA_OFS;
  return h->probe ? 0 : -1;
}

static uint16_t sp(const avr_t* avr) {
  return (uint16_t)(avr->data[R_SPL] | (avr->data[R_SPH] << 8));
}

int h_track(harness* h, const char* fn_name) {
  h_fn* f;
  if (h->nfn >= H_MAX_FN) return -1;
  f = &h->fn[h->nfn];
  memset(f, 0, sizeof *f);
  f->addr = h_sym(h, fn_name);
  f->min = (uint64_t)-1;
  return h->nfn++;
}

static void motor_step(harness* h) {
  int brake;
  double duty = h_duty(h, &brake);
  int32_t target, c;
  pa_mm_step(&h->mm, duty, brake, 10e-6);
  h_set_limits(h, pa_mm_lim_lo(&h->mm), pa_mm_lim_hi(&h->mm));
  target = pa_mm_count(&h->mm);
  /* At most one count per 10 us step at full speed (14 per ms at CPR 280); walk the states. */
  for (c = h->enc_count; c != target; c += (target > c) ? 1 : -1)
    h_set_enc(h, c + (target > c ? 1 : -1));
}

static void events(harness* h) {
  avr_t* avr = h->avr;
  while (h->qi < h->qn && avr->cycle >= h->at[h->qi]) {
    const pa_frame* f = &h->q[h->qi];
    int was_low = h->mcp.int_level == 0;
    int r = mcp_sim_receive(&h->mcp, f->id, f->dlc, f->data);
    if (r < 0 && getenv("PA_SIM_DEBUG"))
      printf("  overflow: frame %d at cycle %llu, pc 0x%x, ring hwm %u\n", h->qi,
             (unsigned long long)avr->cycle, avr->pc * 1u, h_rx_hwm(h));
    h->rx_result[h->qi] = (int8_t)r;
    h->int_at[h->qi] = was_low ? avr->cycle : h->mcp.last_int_fall;
    ++h->qi;
  }
  if (h->motor_on && avr->cycle >= h->next_motor) {
    motor_step(h);
    h->next_motor += 160; /* 10 us */
  }
  if (h->enc_const && (double)avr->cycle >= h->enc_next) {
    h_set_enc(h, h->enc_count + 1);
    h->enc_next += h->enc_period;
  }
}

void h_run_until(harness* h, uint64_t cycle) {
  avr_t* avr = h->avr;
  while (avr->cycle < cycle) {
    int i;
    events(h);
    for (i = 0; i < h->nfn; ++i) {
      h_fn* f = &h->fn[i];
      if (!f->active) {
        if (avr->pc == f->addr) {
          f->active = 1;
          f->sp0 = sp(avr);
          f->t0 = avr->cycle;
          f->polluted = 0;
        }
      } else if (avr->pc < VECTORS_END) {
        f->polluted = 1;
      }
    }
    {
      uint32_t pc0 = avr->pc;
      uint64_t c0 = avr->cycle;
      avr_run(avr);
      if (h->on_step) h->on_step(h, pc0, avr->cycle - c0);
    }
    for (i = 0; i < h->nfn; ++i) {
      h_fn* f = &h->fn[i];
      if (f->active && sp(avr) > f->sp0) { /* returned */
        f->active = 0;
        f->last = avr->cycle - f->t0;
        if (!f->polluted) {
          if (f->last < f->min) f->min = f->last;
          if (f->last > f->max) f->max = f->last;
          f->sum += f->last;
          ++f->n;
        }
      }
    }
    if (avr->state == cpu_Crashed || avr->state == cpu_Done) {
      fprintf(stderr, "firmware stopped (state %d) at pc 0x%x\n", avr->state, avr->pc);
      return;
    }
  }
}

void h_run_ms(harness* h, double ms) {
  h_run_until(h, h->avr->cycle + (uint64_t)(ms * 16000.0));
}

void h_queue(harness* h, const pa_frame* f, uint64_t cycle) {
  if (h->qn >= H_MAX_FRAMES) return;
  h->q[h->qn] = *f;
  h->at[h->qn] = cycle;
  ++h->qn;
}

int h_send(harness* h, const pa_frame* f, double timeout_ms) {
  int before = h->ndone;
  uint64_t end = h->avr->cycle + (uint64_t)(timeout_ms * 16000.0);
  h_queue(h, f, h->avr->cycle);
  while (h->ndone == before && h->avr->cycle < end) h_run_until(h, h->avr->cycle + 64);
  return h->ndone > before ? 0 : -1;
}

static uint16_t probe_ptr(const harness* h, int i) {
  const uint8_t* d = h->avr->data + h->probe + 2 * i;
  return (uint16_t)(d[0] | (d[1] << 8));
}
static uint32_t rd32(const harness* h, uint16_t a) {
  const uint8_t* d = h->avr->data + a;
  return (uint32_t)d[0] | ((uint32_t)d[1] << 8) | ((uint32_t)d[2] << 16) | ((uint32_t)d[3] << 24);
}
int32_t h_acc(const harness* h) {
  return (int32_t)rd32(h, probe_ptr(h, 0));
}
uint8_t h_rx_overflows(const harness* h) {
  return h->avr->data[probe_ptr(h, 1)];
}
uint16_t h_rejects(const harness* h) {
  const uint16_t a = probe_ptr(h, 2);
  return (uint16_t)(h->avr->data[a] | h->avr->data[a + 1] << 8); /* little-endian uint16_t */
}
int32_t h_fw_enc(const harness* h) {
  return (int32_t)rd32(h, probe_ptr(h, 4));
}
uint8_t h_rx_hwm(const harness* h) {
  return h->avr->data[probe_ptr(h, 6)];
}

double h_duty(const harness* h, int* brake) {
  const uint8_t* d = h->avr->data;
  uint8_t tccr = d[R_TCCR0A], port = d[R_PORTD];
  int in1_pwm = (tccr & 0x80) != 0, in2_pwm = (tccr & 0x20) != 0;
  int in1_hi = !in1_pwm && (port & 0x40), in2_hi = !in2_pwm && (port & 0x20);
  *brake = in1_hi && in2_hi;
  if (*brake) return 0;
  if (in1_pwm && !in2_pwm && !in2_hi) return (d[R_OCR0A] + 1) / 256.0; /* fast PWM: OCR+1 */
  if (in2_pwm && !in1_pwm && !in1_hi) return -(d[R_OCR0B] + 1) / 256.0;
  return 0;
}

int h_stack_used(const harness* h) {
  uint32_t a = h->end_bss, top = 0x8FF; /* RAMEND */
  while (a <= top && h->avr->data[a] == 0xC5) ++a;
  return (int)(top + 1 - a);
}
