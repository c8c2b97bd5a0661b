/* Module core state machine shared by the Nano firmware and every simulated module. */
#include "pinarray/module_core.h" /* pa_core, pa_core_handle, PA_ACT_* */

/* Accumulator bound: +-16 strokes, far beyond any display, so sums never overflow int32. */
#define PA_ACC_LIMIT ((int32_t)16 * (int32_t)PA_HU_PER_STROKE)

static int32_t pa_sat_acc(int32_t a, int32_t b) {
  int32_t s = a + b; /* |a| <= 2^20 (held), |b| < 2^20 (DCT2D at most 524256): no overflow */
  if (s > PA_ACC_LIMIT) return PA_ACC_LIMIT;
  if (s < -PA_ACC_LIMIT) return -PA_ACC_LIMIT;
  return s;
}

void pa_core_init(pa_core* c, uint32_t uid, uint8_t node) {
  c->uid = uid;
  c->node = node;
  c->flags = 0;
  c->hold = 0;
  c->feedback_period = 0;
  c->acc = 0;
  c->shown = 0;
  c->level = 0x8000u;
  c->lim_min = 0;
  c->lim_max = 0xFFFFu;
  c->timeout_ms = 0;
  c->kp = c->ki = c->kd = 0;
  c->host_seq = 0;
  c->rejects = 0;
  c->rx_overflows = 0;
  c->frames = 0;
  (void)pa_geom_init(&c->geom, 0, 0, 1, 1);
}

int pa_core_set_geometry(pa_core* c, uint8_t x, uint8_t y, uint16_t cols, uint16_t rows) {
  pa_geom g;
  if (pa_geom_init(&g, x, y, cols, rows) != 0) return -1;
  c->geom = g;
  return 0;
}

uint16_t pa_core_target(const pa_core* c) {
  int32_t t = (int32_t)c->level + c->shown;
  if (t < (int32_t)c->lim_min) t = c->lim_min;
  if (t > (int32_t)c->lim_max) t = c->lim_max;
  return (uint16_t)t;
}

/* After the accumulator changed: the display follows unless a latched plan holds it. */
static uint8_t pa_show(pa_core* c) {
  if (c->hold || (c->flags & PA_FLAG_ESTOP)) return 0;
  if (c->shown == c->acc) return 0;
  c->shown = c->acc;
  return PA_ACT_TARGET;
}

uint8_t pa_core_apply(pa_core* c, const pa_msg* m) {
  uint8_t act = 0;
  /* Addressed frames for another node are not ours (the MCP2515 filters most of them). */
  if (!pa_kind_is_term(m->kind) && m->node != PA_NODE_ALL && m->node != c->node &&
      m->kind != PA_K_FEEDBACK && m->kind != PA_K_IDENT && m->kind != PA_K_STATS &&
      m->kind != PA_K_HEARTBEAT) {
    return 0;
  }
  switch (m->kind) {
    case PA_K_ESTOP:
      c->flags = (uint8_t)((c->flags | PA_FLAG_ESTOP) & ~PA_FLAG_ENABLED);
      act = PA_ACT_MOTOR;
      break;
    case PA_K_CTL_ESTOP_RESET:
      c->flags = (uint8_t)(c->flags & ~PA_FLAG_ESTOP);
      act = PA_ACT_MOTOR;
      break;
    case PA_K_CTL_CLEAR:
      c->acc = 0;
      c->flags = (uint8_t)(c->flags & ~PA_FLAG_HOLD);
      c->hold = (uint8_t)m->f[PA_CTL_CLEAR_HOLD];
      if (c->hold) c->flags |= PA_FLAG_HOLD;
      act = pa_show(c);
      break;
    case PA_K_CTL_LATCH:
      c->hold = 0;
      c->flags = (uint8_t)(c->flags & ~PA_FLAG_HOLD);
      act = pa_show(c);
      break;
    case PA_K_CTL_HOLD:
      c->hold = 1;
      c->flags |= PA_FLAG_HOLD;
      break;
    case PA_K_CTL_HOME:
      act = PA_ACT_HOME;
      break;
    case PA_K_CTL_ENABLE:
      if (!(c->flags & PA_FLAG_ESTOP)) c->flags |= PA_FLAG_ENABLED;
      act = PA_ACT_MOTOR;
      break;
    case PA_K_CTL_DISABLE:
      c->flags = (uint8_t)(c->flags & ~PA_FLAG_ENABLED);
      act = PA_ACT_MOTOR;
      break;
    case PA_K_CTL_FEEDBACK:
      c->feedback_period = (uint8_t)m->f[PA_CTL_FEEDBACK_PERIOD];
      act = PA_ACT_FEEDBACK;
      break;
    case PA_K_CTL_HEARTBEAT:
      c->host_seq = (uint16_t)m->f[PA_CTL_HEARTBEAT_SEQ];
      c->flags = (uint8_t)(c->flags & ~PA_FLAG_TIMEOUT);
      break;
    case PA_K_CTL_IDENTIFY:
      act = PA_ACT_IDENT;
      break;
    case PA_K_T_DCT1D:
    case PA_K_T_DCT2D:
    case PA_K_T_GABOR1D:
    case PA_K_T_GABOR2D:
    case PA_K_T_RBF:
    case PA_K_T_WAVE:
      if (m->replace) c->acc = 0;
      c->acc = pa_sat_acc(c->acc, pa_eval(&c->geom, m));
      act = pa_show(c);
      break;
    case PA_K_SETPOINT:
      c->acc = m->f[PA_SETPOINT_VALUE];
      act = pa_show(c);
      break;
    case PA_K_CFG_GEOMETRY:
      if (m->node == PA_NODE_ALL) return 0; /* geometry is per module */
      if (pa_core_set_geometry(c, (uint8_t)m->f[PA_CFG_GEOMETRY_COL],
                               (uint8_t)m->f[PA_CFG_GEOMETRY_ROW],
                               (uint16_t)(m->f[PA_CFG_GEOMETRY_COLS_M1] + 1),
                               (uint16_t)(m->f[PA_CFG_GEOMETRY_ROWS_M1] + 1)) != 0) {
        if (c->rejects < 0xFFFFu) ++c->rejects;
        return 0;
      }
      c->level = (uint16_t)m->f[PA_CFG_GEOMETRY_LEVEL];
      act = (uint8_t)(PA_ACT_CONFIG | PA_ACT_TARGET);
      break;
    case PA_K_CFG_PID:
      c->kp = (uint16_t)m->f[PA_CFG_PID_KP];
      c->ki = (uint16_t)m->f[PA_CFG_PID_KI];
      c->kd = (uint16_t)m->f[PA_CFG_PID_KD];
      act = PA_ACT_CONFIG;
      break;
    case PA_K_CFG_LIMITS:
      if (m->f[PA_CFG_LIMITS_MIN] > m->f[PA_CFG_LIMITS_MAX]) {
        if (c->rejects < 0xFFFFu) ++c->rejects;
        return 0;
      }
      c->lim_min = (uint16_t)m->f[PA_CFG_LIMITS_MIN];
      c->lim_max = (uint16_t)m->f[PA_CFG_LIMITS_MAX];
      c->timeout_ms = (uint16_t)m->f[PA_CFG_LIMITS_TIMEOUT];
      act = (uint8_t)(PA_ACT_CONFIG | PA_ACT_TARGET);
      break;
    case PA_K_CFG_ASSIGN:
      if (m->node != PA_NODE_ALL || (uint32_t)m->f[PA_CFG_ASSIGN_UID] != c->uid) return 0;
      if (pa_core_set_geometry(c, (uint8_t)m->f[PA_CFG_ASSIGN_COL],
                               (uint8_t)m->f[PA_CFG_ASSIGN_ROW], c->geom.cols, c->geom.rows) != 0) {
        /* Coordinates outside the present array size: take them with a grown array. */
        uint16_t cols = (uint16_t)(m->f[PA_CFG_ASSIGN_COL] + 1);
        uint16_t rows = (uint16_t)(m->f[PA_CFG_ASSIGN_ROW] + 1);
        if (cols < c->geom.cols) cols = c->geom.cols;
        if (rows < c->geom.rows) rows = c->geom.rows;
        (void)pa_core_set_geometry(c, (uint8_t)m->f[PA_CFG_ASSIGN_COL],
                                   (uint8_t)m->f[PA_CFG_ASSIGN_ROW], cols, rows);
      }
      c->node = (uint8_t)m->f[PA_CFG_ASSIGN_NODE];
      act = PA_ACT_CONFIG;
      break;
    case PA_K_CFG_SAVE:
      act = PA_ACT_SAVE;
      break;
    default: /* FEEDBACK, IDENT, STATS, HEARTBEAT come from other modules: nothing to do */
      return 0;
  }
  ++c->frames;
  return act;
}

/* Everything but the term fast path: out of line, so the fast path needs no stack frame for
 * the pa_msg. */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
static uint8_t
pa_core_handle_msg(pa_core* c, const pa_frame* fr) {
  pa_msg m;
  if (pa_decode(fr, &m) != PA_OK) {
    if (c->rejects < 0xFFFFu) ++c->rejects;
    return 0;
  }
  return pa_core_apply(c, &m);
}

/* A term's value into the accumulator (the term case of pa_core_apply). Out of line: a leaf
 * that needs no saved registers, where inlined its 32-bit temporaries would. */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
static uint8_t
pa_core_add(pa_core* c, int32_t v, uint8_t replace) {
  if (replace) c->acc = 0;
  c->acc = pa_sat_acc(c->acc, v);
  ++c->frames;
  return pa_show(c);
}

uint8_t pa_core_handle(pa_core* c, const pa_frame* fr) {
  /* Terms are the bulk of the traffic on a busy bus: evaluated straight from the frame's bytes
   * (pa_eval_data: no pa_decode, no pa_msg) and added, without the addressing checks and the
   * kind switch of pa_core_apply(); same effect as decoding and its term case. Anything the
   * fast path does not take (wrong length, unknown form, reserved bits) goes the general way
   * and is rejected there. */
  if ((uint16_t)(fr->id & 0xFF80u) == ((uint16_t)PA_FC_TERM << 7) && fr->dlc == 8u) {
    uint8_t low = (uint8_t)fr->id; /* kept over the call instead of fr */
    int32_t v = pa_eval_data(&c->geom, (uint8_t)(low & 0x3Fu), fr->data);
    if (v != PA_EVAL_INVALID) return pa_core_add(c, v, (uint8_t)(low & PA_TERM_REPLACE));
  }
  return pa_core_handle_msg(c, fr);
}
