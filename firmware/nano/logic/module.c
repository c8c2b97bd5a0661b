/* Module logic of the Nano firmware: the shared pa_core plus motion control around it. */
#include "module.h"               /* pa_module, pa_module_* */
#include "pinarray/module_core.h" /* pa_core_init, pa_core_handle, pa_core_target */

void pa_module_init(pa_module* m, const pa_nano_cfg* cfg) {
  pa_core* c = &m->core;
  m->cfg = *cfg;
  pa_core_init(c, cfg->uid, cfg->node);
  if (pa_core_set_geometry(c, cfg->col, cfg->row, (uint16_t)(cfg->cols_m1 + 1u),
                           (uint16_t)(cfg->rows_m1 + 1u)) != 0) {
    (void)pa_core_set_geometry(c, 0, 0, 1, 1);
  }
  c->level = cfg->level;
  c->lim_min = cfg->lim_min;
  c->lim_max = cfg->lim_max;
  c->timeout_ms = cfg->timeout_ms;
  c->kp = cfg->kp;
  c->ki = cfg->ki;
  c->kd = cfg->kd;
  c->feedback_period = cfg->feedback_period;
  m->pending = 0;
  pa_pid_init(&m->pid, cfg->kp, cfg->ki, cfg->kd);
  m->cps = pa_cfg_counts_per_stroke(cfg);
  m->zero = 0;
  m->pos = 0;
  m->hold = 0;
  m->last_frames = 0;
  m->idle_ms = m->homing_ms = m->fb_ms = m->hb_ms = m->ms = 0;
  m->uptime_s = 0;
  m->status = 0;
  m->mode = PA_MODE_IDLE;
  m->fb_seq = 0;
  m->stats_seq = 0;
  m->stats_due = 0;
  m->tec = m->rec = m->eflg = 0;
  m->rx_overflows = 0;
  m->pwm = 0;
  pa_module_sync(m);
  m->snap.pending = 0;
}

uint8_t pa_module_rx(pa_module* m, const pa_frame* fr) {
  uint8_t act = pa_core_handle(&m->core, fr);
  m->pending |= act;
  return act;
}

void pa_module_sync(pa_module* m) {
  const pa_core* c = &m->core;
  pa_module_snap* s = &m->snap;
  s->frames = c->frames;
  s->target = pa_core_target(c);
  s->flags = c->flags;
  s->pending = (uint8_t)(s->pending | m->pending);
  m->pending = 0;
  s->node = c->node;
  s->feedback_period = c->feedback_period;
  s->timeout_ms = c->timeout_ms;
  s->kp = c->kp;
  s->ki = c->ki;
  s->kd = c->kd;
  s->level = c->level;
  s->lim_min = c->lim_min;
  s->lim_max = c->lim_max;
  s->col = c->geom.x;
  s->row = c->geom.y;
  s->cols_m1 = (uint8_t)(c->geom.cols - 1u);
  s->rows_m1 = (uint8_t)(c->geom.rows - 1u);
  s->rejects = c->rejects;
}

int32_t pa_module_hu_to_counts(const pa_module* m, uint16_t hu) {
  return (int32_t)(((uint32_t)hu * m->cps + 0x8000u) >> 16);
}

uint16_t pa_module_position_hu(const pa_module* m) {
  uint32_t p, d = m->cps;
  if (!(m->status & PA_FLAG_HOMED) || m->pos <= 0) return 0;
  if ((uint32_t)m->pos >= d) return 0xFFFFu;
  /* p < d: scale both below 2^16 so p << 16 fits 32 bits (no 64-bit division on the AVR). */
  p = (uint32_t)m->pos;
  while (d >= 65536u) {
    d >>= 1;
    p >>= 1;
  }
  return (uint16_t)((p << 16) / d);
}

/* Elapsed-time helper: saturating add of one period. */
static uint16_t add_ms(uint16_t t) {
  return (uint16_t)(t > 0xFFFFu - PA_PID_PERIOD_MS ? 0xFFFFu : (unsigned)t + PA_PID_PERIOD_MS);
}

static void go_idle(pa_module* m) {
  m->mode = PA_MODE_IDLE;
  pa_pid_reset(&m->pid);
}

void pa_module_tick(pa_module* m, const pa_module_in* in, pa_module_out* out) {
  const pa_module_snap* s = &m->snap;
  uint8_t act = s->pending;
  int16_t pwm = 0;
  m->snap.pending = 0;
  out->pwm = 0;
  out->brake = 0;
  out->tx = 0;
  out->refilter = 0;
  out->save = 0;

  if (act & PA_ACT_CONFIG) {
    m->pid.kp = s->kp;
    m->pid.ki = s->ki;
    m->pid.kd = s->kd;
    if (s->node != m->cfg.node) {
      m->cfg.node = s->node;
      out->refilter = 1;
    }
  }
  if (act & PA_ACT_SAVE) out->save = 1;
  if (act & PA_ACT_IDENT) out->tx |= PA_TX_IDENT;

  m->status = (uint8_t)(m->status & ~(PA_FLAG_LIMIT_LO | PA_FLAG_LIMIT_HI));
  if (in->lim_lo) m->status |= PA_FLAG_LIMIT_LO;
  if (in->lim_hi) m->status |= PA_FLAG_LIMIT_HI;
  if (m->status & PA_FLAG_HOMED) m->pos = in->enc - m->zero;

  /* Command timeout: any frame for this module counts as a command (moteus' default_timeout). */
  if (s->frames != m->last_frames) {
    m->last_frames = s->frames;
    m->idle_ms = 0;
    m->status = (uint8_t)(m->status & ~PA_FLAG_TIMEOUT);
  } else {
    m->idle_ms = add_ms(m->idle_ms);
    if (s->timeout_ms != 0u && m->idle_ms >= s->timeout_ms && !(m->status & PA_FLAG_TIMEOUT)) {
      m->status |= PA_FLAG_TIMEOUT;
      m->hold = m->pos; /* hold where we are, not where the last command pointed */
    }
  }

  if (s->flags & PA_FLAG_ESTOP) {
    go_idle(m);
    out->brake = 1;
  } else if (!(s->flags & PA_FLAG_ENABLED)) {
    go_idle(m);
  } else {
    if (act & PA_ACT_HOME) {
      m->mode = PA_MODE_HOMING;
      m->homing_ms = 0;
      m->status = (uint8_t)(m->status & ~(PA_FLAG_HOMED | PA_FLAG_FAULT));
    } else if ((act & PA_ACT_MOTOR) && m->mode == PA_MODE_IDLE && (m->status & PA_FLAG_HOMED)) {
      m->mode = PA_MODE_RUN; /* re-enabled after a disable or e-stop reset: position known */
      pa_pid_reset(&m->pid);
    }
    if (m->mode == PA_MODE_HOMING) {
      if (in->lim_lo || in->lo_hit) {
        m->zero = in->lo_hit ? in->lo_hit_enc : in->enc;
        m->pos = in->enc - m->zero;
        m->status |= PA_FLAG_HOMED;
        m->mode = PA_MODE_RUN;
        pa_pid_reset(&m->pid);
      } else {
        m->homing_ms = add_ms(m->homing_ms);
        if (m->homing_ms >= m->cfg.homing_timeout_ms) {
          m->status |= PA_FLAG_FAULT; /* switch never closed: broken wire or jammed screw */
          go_idle(m);
        } else {
          pwm = (int16_t) - (int16_t)m->cfg.homing_pwm;
        }
      }
    }
    if (m->mode == PA_MODE_RUN) {
      int32_t target =
          (m->status & PA_FLAG_TIMEOUT) ? m->hold : pa_module_hu_to_counts(m, s->target);
      pwm = pa_pid_update(&m->pid, target, m->pos, in->lim_lo, in->lim_hi);
    }
  }
  /* The switches are the last word whatever the mode: never drive into a closed one. */
  if ((pwm < 0 && in->lim_lo) || (pwm > 0 && in->lim_hi)) pwm = 0;
  out->pwm = pwm;
  m->pwm = pwm;

  /* Feedback: at the configured rate (PERIOD x 10 ms, sent on the next 16 ms tick), and once
   * whenever CONTROL FEEDBACK asks. */
  m->fb_ms = add_ms(m->fb_ms);
  if (act & PA_ACT_FEEDBACK) {
    out->tx |= PA_TX_FEEDBACK;
    m->fb_ms = 0;
  } else if (s->feedback_period != 0u && m->fb_ms >= (uint16_t)(s->feedback_period * 10u)) {
    out->tx |= PA_TX_FEEDBACK;
    m->fb_ms = (uint16_t)(m->fb_ms - (uint16_t)(s->feedback_period * 10u));
    if (m->fb_ms >= (uint16_t)(s->feedback_period * 10u)) m->fb_ms = 0;
  }
  /* STATS follows HEARTBEAT by one tick: the firmware reads the controller's error registers
   * after the heartbeat is sent (outside the tick) and hands them in through pa_module_in. */
  if (m->stats_due) {
    m->stats_due = 0;
    m->tec = in->tec;
    m->rec = in->rec;
    m->eflg = in->eflg;
    m->rx_overflows = in->rx_overflows;
    out->tx |= PA_TX_STATS;
  }
  m->hb_ms = add_ms(m->hb_ms);
  if (m->hb_ms >= 1000u) {
    m->hb_ms = (uint16_t)(m->hb_ms - 1000u);
    out->tx |= PA_TX_HEARTBEAT;
    m->stats_due = 1;
  }
  m->ms = add_ms(m->ms);
  if (m->ms >= 1000u) {
    m->ms = (uint16_t)(m->ms - 1000u);
    ++m->uptime_s;
  }
}

static uint8_t flags_of(const pa_module* m) {
  return (uint8_t)((m->snap.flags & (PA_FLAG_ENABLED | PA_FLAG_ESTOP | PA_FLAG_HOLD)) | m->status);
}

int pa_module_frame(pa_module* m, uint8_t which, pa_frame* fr) {
  pa_msg msg;
  uint8_t i;
  msg.node = m->snap.node;
  msg.replace = 0;
  for (i = 0; i < PA_MAX_FIELDS; ++i) msg.f[i] = 0;
  switch (which) {
    case PA_TX_FEEDBACK:
      msg.kind = PA_K_FEEDBACK;
      msg.f[PA_FEEDBACK_POSITION] = pa_module_position_hu(m);
      msg.f[PA_FEEDBACK_TARGET] = m->snap.target;
      msg.f[PA_FEEDBACK_FLAGS] = flags_of(m);
      msg.f[PA_FEEDBACK_RX_OVERFLOWS] = m->core.rx_overflows;
      msg.f[PA_FEEDBACK_REJECTS] = m->snap.rejects > 255u ? 255 : m->snap.rejects; /* 8 bits */
      msg.f[PA_FEEDBACK_SEQ] = m->fb_seq++;
      break;
    case PA_TX_HEARTBEAT:
      msg.kind = PA_K_HEARTBEAT;
      msg.f[PA_HEARTBEAT_VERSION] = PA_PROTOCOL_VERSION;
      msg.f[PA_HEARTBEAT_LAYOUT_HASH] = (int32_t)PA_LAYOUT_HASH;
      msg.f[PA_HEARTBEAT_STATE] = flags_of(m);
      msg.f[PA_HEARTBEAT_UPTIME] = m->uptime_s;
      break;
    case PA_TX_STATS:
      msg.kind = PA_K_STATS;
      msg.f[PA_STATS_TEC] = m->tec;
      msg.f[PA_STATS_REC] = m->rec;
      msg.f[PA_STATS_EFLG] = m->eflg;
      msg.f[PA_STATS_RX_OVERFLOWS] = m->rx_overflows;
      msg.f[PA_STATS_REJECTS] = m->snap.rejects;
      msg.f[PA_STATS_SEQ] = m->stats_seq++;
      break;
    case PA_TX_IDENT:
      msg.kind = PA_K_IDENT;
      msg.f[PA_IDENT_UID] = (int32_t)m->cfg.uid;
      msg.f[PA_IDENT_COL] = m->snap.col;
      msg.f[PA_IDENT_ROW] = m->snap.row;
      msg.f[PA_IDENT_COLS_M1] = m->snap.cols_m1;
      msg.f[PA_IDENT_ROWS_M1] = m->snap.rows_m1;
      break;
    default:
      return -1;
  }
  return pa_encode(&msg, fr, 0) < 0 ? -1 : 0;
}

void pa_module_cfg(const pa_module* m, pa_nano_cfg* cfg) {
  const pa_module_snap* s = &m->snap;
  *cfg = m->cfg;
  cfg->node = s->node;
  cfg->col = s->col;
  cfg->row = s->row;
  cfg->cols_m1 = s->cols_m1;
  cfg->rows_m1 = s->rows_m1;
  cfg->level = s->level;
  cfg->lim_min = s->lim_min;
  cfg->lim_max = s->lim_max;
  cfg->timeout_ms = s->timeout_ms;
  cfg->kp = s->kp;
  cfg->ki = s->ki;
  cfg->kd = s->kd;
  cfg->feedback_period = s->feedback_period;
}
