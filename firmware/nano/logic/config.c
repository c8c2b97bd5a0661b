/* Configuration defaults and the CRC-checked EEPROM image of the Nano module. */
#include "config.h" /* pa_nano_cfg, PA_CFG_* */

void pa_cfg_defaults(pa_nano_cfg* c, uint32_t uid) {
  c->uid = uid;
  c->node = 127u; /* unassigned until CFG_ASSIGN */
  c->col = 0;
  c->row = 0;
  c->cols_m1 = 0;
  c->rows_m1 = 0;
  c->level = 0x8000u;
  c->lim_min = 0;
  c->lim_max = 0xFFFFu;
  c->timeout_ms = 0;
  c->kp = 320; /* 1.25 PWM per count */
  c->ki = 256; /* 1.0 PWM per count-second */
  c->kd = 6;   /* 0.023 PWM s per count (tuned at CPR 280: 35 mm step settles in 0.35 s) */
  c->cpr = PA_NANO_CPR;
  c->pitch_um = 2500;
  c->stroke_um = 70000u;
  c->homing_pwm = 128;
  c->homing_timeout_ms = 4000;
  c->can_kbps = PA_NANO_CAN_KBPS;
  c->xtal_mhz = PA_NANO_XTAL_MHZ;
  c->feedback_period = 0;
}

uint16_t pa_crc16(const uint8_t* p, uint8_t n) {
  uint16_t crc = 0xFFFFu;
  uint8_t i, b;
  for (i = 0; i < n; ++i) {
    crc ^= (uint16_t)((uint16_t)p[i] << 8);
    for (b = 0; b < 8u; ++b) {
      crc = (uint16_t)((crc & 0x8000u) ? (((unsigned)crc << 1) ^ 0x1021u) : ((unsigned)crc << 1));
    }
  }
  return crc;
}

static void put16(uint8_t* p, uint16_t v) {
  p[0] = (uint8_t)v;
  p[1] = (uint8_t)(v >> 8);
}
static uint16_t get16(const uint8_t* p) {
  return (uint16_t)(p[0] | ((uint16_t)p[1] << 8));
}

void pa_cfg_pack(const pa_nano_cfg* c, uint8_t img[PA_CFG_SIZE]) {
  uint8_t i;
  for (i = 0; i < PA_CFG_SIZE; ++i) img[i] = 0;
  img[0] = PA_CFG_MAGIC;
  img[1] = PA_CFG_VERSION;
  put16(img + 2, (uint16_t)c->uid);
  put16(img + 4, (uint16_t)(c->uid >> 16));
  img[6] = c->node;
  img[7] = c->col;
  img[8] = c->row;
  img[9] = c->cols_m1;
  img[10] = c->rows_m1;
  put16(img + 11, c->level);
  put16(img + 13, c->lim_min);
  put16(img + 15, c->lim_max);
  put16(img + 17, c->timeout_ms);
  put16(img + 19, c->kp);
  put16(img + 21, c->ki);
  put16(img + 23, c->kd);
  put16(img + 25, c->cpr);
  put16(img + 27, c->pitch_um);
  put16(img + 29, (uint16_t)c->stroke_um);
  put16(img + 31, (uint16_t)(c->stroke_um >> 16));
  img[33] = c->homing_pwm;
  put16(img + 34, c->homing_timeout_ms);
  put16(img + 36, c->can_kbps);
  img[38] = c->xtal_mhz;
  img[39] = c->feedback_period;
  put16(img + 40, pa_crc16(img, PA_CFG_SIZE - 2u));
}

int pa_cfg_unpack(const uint8_t img[PA_CFG_SIZE], pa_nano_cfg* c) {
  pa_nano_cfg t;
  uint16_t kbps;
  if (img[0] != PA_CFG_MAGIC || img[1] != PA_CFG_VERSION) return -1;
  if (get16(img + 40) != pa_crc16(img, PA_CFG_SIZE - 2u)) return -1;
  t.uid = (uint32_t)get16(img + 2) | ((uint32_t)get16(img + 4) << 16);
  t.node = img[6];
  t.col = img[7];
  t.row = img[8];
  t.cols_m1 = img[9];
  t.rows_m1 = img[10];
  t.level = get16(img + 11);
  t.lim_min = get16(img + 13);
  t.lim_max = get16(img + 15);
  t.timeout_ms = get16(img + 17);
  t.kp = get16(img + 19);
  t.ki = get16(img + 21);
  t.kd = get16(img + 23);
  t.cpr = get16(img + 25);
  t.pitch_um = get16(img + 27);
  t.stroke_um = (uint32_t)get16(img + 29) | ((uint32_t)get16(img + 31) << 16);
  t.homing_pwm = img[33];
  t.homing_timeout_ms = get16(img + 34);
  t.can_kbps = get16(img + 36);
  t.xtal_mhz = img[38];
  t.feedback_period = img[39];
  kbps = t.can_kbps;
  /* A valid CRC over nonsense is still nonsense: check what would break the module. */
  if (t.node == 0u || t.node > 127u || t.col > t.cols_m1 || t.row > t.rows_m1 ||
      t.lim_min > t.lim_max || t.cpr == 0u || t.pitch_um == 0u || t.stroke_um == 0u ||
      t.stroke_um > 1000000u || (kbps != 125u && kbps != 250u && kbps != 500u && kbps != 1000u) ||
      (t.xtal_mhz != 8u && t.xtal_mhz != 16u)) {
    return -1;
  }
  *c = t;
  return 0;
}

uint32_t pa_cfg_counts_per_stroke(const pa_nano_cfg* c) {
  uint32_t pitch = c->pitch_um ? c->pitch_um : 1u;
  /* Whole turns, then the fraction: cpr x (stroke % pitch) < 2^32, no 64-bit arithmetic. */
  uint32_t n =
      (uint32_t)c->cpr * (c->stroke_um / pitch) + (uint32_t)c->cpr * (c->stroke_um % pitch) / pitch;
  return n ? n : 1u;
}
