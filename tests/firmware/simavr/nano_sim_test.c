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
  h_send(h, &f, 5);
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
static void test_cycles(void) {
  harness* h = &H;
  pa_frame forms[6];
  int nf = form_frames(forms), i, rep;
  int fe, fd, fh;
  uint64_t worst_eval = 0, worst_total = 0;
  CHECK(boot(h, 1) == 0, "boot");
  fe = h_track(h, "pa_eval");
  fd = h_track(h, "pa_decode");
  fh = h_track(h, "pa_core_handle");
  printf("%-10s %8s %8s %8s %8s\n", "form", "eval", "decode", "handle", "INT->acc");
  for (i = 0; i < nf; ++i) {
    uint64_t tot_min = (uint64_t)-1, emax = 0, dmax = 0, hmax = 0;
    pa_msg m;
    pa_decode(&forms[i], &m);
    for (rep = 0; rep < 5; ++rep) {
      int d0 = h->ndone, k;
      uint64_t t_int, tot;
      for (k = 0; k < h->nfn; ++k) {
        h->fn[k].n = 0;
        h->fn[k].max = 0;
      }
      h_queue(h, &forms[i], h->avr->cycle);
      t_int = h->avr->cycle;
      h_run_ms(h, 1);
      if (getenv("PA_SIM_DEBUG"))
        printf("  rep %d: done %d->%d eval n %llu max %llu decode n %llu max %llu handle n %llu\n",
               rep, d0, h->ndone, (unsigned long long)h->fn[fe].n,
               (unsigned long long)h->fn[fe].max, (unsigned long long)h->fn[fd].n,
               (unsigned long long)h->fn[fd].max, (unsigned long long)h->fn[fh].n);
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
      h_run_ms(h, 0.3 + 0.01 * rep); /* shift against the 16 ms timer */
    }
    printf("%-10s %8llu %8llu %8llu %8llu\n", pa_kind_name(m.kind), (unsigned long long)emax,
           (unsigned long long)dmax, (unsigned long long)hmax, (unsigned long long)tot_min);
    if (emax > worst_eval) worst_eval = emax;
    if (tot_min > worst_total) worst_total = tot_min;
    CHECK(emax <= 400, "%s: evaluation %llu cycles > 400", pa_kind_name(m.kind),
          (unsigned long long)emax);
    CHECK(tot_min <= 1000, "%s: RX interrupt to accumulator %llu cycles > 1000",
          pa_kind_name(m.kind), (unsigned long long)tot_min);
  }
  printf("worst: evaluation %llu cycles, INT->accumulated %llu cycles (goal 400 / 1000)\n",
         (unsigned long long)worst_eval, (unsigned long long)worst_total);
}

/* --- 10,000 frames at line rate, encoder at full speed ----------------------------------- */
static void test_stream(int nframes, double enc_rev_s) {
  harness* h = &H;
  pa_frame forms[6];
  int nf = form_frames(forms), i;
  pa_core host;
  uint64_t t;
  int32_t enc0;
  uint64_t bits_total = 0;
  CHECK(boot(h, 1) == 0, "boot");
  pa_core_init(&host, 0, 1);
  pa_core_set_geometry(&host, 1, 2, 4, 4);
  h_run_ms(h, 20);
  enc0 = h_fw_enc(h);
  if (enc_rev_s > 0) {
    h->enc_const = 1;
    h->enc_period = 16e6 / (enc_rev_s * g_cpr);
    h->enc_next = (double)h->avr->cycle + h->enc_period;
  }
  t = h->avr->cycle + 1000;
  for (i = 0; i < nframes && i < H_MAX_FRAMES; ++i) {
    /* Vary amplitudes so the sum is not a multiple of one value. */
    pa_frame f = forms[i % nf];
    int bits;
    f.data[0] = (uint8_t)(f.data[0] ^ (i * 37));
    bits = can_frame_bits(f.id, f.dlc, f.data);
    bits_total += (uint64_t)bits;
    t += (uint64_t)bits * 16u; /* 1 Mbit/s: 16 cycles per bit */
    h_queue(h, &f, t);
    pa_core_handle(&host, &f);
  }
  h_run_until(h, t + 16000);
  h->enc_const = 0;
  h_run_ms(h, 20); /* a tick: the firmware reads the overflow flags */
  printf(
      "stream: %d frames, %.1f bits/frame average (%.0f cycles), %u RX overflows in the "
      "MCP2515, firmware counted %u; accumulator %ld, host pa_eval sum %ld\n",
      nframes, (double)bits_total / nframes, 16.0 * bits_total / nframes, h->mcp.overflows,
      h_rx_overflows(h), (long)h_acc(h), (long)host.acc);
  CHECK(h->mcp.overflows == 0, "%u RX overflows (goal 0)", h->mcp.overflows);
  /* The firmware sees EFLG's two overflow flags once per 16 ms tick: a lower bound. */
  CHECK((h_rx_overflows(h) == 0) == (h->mcp.overflows == 0),
        "firmware reports %u overflows, the chip had %u", h_rx_overflows(h), h->mcp.overflows);
  if (h->mcp.overflows == 0) {
    CHECK(h_acc(h) == host.acc, "accumulator %ld != host prediction %ld", (long)h_acc(h),
          (long)host.acc);
  }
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

/* --- profile: where the cycles of pa_core_handle go, per form ---------------------------- */
static uint64_t prof_cycles[4096];
static int prof_fn = -1;
static uint32_t prof_addr[4096];
static const char* prof_name[4096];
static int prof_n;

static void prof_step(harness* h, uint32_t pc, uint64_t cycles) {
  int lo = 0, hi = prof_n - 1;
  if (!h->fn[prof_fn].active) return;
  while (lo < hi) { /* last symbol at or below pc */
    int mid = (lo + hi + 1) / 2;
    if (prof_addr[mid] <= pc) lo = mid;
    else hi = mid - 1;
  }
  prof_cycles[lo] += cycles;
}

static int by_addr(const void* a, const void* b) {
  const avr_symbol_t* x = *(const avr_symbol_t* const*)a;
  const avr_symbol_t* y = *(const avr_symbol_t* const*)b;
  return x->addr < y->addr ? -1 : x->addr > y->addr;
}

static void test_profile(void) {
  harness* h = &H;
  pa_frame forms[6];
  int nf = form_frames(forms), i, k;
  static avr_symbol_t* syms[4096];
  CHECK(boot(h, 1) == 0, "boot");
  for (k = 0, prof_n = 0; k < (int)h->fw.symbolcount && prof_n < 4096; ++k) {
    if (h->fw.symbol[k]->addr < 0x8000) syms[prof_n++] = h->fw.symbol[k];
  }
  qsort(syms, (size_t)prof_n, sizeof syms[0], by_addr);
  for (k = 0; k < prof_n; ++k) {
    prof_addr[k] = syms[k]->addr;
    prof_name[k] = syms[k]->symbol;
  }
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
      if (prof_cycles[k] >= 20) printf(" %s %llu", prof_name[k], (unsigned long long)prof_cycles[k]);
    }
    printf("\n");
  }
  h->on_step = 0;
}

int main(int argc, char** argv) {
  const char* what;
  if (argc < 3) {
    fprintf(stderr, "usage: %s <firmware.elf> boot|control|cycles|stream [n] [rev/s] [cpr]\n",
            argv[0]);
    return 2;
  }
  g_elf = argv[1];
  what = argv[2];
  if (argc > 5) g_cpr = atoi(argv[5]);
  if (!strcmp(what, "boot")) {
    test_boot();
  } else if (!strcmp(what, "control")) {
    test_control();
  } else if (!strcmp(what, "profile")) {
    test_profile();
  } else if (!strcmp(what, "cycles")) {
    test_cycles();
  } else if (!strcmp(what, "stream")) {
    test_stream(argc > 3 ? atoi(argv[3]) : 10000, argc > 4 ? strtod(argv[4], 0) : 0);
  } else {
    fprintf(stderr, "unknown test %s\n", what);
    return 2;
  }
  printf("%s: %s (%d failures)\n", what, failures ? "FAILED" : "passed", failures);
  return failures ? 1 : 0;
}
