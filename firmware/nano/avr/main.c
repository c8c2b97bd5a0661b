/* Nano module firmware: wires the MCP2515, encoder, DRV8871, timer and EEPROM to pa_module. */
/*
 * Receive path: the INT0 interrupt (mcp2515.c) copies frames from the MCP2515, with interrupts
 * enabled (the encoder and the timer must not wait). A term frame that finds the RAM ring empty
 * is evaluated and accumulated right there (pa_mcp_on_term: no main-loop pickup); every other
 * frame, and a term behind one, goes into the ring, and the main loop hands each to
 * pa_core_handle() (decode, evaluate, accumulate), a batch at a time so the control tick still
 * runs on a saturated bus. Control
 * path (every 16 ms): snapshot (pa_module_sync), PID and the rest in pa_module_tick(), then
 * drive the motor and send what it asked for.
 */
#include <avr/interrupt.h>        /* ISR, sei, cli */
#include <avr/io.h>               /* ports, EICRA, EIMSK */
#include <avr/boot.h>             /* boot_signature_byte_get: the chip's lot/wafer/position bytes */
#include "board.h"                /* pins */
#include "can_setup.h"            /* pa_can_timing_for, pa_can_filters_for */
#include "config.h"               /* pa_nano_cfg, pa_cfg_* */
#include "eeprom_store.h"         /* pa_ee_* */
#include "encoder.h"              /* pa_enc_* */
#include "mcp2515.h"              /* pa_mcp_* */
#include "module.h"               /* pa_module, pa_module_* */
#include "motor.h"                /* pa_motor_* */
#include "pinarray/module_core.h" /* pa_core_handle */
#include "spi.h"                  /* pa_spi_init */
#include "tick.h"                 /* pa_tick_* */

pa_module g_mod;

/* Where the simavr harness (tests/firmware/simavr) finds what it checks: it reads these
 * addresses by symbol instead of guessing the AVR struct layout. */
__attribute__((used)) const void* const pa_probe[7] = {&g_mod.core.acc,
                                                       &g_mod.core.rx_overflows,
                                                       &g_mod.core.rejects,
                                                       &g_mod.core.frames,
                                                       (const void*)&pa_enc_counter,
                                                       &g_mod.core.shown,
                                                       (const void*)&pa_mcp_rx_hwm};

/* Frames handled per main-loop pass before the switches and the tick get a look: a backlog
 * (after a tick, or a burst of slow forms) drains without the loop's overhead per frame. */
#define PA_RX_BATCH 8u

static void rx_frames(void) {
  uint8_t n;
  const pa_frame* fr;
  for (n = 0; n < PA_RX_BATCH && (fr = pa_mcp_rx_peek()) != 0; ++n) {
    uint8_t act = pa_core_handle(&g_mod.core, fr); /* pa_module_rx(), without its call */
    g_mod.pending |= act;
    /* E-stop: brake now, not at the next 16 ms tick (which keeps braking from then on). */
    if ((act & PA_ACT_MOTOR) && (g_mod.core.flags & PA_FLAG_ESTOP)) pa_motor_set(0, 1);
    PINC = _BV(PA_TRACE_FRAME_BIT); /* writing PINx toggles: one edge per accumulated frame */
    pa_mcp_rx_pop();
  }
}

/* A term taken in the receive interrupt (mcp2515.c, only while the ring is empty, so in bus
 * order with the ring's frames). While the ring is empty the main loop does not touch the
 * core's accumulator, display and counters; the control side reads them only in
 * pa_module_sync(), with interrupts off (below). A term never sets PA_ACT_MOTOR: e-stops and
 * every other frame still go through the ring to rx_frames(). */
void pa_mcp_on_term(const pa_frame* fr) {
  g_mod.pending |= pa_core_handle(&g_mod.core, fr);
  PINC = _BV(PA_TRACE_FRAME_BIT);
}

/* A factory id for a blank EEPROM: FNV-1a over the signature row's serial bytes 0x0E..0x17
 * (lot, wafer, die position), distinct per chip in practice; CFG_ASSIGN matches on it. */
static uint32_t chip_uid(void) {
  uint32_t h = 2166136261u;
  uint8_t a;
  for (a = 0x0E; a <= 0x17; ++a) {
    h ^= boot_signature_byte_get(a);
    h *= 16777619u;
  }
  return h;
}

static uint8_t lim_lo(void) {
  return (uint8_t) !(PA_LIM_PIN & _BV(PA_LIM_LO_BIT));
}
static uint8_t lim_hi(void) {
  return (uint8_t) !(PA_LIM_PIN & _BV(PA_LIM_HI_BIT));
}

static void can_start(const pa_nano_cfg* cfg) {
  pa_can_timing t;
  pa_can_filters f;
  if (pa_can_timing_for(cfg->xtal_mhz, cfg->can_kbps, &t) < 0) {
    (void)pa_can_timing_for(16, 1000, &t);
  }
  pa_can_filters_for(cfg->node, &f);
  while (pa_mcp_init(&t, &f) != 0) {
    /* No controller answering: keep the motor off and retry; nothing works without CAN. */
  }
}

int main(void) {
  static pa_nano_cfg cfg;
  static uint8_t img[PA_CFG_SIZE];
  pa_module_out out;
  pa_module_in in = {0};

  DDRC |= _BV(PA_TRACE_FRAME_BIT) | _BV(PA_TRACE_ISR_BIT);
  DDRC &= (uint8_t) ~(_BV(PA_LIM_LO_BIT) | _BV(PA_LIM_HI_BIT));
  PORTC |= _BV(PA_LIM_LO_BIT) | _BV(PA_LIM_HI_BIT); /* switches close to ground */
  DDRD &= (uint8_t)~_BV(PD2);
  PORTD |= _BV(PD2); /* MCP2515 INT is open drain on some boards */

  pa_motor_init();
  pa_ee_read(img);
  if (pa_cfg_unpack(img, &cfg) != 0) pa_cfg_defaults(&cfg, chip_uid());
  pa_module_init(&g_mod, &cfg);
  pa_enc_init();
  pa_tick_init();
  pa_spi_init();
  can_start(&cfg);

  EICRA = _BV(ISC01); /* INT0 on the falling edge; pa_mcp_poll() covers a frame already waiting */
  EIFR = _BV(INTF0);
  EIMSK = _BV(INT0);
  sei();

  for (;;) {
    rx_frames();
    in.lim_lo = lim_lo();
    in.lim_hi = lim_hi();
    pa_motor_guard(in.lim_lo, in.lim_hi);
    pa_mcp_poll();
    (void)pa_ee_pump();
    if (!pa_tick_take()) continue;

    {
      uint8_t n = pa_mcp_take_overflows();
      uint16_t ov = (uint16_t)(g_mod.core.rx_overflows + n);
      g_mod.core.rx_overflows = (uint8_t)(ov > 255u ? 255u : ov); /* saturating, as in FEEDBACK */
      /* STATS: the 16-bit total, saturating too */
      in.rx_overflows = (uint16_t)(in.rx_overflows > 0xFFFFu - n ? 0xFFFFu : in.rx_overflows + n);
    }
    in.enc = pa_enc_count();
    in.lo_hit = pa_enc_take_lo_hit(&in.lo_hit_enc);
    cli(); /* terms are accumulated in the receive interrupt too: one consistent snapshot */
    pa_module_sync(&g_mod);
    sei();
    pa_module_tick(&g_mod, &in, &out);
    pa_motor_set(out.pwm, out.brake);
    if (out.refilter) {
      pa_can_filters f;
      pa_can_filters_for(g_mod.cfg.node, &f);
      (void)pa_mcp_set_filters(&f);
    }
    if (out.save) {
      pa_module_cfg(&g_mod, &cfg);
      pa_cfg_pack(&cfg, img);
      pa_ee_start(img);
    }
    if (out.tx) {
      pa_frame fr;
      uint8_t b;
      for (b = PA_TX_FEEDBACK; b <= PA_TX_STATS; b = (uint8_t)(b << 1)) {
        if ((out.tx & b) && pa_module_frame(&g_mod, b, &fr) == 0) (void)pa_mcp_send(&fr);
      }
      /* Once a second, after HEARTBEAT: the error registers, for the next tick's STATS. */
      if (out.tx & PA_TX_HEARTBEAT) pa_mcp_read_errors(&in.tec, &in.rec, &in.eflg);
    }
  }
}
