/* simavr tests of the real Nano firmware: boot/setup, control frames in closed loop with the
 * actuator model, per-form cycle counts, a saturated 1 Mbit/s stream, encoder at full speed. */
#include <math.h>                 /* fabs */
#include <stdio.h>                /* printf */
#include <stdlib.h>               /* atoi, strtod */
#include <string.h>               /* strcmp */
#include "can_bits.h"             /* can_frame_bits */
#include "can_setup.h"            /* pa_can_timing_for, pa_can_filters_for */
#include "config.h"               /* pa_nano_cfg, pa_cfg_pack */
#include "harness.h"              /* harness, h_* */
#include "pinarray/module_core.h" /* pa_core: the host prediction */
#include "pinarray/term_eval.h"   /* pa_geom */

static int failures;
#define CHECK(cond, ...)                          \
  do {                                            \
    if (!(cond)) {                                \
      ++failures;                                 \
      printf("FAIL %s:%d: ", __FILE__, __LINE__); \
      printf(__VA_ARGS__);                        \
      printf("\n");                               \
    }                                             \
  } while (0)

static const char* g_elf;
static int g_cpr = 280;

static pa_frame enc(const pa_msg* m) {
  pa_frame f;
  pa_encode(m, &f, 0);
  return f;
}
static pa_msg msg(uint8_t kind, uint8_t node) {
  pa_msg m;
  memset(&m, 0, sizeof m);
  m.kind = kind;
  m.node = node;
  return m;
}
static pa_frame control(uint8_t op, uint8_t node, uint8_t b1) {
  pa_frame f;
  memset(&f, 0, sizeof f);
  f.id = PA_ID(PA_FC_CONTROL, node);
  f.dlc = 8;
  f.data[0] = op;
  f.data[1] = b1;
  return f;
}

/* EEPROM image: node 1 at (x, y) of cols x rows, level 0 (hu = height above the switch). */
static void eeprom_for(uint8_t* img, uint8_t x, uint8_t y, uint8_t cols, uint8_t rows) {
  pa_nano_cfg c;
  pa_cfg_defaults(&c, 0xA5A5F00Du);
  c.node = 1;
  c.col = x;
  c.row = y;
  c.cols_m1 = (uint8_t)(cols - 1);
  c.rows_m1 = (uint8_t)(rows - 1);
  c.level = 0;
  c.cpr = (uint16_t)g_cpr;
  pa_cfg_pack(&c, img);
}

static int boot(harness* h, int with_eeprom) {
  uint8_t img[PA_CFG_SIZE];
  eeprom_for(img, 1, 2, 4, 4);
  if (h_init(h, g_elf, with_eeprom ? img : 0, PA_CFG_SIZE) != 0) return -1;
  h_run_ms(h, 30); /* reset, EEPROM, MCP2515 setup */
  return 0;
}

/* Frames the firmware sent of a kind, since index from. */
static int find_tx(const harness* h, uint32_t from, uint8_t kind, pa_msg* out) {
  uint32_t i;
  int last = -1;
  for (i = from; i < h->mcp.ntx; ++i) {
    pa_frame f;
    pa_msg m;
    f.id = h->mcp.tx[i].id;
    f.dlc = h->mcp.tx[i].dlc;
    memcpy(f.data, h->mcp.tx[i].data, 8);
    if (pa_decode(&f, &m) == PA_OK && m.kind == kind) {
      *out = m;
      last = (int)i;
    }
  }
  return last;
}

static harness H; /* large: static */

/* --- boot: MCP2515 set up from the layout, heartbeat ------------------------------------ */
static void test_boot(void) {
  harness* h = &H;
  pa_can_timing t;
  pa_can_filters f;
  pa_msg m;
  int i;
  CHECK(boot(h, 0) == 0, "boot");
  pa_can_timing_for(16, 1000, &t);
  CHECK(h->mcp.reg[0x2A] == t.cnf1 && h->mcp.reg[0x29] == t.cnf2 && h->mcp.reg[0x28] == t.cnf3,
        "CNF1-3 %02x %02x %02x", h->mcp.reg[0x2A], h->mcp.reg[0x29], h->mcp.reg[0x28]);
  CHECK(mcp_sim_mode(&h->mcp) == 0, "normal mode, got %d", mcp_sim_mode(&h->mcp));
  CHECK(h->mcp.reg[0x2B] == 0x03, "CANINTE RX0IE|RX1IE, got %02x", h->mcp.reg[0x2B]);
  CHECK(h->mcp.reg[0x60] & 0x04, "RXB0 BUKT");
  pa_can_filters_for(127, &f); /* blank EEPROM: unassigned node 127 */
  /* Filters as registers. */
  {
    static const uint8_t regs[8] = {0x20, 0x24, 0x00, 0x04, 0x08, 0x10, 0x14, 0x18};
    uint16_t want[8];
    want[0] = f.mask[0];
    want[1] = f.mask[1];
    for (i = 0; i < 6; ++i) want[2 + i] = f.filt[i];
    for (i = 0; i < 8; ++i) {
      uint16_t got = (uint16_t)((h->mcp.reg[regs[i]] << 3) | (h->mcp.reg[regs[i] + 1] >> 5));
      CHECK(got == want[i], "filter/mask %d: %03x want %03x", i, got, want[i]);
    }
  }
  h_run_ms(h, 1100);
  CHECK(find_tx(h, 0, PA_K_HEARTBEAT, &m) >= 0, "no heartbeat within 1.1 s");
  CHECK(m.f[PA_HEARTBEAT_VERSION] == PA_PROTOCOL_VERSION, "version");
  CHECK((uint32_t)m.f[PA_HEARTBEAT_LAYOUT_HASH] == PA_LAYOUT_HASH, "layout hash");
  CHECK(m.node == 127, "heartbeat from node %d", m.node);
  /* Identify: answered with a uid from the chip (blank EEPROM). */
  {
    pa_frame id = control(9, 0, 0);
    uint32_t n0 = h->mcp.ntx;
    int r = h_send(h, &id, 5);
    h_run_ms(h, 40);
    CHECK(find_tx(h, n0, PA_K_IDENT, &m) >= 0,
          "no IDENT (accumulated %d, ntx %u->%u, rx %u acc %u filt %u intf %02x int %d spi %u)", r,
          n0, h->mcp.ntx, h->mcp.received, h->mcp.accepted, h->mcp.filtered, h->mcp.reg[0x2C],
          h->mcp.int_level, h->mcp.spi_bytes);
  }
}

/* --- stats: the MCP2515's error registers reach the bus one tick after each heartbeat ----- */
static void test_stats(void) {
  harness* h = &H;
  pa_msg hb, st;
  pa_frame bad = control(99, 127, 0); /* unknown opcode to this node: one reject */
  int ihb, ist;
  CHECK(boot(h, 0) == 0, "boot");
  mcp_sim_set_errors(&h->mcp, 97, 131, 0x15); /* EWARN | TXWAR | TXEP */
  CHECK(h_send(h, &bad, 5) >= 0, "bad frame not taken");
  h_run_ms(h, 1100);
  ihb = find_tx(h, 0, PA_K_HEARTBEAT, &hb);
  ist = find_tx(h, 0, PA_K_STATS, &st);
  CHECK(ihb >= 0 && ist > ihb, "STATS after HEARTBEAT: heartbeat #%d stats #%d", ihb, ist);
  if (ist > ihb && ihb >= 0) {
    const uint64_t dt = h->mcp.tx[ist].cycle - h->mcp.tx[ihb].cycle;
    printf("STATS %llu cycles after HEARTBEAT\n", (unsigned long long)dt);
    CHECK(dt <= 2u * 16u * 16000u, "STATS %llu cycles after HEARTBEAT, want the next tick",
          (unsigned long long)dt);
    CHECK(st.node == 127, "stats from node %d", st.node);
    CHECK(st.f[PA_STATS_TEC] == 97, "TEC %ld", (long)st.f[PA_STATS_TEC]);
    CHECK(st.f[PA_STATS_REC] == 131, "REC %ld", (long)st.f[PA_STATS_REC]);
    CHECK(st.f[PA_STATS_EFLG] == 0x15, "EFLG %02lx", (long)st.f[PA_STATS_EFLG]);
    CHECK(st.f[PA_STATS_RX_OVERFLOWS] == 0, "RX_OVERFLOWS %ld", (long)st.f[PA_STATS_RX_OVERFLOWS]);
    CHECK(st.f[PA_STATS_REJECTS] == 1, "REJECTS %ld", (long)st.f[PA_STATS_REJECTS]);
    CHECK(st.f[PA_STATS_SEQ] == 0, "SEQ %ld", (long)st.f[PA_STATS_SEQ]);
  }
  /* The next second reads the registers again. */
  mcp_sim_set_errors(&h->mcp, 0, 5, 0x00);
  h_run_ms(h, 1000);
  CHECK(find_tx(h, (uint32_t)ist + 1u, PA_K_STATS, &st) > ist, "no second STATS");
  CHECK(st.f[PA_STATS_TEC] == 0 && st.f[PA_STATS_REC] == 5 && st.f[PA_STATS_EFLG] == 0,
        "second STATS %ld %ld %02lx", (long)st.f[PA_STATS_TEC], (long)st.f[PA_STATS_REC],
        (long)st.f[PA_STATS_EFLG]);
  CHECK(st.f[PA_STATS_SEQ] == 1, "second SEQ %ld", (long)st.f[PA_STATS_SEQ]);
}

/* --- closed loop: enable, home, step, feedback, e-stop ----------------------------------- */
static void test_control(void) {
  harness* h = &H;
  pa_msg m;
  pa_frame f;
  uint32_t n0;
  int brake;
  double t;
  CHECK(boot(h, 1) == 0, "boot");
  h->motor_on = 1;
  pa_mm_init(&h->mm, g_cpr, 8.0); /* 20 mm up */
  h->mm.enc_offset = 0;
  h->mm.enc_offset = h->enc_count - pa_mm_count(&h->mm); /* the pins show the model's count */
  h->next_motor = h->avr->cycle;
  f = control(4, 1, 0); /* ENABLE */
  CHECK(h_send(h, &f, 5) == 0, "enable not accumulated");
  f = control(3, 0, 0); /* HOME (to all) */
  h_send(h, &f, 5);
  h_run_ms(h, 40);
  CHECK(h_duty(h, &brake) < -0.3, "homing drives down, duty %.2f", h_duty(h, &brake));
  for (t = 0; t < 3000 && !pa_mm_lim_lo(&h->mm); t += 10) h_run_ms(h, 10);
  CHECK(pa_mm_lim_lo(&h->mm), "lower switch reached");
  h_run_ms(h, 100);
  f = control(7, 1, 0); /* FEEDBACK once */
  n0 = h->mcp.ntx;
  h_send(h, &f, 5);
  h_run_ms(h, 40);
  CHECK(find_tx(h, n0, PA_K_FEEDBACK, &m) >= 0, "no feedback");
  CHECK(m.f[PA_FEEDBACK_FLAGS] & PA_FLAG_HOMED, "homed flag, flags %02x", m.f[PA_FEEDBACK_FLAGS]);
  /* Sequential setpoint: 35 mm. */
  m = msg(PA_K_SETPOINT, 1);
  m.f[PA_SETPOINT_VALUE] = 32768;
  f = enc(&m);
  h_send(h, &f, 5);
  {
    uint64_t t0 = h->avr->cycle;
    double settled = -1;
    while (h->avr->cycle - t0 < 16000ull * 1000) {
      h_run_ms(h, 1);
      if (getenv("PA_SIM_DEBUG") && ((h->avr->cycle - t0) / 16000) % 50 == 0) {
        int b;
        printf("  t %llu ms: %.3f mm duty %.2f fw enc %ld pins %ld\n",
               (unsigned long long)((h->avr->cycle - t0) / 16000), pa_mm_mm(&h->mm), h_duty(h, &b),
               (long)h_fw_enc(h), (long)h->enc_count);
      }
      if (fabs(pa_mm_mm(&h->mm) - 35.0) > 0.1)
        settled = -1;
      else if (settled < 0)
        settled = (double)(h->avr->cycle - t0) / 16000.0;
    }
    printf("simavr closed loop: 35 mm step within 0.1 mm after %.0f ms, at %.3f mm\n", settled,
           pa_mm_mm(&h->mm));
    CHECK(settled >= 0 && settled <= 450, "35 mm step settled after %.0f ms", settled);
  }
  f = control(7, 1, 0);
  n0 = h->mcp.ntx;
  h_send(h, &f, 5);
  h_run_ms(h, 40);
  CHECK(find_tx(h, n0, PA_K_FEEDBACK, &m) >= 0, "no feedback");
  CHECK(abs(m.f[PA_FEEDBACK_POSITION] - 32768) <= 94, "feedback position %d",
        m.f[PA_FEEDBACK_POSITION]);
  CHECK(m.f[PA_FEEDBACK_TARGET] == 32768, "feedback target %d", m.f[PA_FEEDBACK_TARGET]);
  /* Periodic feedback: every 50 ms. */
  f = control(7, 1, 5);
  n0 = h->mcp.ntx;
  h_send(h, &f, 5);
  h_run_ms(h, 500);
  {
    uint32_t i, nfb = 0;
    for (i = n0; i < h->mcp.ntx; ++i) nfb += PA_ID_FC(h->mcp.tx[i].id) == PA_FC_FEEDBACK;
    CHECK(nfb >= 9 && nfb <= 11, "%u feedback frames in 500 ms at 50 ms", nfb);
  }
  /* A setpoint for node 2 passes no filter. */
  m = msg(PA_K_SETPOINT, 2);
  m.f[PA_SETPOINT_VALUE] = 1000;
  f = enc(&m);
  {
    uint32_t filtered = h->mcp.filtered;
    h_queue(h, &f, h->avr->cycle);
    h_run_ms(h, 1);
    CHECK(h->mcp.filtered == filtered + 1, "node-2 setpoint filtered by the MCP2515");
  }
  /* E-stop: both bridge inputs high at once. */
  memset(&f, 0, sizeof f);
  f.id = PA_ID(PA_FC_ESTOP, 0);
  {
    uint64_t t0 = h->avr->cycle;
    CHECK(h_send(h, &f, 5) == 0, "e-stop not handled");
    h_duty(h, &brake);
    /* braked as the frame is handled (INT -> ring -> core), not at the next 16 ms tick */
    printf("e-stop: brake %d within %.0f us of the frame\n", brake, (h->avr->cycle - t0) / 16.0);
    CHECK(brake, "e-stop brakes at once, not at the next tick");
  }
  h_run_ms(h, 20);
  h_duty(h, &brake);
  CHECK(brake, "e-stop brakes");
  f = control(7, 1, 0);
  n0 = h->mcp.ntx;
  h_send(h, &f, 5);
  h_run_ms(h, 40);
  CHECK(find_tx(h, n0, PA_K_FEEDBACK, &m) >= 0 && (m.f[PA_FEEDBACK_FLAGS] & PA_FLAG_ESTOP),
        "feedback shows e-stop");
  CHECK(h->mcp.overflows == 0, "overflows %u", h->mcp.overflows);
}

/* A term frame of each form with parameters that exercise its slow path. */
static int form_frames(pa_frame* out) {
  pa_msg m;
  int n = 0;
  m = msg(PA_K_T_DCT1D, 0);
  m.f[PA_T_DCT1D_A] = 12345;
  m.f[PA_T_DCT1D_T] = 7;
  out[n++] = enc(&m);
  m = msg(PA_K_T_DCT2D, 0);
  m.f[PA_T_DCT2D_A] = -9000;
  m.f[PA_T_DCT2D_U] = 3;
  m.f[PA_T_DCT2D_V] = 2;
  out[n++] = enc(&m);
  m = msg(PA_K_T_GABOR1D, 0);
  m.f[PA_T_GABOR1D_A] = 8000;
  m.f[PA_T_GABOR1D_P] = 20000;
  m.f[PA_T_GABOR1D_K] = 700;
  m.f[PA_T_GABOR1D_W] = 0x123;
  m.f[PA_T_GABOR1D_PHI] = 40;
  out[n++] = enc(&m);
  m = msg(PA_K_T_GABOR2D, 0);
  m.f[PA_T_GABOR2D_A] = 7000;
  m.f[PA_T_GABOR2D_W] = 0x45;
  m.f[PA_T_GABOR2D_KY] = -20;
  m.f[PA_T_GABOR2D_PX] = 3;
  m.f[PA_T_GABOR2D_PY] = 4;
  m.f[PA_T_GABOR2D_KX] = 30;
  m.f[PA_T_GABOR2D_PHI] = 10;
  out[n++] = enc(&m);
  m = msg(PA_K_T_RBF, 0);
  m.f[PA_T_RBF_A] = 10000;
  m.f[PA_T_RBF_W] = 9000;
  m.f[PA_T_RBF_DX] = 90;
  m.f[PA_T_RBF_DY] = 100;
  out[n++] = enc(&m);
  m = msg(PA_K_T_WAVE, 0);
  m.f[PA_T_WAVE_K] = (int32_t)0x12345678u;
  m.f[PA_T_WAVE_A] = 5000;
  m.f[PA_T_WAVE_B] = -4000;
  out[n++] = enc(&m);
  return n;
}

/* --- cycles per form -------------------------------------------------------------------- */
/*
 * Issue 5's goals: evaluation <= 400 cycles and RX interrupt -> accumulator <= 1000 cycles for
 * every form. All met as of this commit (docs/bench/firmware.md); the check asserts the goal
 * for each, and falls back to a REGRESSION GUARD (the numbers measured at this commit + 5 %)
 * only if one is missed again; the INT0 interrupt has only that guard. Lower the table when
 * the code gets faster.
 */
#define GOAL_EVAL 400u
#define GOAL_TOTAL 1000u
static const struct {
  const char* form;
  unsigned eval, drain, total; /* measured (simavr, avr-gcc 5.4 -O2); drain: the whole INT0
                                 interrupt, which now includes pa_core_handle for a term */
} measured[6] = {{"T_DCT1D", 214, 912, 827},    {"T_DCT2D", 288, 986, 901},
                 {"T_GABOR1D", 376, 1071, 994}, {"T_GABOR2D", 373, 1068, 991},
                 {"T_RBF", 366, 1064, 979},     {"T_WAVE", 292, 987, 910}};

/* goal 0: no goal of its own, only the regression guard. */
static void guard(const char* form, const char* what, unsigned got, unsigned was, unsigned goal) {
  if (goal == 0) {
    unsigned lim = was + (was + 19u) / 20u;
    printf("  %-9s %-8s %5u (no goal of its own); regression guard <= %u (measured %u + 5 %%)\n",
           form, what, got, lim, was);
    CHECK(got <= lim, "%s %s: %u cycles, regression guard %u", form, what, got, lim);
  } else if (got <= goal) {
    printf("  %-9s %-8s %5u <= goal %u: met\n", form, what, got, goal);
    CHECK(got <= goal, "unreachable");
  } else {
    unsigned lim = was + (was + 19u) / 20u; /* + 5 %, rounded up */
    printf("  %-9s %-8s %5u > goal %u: NOT MET; regression guard <= %u (measured %u + 5 %%)\n",
           form, what, got, goal, lim, was);
    CHECK(got <= lim, "%s %s: %u cycles, regression guard %u", form, what, got, lim);
  }
}

static void test_cycles(void) {
  harness* h = &H;
  pa_frame forms[6];
  int nf = form_frames(forms), i, rep;
  int fe, fd, fh;
  CHECK(boot(h, 1) == 0, "boot");
  fe = h_track(h, "pa_eval_data");
  fd = h_track(h, "__vector_1"); /* INT0: the drain, and a term's pa_core_handle inside it */
  fh = h_track(h, "pa_core_handle");
  printf("%-10s %8s %8s %8s %8s\n", "form", "eval", "INT0", "handle", "INT->acc");
  for (i = 0; i < nf; ++i) {
    uint64_t tot_min = (uint64_t)-1, emax = 0, dmax = 0, hmax = 0;
    pa_msg m;
    pa_decode(&forms[i], &m);
    for (rep = 0; rep < 64; ++rep) {
      int d0 = h->ndone, k;
      uint64_t t_int, tot;
      for (k = 0; k < h->nfn; ++k) {
        h->fn[k].n = 0;
        h->fn[k].max = 0;
      }
      h_queue(h, &forms[i], h->avr->cycle);
      t_int = h->avr->cycle;
      h_run_ms(h, 1);
      /* One clean sample of each, or a timer interrupt got in: try again later. */
      if (h->ndone != d0 + 1 || h->fn[fe].n != 1 || h->fn[fd].n != 1 || h->fn[fh].n != 1) {
        h_run_ms(h, 0.37);
        continue;
      }
      tot = h->done_at[d0] - t_int;
      if (tot < tot_min) tot_min = tot;
      if (h->fn[fe].max > emax) emax = h->fn[fe].max;
      if (h->fn[fd].max > dmax) dmax = h->fn[fd].max;
      if (h->fn[fh].max > hmax) hmax = h->fn[fh].max;
      h_run_ms(h, 0.3 + 0.0037 * rep); /* shift against the main loop and the 16 ms timer */
    }
    printf("%-10s %8llu %8llu %8llu %8llu\n", pa_kind_name(m.kind), (unsigned long long)emax,
           (unsigned long long)dmax, (unsigned long long)hmax, (unsigned long long)tot_min);
    CHECK(!strcmp(measured[i].form, pa_kind_name(m.kind)), "table order");
    CHECK(tot_min != (uint64_t)-1, "%s: no clean sample", measured[i].form);
    guard(measured[i].form, "eval", (unsigned)emax, measured[i].eval, GOAL_EVAL);
    guard(measured[i].form, "INT->acc", (unsigned)tot_min, measured[i].total, GOAL_TOTAL);
    guard(measured[i].form, "INT0", (unsigned)dmax, measured[i].drain, 0);
  }
}

/* --- gauss: the Gabor1D envelope's AVR assembly against its C reference ------------------ */
/* Runs pa-gauss-check.elf (firmware/nano/avr/gauss_check.c) to its end and reads its counters:
 * every (e, m8), 258 distances and 32 envelopes each, compared in the chip. */
static uint32_t rd32(harness* h, uint32_t a) {
  const uint8_t* d = h->avr->data + a;
  return (uint32_t)d[0] | (uint32_t)d[1] << 8 | (uint32_t)d[2] << 16 | (uint32_t)d[3] << 24;
}
static void test_gauss(void) {
  harness* h = &H;
  uint32_t done, n, bad, nz, first;
  int ms = 0;
  if (h_init(h, g_elf, 0, 0) != 0) {
    CHECK(0, "load %s", g_elf);
    return;
  }
  done = h_sym(h, "pa_check_done") & 0xFFFFu; /* data addresses: 0x800000 + RAM address */
  first = h_sym(h, "pa_check_first") & 0xFFFFu;
  CHECK(done != 0 && first != 0, "pa-gauss-check.elf symbols");
  if (!done || !first) return;
  while (!h->avr->data[done] && ms < 60000) {
    h_run_ms(h, 100);
    ms += 100;
  }
  n = rd32(h, h_sym(h, "pa_check_n") & 0xFFFFu);
  bad = rd32(h, h_sym(h, "pa_check_bad") & 0xFFFFu);
  nz = rd32(h, h_sym(h, "pa_check_nonzero") & 0xFFFFu);
  printf("gauss: %lu comparisons in %d ms of AVR time, %lu nonzero, %lu unequal\n",
         (unsigned long)n, ms, (unsigned long)nz, (unsigned long)bad);
  CHECK(h->avr->data[done], "pa-gauss-check did not finish");
  CHECK(n == 16u * 256u * (258u + 32u), "%lu comparisons", (unsigned long)n);
  CHECK(nz > n / 4u, "too few nonzero values (%lu): the test would not see the table",
        (unsigned long)nz);
  CHECK(bad == 0, "%lu unequal; first: x 0x%08lx, m8|e<<8|pp<<16 0x%08lx, %s", (unsigned long)bad,
        (unsigned long)rd32(h, first), (unsigned long)rd32(h, first + 4),
        rd32(h, first + 8) ? "envelope" : "period");
}

/* --- profile: cycles per function (of pa_core_handle, or of a whole stream) -------------- */
static uint64_t prof_cycles[4096];
static int prof_fn = -1;
static uint32_t prof_addr[4096];
static const char* prof_name[4096];
static int prof_n;

static void prof_step(harness* h, uint32_t pc, uint64_t cycles) {
  int lo = 0, hi = prof_n - 1;
  if (prof_fn >= 0 && !h->fn[prof_fn].active) return;
  while (lo < hi) { /* last symbol at or below pc */
    int mid = (lo + hi + 1) / 2;
    if (prof_addr[mid] <= pc)
      lo = mid;
    else
      hi = mid - 1;
  }
  prof_cycles[lo] += cycles;
}

static int by_addr(const void* a, const void* b) {
  const avr_symbol_t* x = *(const avr_symbol_t* const*)a;
  const avr_symbol_t* y = *(const avr_symbol_t* const*)b;
  return x->addr < y->addr ? -1 : x->addr > y->addr;
}

static void prof_load(harness* h) {
  static avr_symbol_t* syms[4096];
  int k;
  for (k = 0, prof_n = 0; k < (int)h->fw.symbolcount && prof_n < 4096; ++k) {
    if (h->fw.symbol[k]->addr < 0x8000) syms[prof_n++] = h->fw.symbol[k];
  }
  qsort(syms, (size_t)prof_n, sizeof syms[0], by_addr);
  for (k = 0; k < prof_n; ++k) {
    prof_addr[k] = syms[k]->addr;
    prof_name[k] = syms[k]->symbol;
  }
  memset(prof_cycles, 0, sizeof prof_cycles);
}

/* Cycles per function, largest first, down to min_share of the total. */
static void prof_print(double min_share) {
  uint64_t total = 0;
  int k;
  for (k = 0; k < prof_n; ++k) total += prof_cycles[k];
  for (;;) {
    int best = -1;
    for (k = 0; k < prof_n; ++k) {
      if (prof_cycles[k] && (best < 0 || prof_cycles[k] > prof_cycles[best])) best = k;
    }
    if (best < 0 || (double)prof_cycles[best] < min_share * (double)total) break;
    printf("  %-24s %10llu cycles %5.1f %%\n", prof_name[best],
           (unsigned long long)prof_cycles[best], 100.0 * (double)prof_cycles[best] / total);
    prof_cycles[best] = 0;
  }
}

/* --- 10,000 frames at line rate, encoder at full speed ----------------------------------- */
/* The amplitude field of a term kind (index into pa_msg.f). */
static int amp_field(uint8_t kind) {
  switch (kind) {
    case PA_K_T_DCT1D:
      return PA_T_DCT1D_A;
    case PA_K_T_DCT2D:
      return PA_T_DCT2D_A;
    case PA_K_T_GABOR1D:
      return PA_T_GABOR1D_A;
    case PA_K_T_GABOR2D:
      return PA_T_GABOR2D_A;
    case PA_K_T_RBF:
      return PA_T_RBF_A;
    default:
      return PA_T_WAVE_A;
  }
}

/* Frames of a stream: "six" (the six forms in turn), one form by name ("T_RBF"), or a file of
 * "id dlc b0..b7" lines (data/plan16x16.frames: real 16x16 plans), replayed with a CLEAR
 * before every pass. Amplitudes vary in size and sign so the sum neither repeats one value
 * nor runs into the accumulator's saturation. Returns the count, or -1. */
static int stream_frames(const char* mix, pa_frame* out, int n) {
  pa_frame forms[6], file[1024];
  int nf = form_frames(forms), nfile = 0, i, pick = -1;
  if (strchr(mix, '/')) {
    FILE* fp = fopen(mix, "r");
    char line[256];
    if (!fp) {
      printf("cannot open %s\n", mix);
      return -1;
    }
    while (fgets(line, sizeof line, fp) && nfile < 1024) {
      unsigned id, dlc, b[8];
      int k;
      if (line[0] == '#') continue;
      if (sscanf(line, "%x %u %x %x %x %x %x %x %x %x", &id, &dlc, &b[0], &b[1], &b[2], &b[3],
                 &b[4], &b[5], &b[6], &b[7]) != 10) {
        printf("bad line in %s: %s", mix, line);
        fclose(fp);
        return -1;
      }
      file[nfile].id = (uint16_t)id;
      file[nfile].dlc = (uint8_t)dlc;
      for (k = 0; k < 8; ++k) file[nfile].data[k] = (uint8_t)b[k];
      ++nfile;
    }
    fclose(fp);
    for (i = 0; i < n; ++i) {
      int k = i % (nfile + 1);
      out[i] = k == 0 ? control(1, 0, 0) : file[k - 1]; /* CLEAR to all, then the plan */
    }
    return n;
  }
  if (!strcmp(mix, "random")) {
    /* Every form with every field random over its range (amplitudes small, so the sum stays
     * far from saturation): the AVR build's multiply/shift code against the host's plain C
     * over the whole parameter space, not one parameter set per form. */
    uint32_t r = 12345u;
    for (i = 0; i < n; ++i) {
      pa_msg m;
      uint8_t b[8];
      int k;
      memset(&m, 0, sizeof m);
      for (k = 0; k < 8; ++k) {
        r = r * 1103515245u + 12345u;
        b[k] = (uint8_t)(r >> 23);
      }
      m.kind = (uint8_t)(PA_K_T_DCT1D + (r >> 9) % 6u);
      /* Fields from the random bytes through the decoder (reserved bits cleared first). */
      {
        pa_frame f;
        f.id = PA_ID(PA_FC_TERM, (uint8_t)(m.kind - PA_K_T_DCT1D + 1u));
        f.dlc = 8;
        memcpy(f.data, b, 8);
        if (m.kind == PA_K_T_DCT1D || m.kind == PA_K_T_DCT2D)
          f.data[4] = f.data[5] = f.data[6] = f.data[7] = 0;
        if (pa_decode(&f, &m) != PA_OK) return -1;
        /* replace = 0: the final sum then covers every frame */
      }
      m.f[amp_field(m.kind)] %= 2000;
      if (m.kind == PA_K_T_WAVE) m.f[PA_T_WAVE_B] %= 2000;
      out[i] = enc(&m);
    }
    return n;
  }
  if (strcmp(mix, "six") != 0) {
    for (i = 0; i < nf; ++i) {
      pa_msg m;
      pa_decode(&forms[i], &m);
      if (!strcmp(pa_kind_name(m.kind), mix)) pick = i;
    }
    if (pick < 0) {
      printf("unknown stream mix %s\n", mix);
      return -1;
    }
  }
  for (i = 0; i < n; ++i) {
    pa_msg m;
    int a;
    pa_decode(&forms[pick >= 0 ? pick : i % nf], &m);
    a = amp_field(m.kind);
    m.f[a] = (m.f[a] / 2 + (i * 37) % 2000) * (((i / nf) & 1) ? -1 : 1);
    if (m.kind == PA_K_T_WAVE) m.f[PA_T_WAVE_B] *= ((i / nf) & 1) ? -1 : 1; /* both signs */
    out[i] = enc(&m);
  }
  return n;
}

static pa_frame g_stream[H_MAX_FRAMES];

/* guard < 0: the goal, 0 overflows. guard >= 0: a regression guard, at most that many. */
static void test_stream(int nframes, double enc_rev_s, const char* mix, int guard) {
  harness* h = &H;
  int i, accepted = 0, lost = 0, plan = strchr(mix, '/') != 0;
  pa_core host;
  uint64_t t;
  int32_t enc0, host_peak = 0;
  uint64_t bits_total = 0;
  uint8_t img[PA_CFG_SIZE];
  if (nframes > H_MAX_FRAMES) nframes = H_MAX_FRAMES;
  if (stream_frames(mix, g_stream, nframes) < 0) {
    CHECK(0, "stream frames");
    return;
  }
  /* Plans are for a 16 x 16 array: module (5, 10) there; the synthetic forms use 4 x 4. */
  if (plan)
    eeprom_for(img, 5, 10, 16, 16);
  else
    eeprom_for(img, 1, 2, 4, 4);
  CHECK(h_init(h, g_elf, img, PA_CFG_SIZE) == 0, "boot");
  h_run_ms(h, 30);
  pa_core_init(&host, 0, 1);
  if (plan)
    pa_core_set_geometry(&host, 5, 10, 16, 16);
  else
    pa_core_set_geometry(&host, 1, 2, 4, 4);
  h_run_ms(h, 20);
  enc0 = h_fw_enc(h);
  if (enc_rev_s > 0) {
    h->enc_const = 1;
    h->enc_period = 16e6 / (enc_rev_s * g_cpr);
    h->enc_next = (double)h->avr->cycle + h->enc_period;
  }
  if (getenv("PA_SIM_PROFILE")) {
    prof_load(h);
    prof_fn = -1;
    h->on_step = prof_step;
  }
  t = h->avr->cycle + 1000;
  for (i = 0; i < nframes; ++i) {
    int bits = can_frame_bits(g_stream[i].id, g_stream[i].dlc, g_stream[i].data);
    bits_total += (uint64_t)bits;
    t += (uint64_t)bits * 16u; /* 1 Mbit/s: 16 cycles per bit, back to back */
    h_queue(h, &g_stream[i], t);
  }
  h_run_until(h, t + 16000);
  if (h->on_step) {
    h->on_step = 0;
    prof_print(0.005);
  }
  h->enc_const = 0;
  h_run_ms(h, 20); /* a tick: the firmware reads the overflow flags */
  /* The host prediction: pa_core over the frames the MCP2515 stored, in bus order. Frames the
   * chip lost to an overflow are the chip's loss; any other difference is the firmware's. */
  for (i = 0; i < nframes; ++i) {
    if (h->rx_result[i] < 0) {
      ++lost;
      continue;
    }
    ++accepted;
    pa_core_handle(&host, &g_stream[i]);
    if (abs(host.acc) > host_peak) host_peak = abs(host.acc);
  }
  printf(
      "stream %s: %d frames, %.1f bits/frame average (%.0f cycles), %u RX overflows in the "
      "MCP2515 (firmware counted %u), ring depth %u of %u; accumulator %ld, host over the %d "
      "stored frames %ld (peak |acc| %ld)\n",
      mix, nframes, (double)bits_total / nframes, 16.0 * bits_total / nframes, h->mcp.overflows,
      h_rx_overflows(h), h_rx_hwm(h), 16u, (long)h_acc(h), accepted, (long)host.acc,
      (long)host_peak);
  CHECK(lost == (int)h->mcp.overflows, "lost %d vs overflows %u", lost, h->mcp.overflows);
  if (guard < 0) {
    CHECK(h->mcp.overflows == 0, "%u RX overflows (goal 0)", h->mcp.overflows);
  } else {
    printf("regression guard (not the goal of 0): overflows %u <= %d\n", h->mcp.overflows, guard);
    CHECK((int)h->mcp.overflows <= guard, "%u RX overflows > regression guard %d", h->mcp.overflows,
          guard);
  }
  /* The firmware sees EFLG's two overflow flags once per 16 ms tick: a lower bound. */
  CHECK((h_rx_overflows(h) == 0) == (h->mcp.overflows == 0),
        "firmware reports %u overflows, the chip had %u", h_rx_overflows(h), h->mcp.overflows);
  CHECK(h_acc(h) == host.acc, "accumulator %ld != host prediction %ld", (long)h_acc(h),
        (long)host.acc);
  CHECK(host_peak < 16 * 65536, "stream ran into the accumulator's saturation: not a sum test");
  if (enc_rev_s > 0) {
    int32_t got = h_fw_enc(h) - enc0, want = h->enc_count;
    printf(
        "encoder at %.0f rev/s x CPR %d = %.0f counts/s during the stream: pins %ld, "
        "firmware %ld\n",
        enc_rev_s, g_cpr, enc_rev_s * g_cpr, (long)want, (long)got);
    CHECK(got == want, "encoder lost counts: firmware %ld, pins %ld", (long)got, (long)want);
  }
  printf("stack: deepest use %d bytes of %d above .bss\n", h_stack_used(h),
         0x900 - (int)h->end_bss);
  CHECK(h_stack_used(h) < 0x900 - (int)h->end_bss - 128, "stack within 128 B of .bss");
}

static void test_profile(void) {
  harness* h = &H;
  pa_frame forms[6];
  int nf = form_frames(forms), i, k;
  CHECK(boot(h, 1) == 0, "boot");
  prof_load(h);
  prof_fn = h_track(h, "pa_core_handle");
  h->on_step = prof_step;
  for (i = 0; i < nf; ++i) {
    pa_msg m;
    uint64_t total = 0;
    memset(prof_cycles, 0, sizeof prof_cycles);
    pa_decode(&forms[i], &m);
    h_queue(h, &forms[i], h->avr->cycle);
    h_run_ms(h, 0.5);
    for (k = 0; k < prof_n; ++k) total += prof_cycles[k];
    printf("%s: pa_core_handle %llu cycles:", pa_kind_name(m.kind), (unsigned long long)total);
    for (k = 0; k < prof_n; ++k) {
      if (prof_cycles[k] >= 20)
        printf(" %s %llu", prof_name[k], (unsigned long long)prof_cycles[k]);
    }
    printf("\n");
  }
  h->on_step = 0;
}

int main(int argc, char** argv) {
  const char* what;
  if (argc < 3) {
    fprintf(
        stderr,
        "usage: %s <firmware.elf> boot|stats|control|cycles|profile|\n"
        "       stream [n] [rev/s] [cpr] [six|random|T_<form>|<frames file>] [overflow guard]\n",
        argv[0]);
    return 2;
  }
  g_elf = argv[1];
  what = argv[2];
  if (argc > 5) g_cpr = atoi(argv[5]);
  if (!strcmp(what, "boot")) {
    test_boot();
  } else if (!strcmp(what, "stats")) {
    test_stats();
  } else if (!strcmp(what, "control")) {
    test_control();
  } else if (!strcmp(what, "profile")) {
    test_profile();
  } else if (!strcmp(what, "gauss")) {
    test_gauss();
  } else if (!strcmp(what, "cycles")) {
    test_cycles();
  } else if (!strcmp(what, "stream")) {
    test_stream(argc > 3 ? atoi(argv[3]) : 10000, argc > 4 ? strtod(argv[4], 0) : 0,
                argc > 6 ? argv[6] : "six", argc > 7 ? atoi(argv[7]) : -1);
  } else {
    fprintf(stderr, "unknown test %s\n", what);
    return 2;
  }
  /* Every mode: no SPDR write while a byte was on the wire (the timed drain's spacing). */
  printf("SPI write collisions: %u\n", (unsigned)h_spi_collisions());
  CHECK(h_spi_collisions() == 0, "%u SPI write collisions", (unsigned)h_spi_collisions());
  printf("%s: %s (%d failures)\n", what, failures ? "FAILED" : "passed", failures);
  return failures ? 1 : 0;
}
