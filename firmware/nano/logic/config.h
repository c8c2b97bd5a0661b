/* The module's persistent configuration: defaults, and the EEPROM image with its CRC. */
/*
 * The image is an explicit little-endian byte layout (not a struct dump), so the host tests, the
 * simavr harness (which preloads EEPROM) and the AVR agree byte for byte. A blank (0xFF) or
 * corrupted EEPROM fails the CRC check and the module starts from the defaults.
 */
#ifndef PA_NANO_CONFIG_H
#define PA_NANO_CONFIG_H

#include <stdint.h> /* uint8_t, uint16_t, uint32_t */

#ifdef __cplusplus
extern "C" {
#endif

/* Build-time defaults (cmake -DPA_NANO_CPR=... etc. forwards them as definitions). */
#ifndef PA_NANO_CPR
#define PA_NANO_CPR 280 /* encoder counts per output revolution: 7 PPR Hall x 4 edges x 1:10 */
#endif
#ifndef PA_NANO_CAN_KBPS
#define PA_NANO_CAN_KBPS 1000
#endif
#ifndef PA_NANO_XTAL_MHZ
#define PA_NANO_XTAL_MHZ 16 /* MCP2515 crystal: boards come with 8 or 16 MHz */
#endif

#define PA_CFG_MAGIC 0x50u /* 'P' */
#define PA_CFG_VERSION 1u
#define PA_CFG_SIZE 42u /* bytes of the EEPROM image, CRC included */

typedef struct pa_nano_cfg {
  uint32_t uid;     /* unique id, answered in IDENT, matched by CFG_ASSIGN */
  uint8_t node;     /* 1..127, 127 = unassigned */
  uint8_t col, row; /* module coordinates */
  uint8_t cols_m1, rows_m1;
  uint16_t level;            /* hu shown for a zero accumulator */
  uint16_t lim_min, lim_max; /* soft limits, hu */
  uint16_t timeout_ms;       /* command timeout, 0 = none */
  uint16_t kp, ki, kd;       /* Q8.8, units as CFG_PID */
  uint16_t cpr;              /* encoder counts per output (lead screw) revolution */
  uint16_t pitch_um;         /* lead screw pitch */
  uint32_t stroke_um;        /* usable stroke between the limit switches */
  uint8_t homing_pwm;        /* 0..255 duty while homing (downwards) */
  uint16_t homing_timeout_ms;
  uint16_t can_kbps;       /* 125, 250, 500, 1000 */
  uint8_t xtal_mhz;        /* 8 or 16 */
  uint8_t feedback_period; /* x 10 ms at boot, 0 = on request only */
} pa_nano_cfg;

/* The paper's module (N20 1:10, 2.5 mm pitch, 70 mm stroke) with gains tuned against the motor
 * model of tests/firmware (see docs/bench/firmware.md). */
void pa_cfg_defaults(pa_nano_cfg* c, uint32_t uid);
/* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over n bytes. */
uint16_t pa_crc16(const uint8_t* p, uint8_t n);
/* Serialise into img[PA_CFG_SIZE] (magic, version, fields, CRC). */
void pa_cfg_pack(const pa_nano_cfg* c, uint8_t img[PA_CFG_SIZE]);
/* 0 and *c filled, or -1 (bad magic, version, CRC or field range: *c untouched). */
int pa_cfg_unpack(const uint8_t img[PA_CFG_SIZE], pa_nano_cfg* c);
/* Encoder counts over the full stroke (cpr * stroke / pitch), at least 1. */
uint32_t pa_cfg_counts_per_stroke(const pa_nano_cfg* c);

#ifdef __cplusplus
}
#endif
#endif /* PA_NANO_CONFIG_H */
