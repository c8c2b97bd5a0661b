/* The module core: what a module does with each received frame (accumulate, latch, clear, ...). */
/*
 * Hardware-free C99: the Nano firmware, the daemon's simulated modules and pinarray-sim all run
 * this same code, so what the simulator shows is what the firmware would do. The firmware adds
 * the motor, encoder, PID, homing and EEPROM around it and acts on the returned PA_ACT_* bits.
 */
#ifndef PINARRAY_MODULE_CORE_H
#define PINARRAY_MODULE_CORE_H

#include <stdint.h>             /* int32_t, uint16_t */
#include "pinarray/protocol.h"  /* pa_frame, pa_msg */
#include "pinarray/term_eval.h" /* pa_geom */

#ifdef __cplusplus
extern "C" {
#endif

/* Things the core asks its host (firmware or simulator) to do, returned by pa_core_handle(). */
enum pa_action {
  PA_ACT_NONE = 0,
  PA_ACT_TARGET = 0x01,   /* the display target changed */
  PA_ACT_FEEDBACK = 0x02, /* send a FEEDBACK frame now */
  PA_ACT_IDENT = 0x04,    /* send an IDENT frame now */
  PA_ACT_HOME = 0x08,     /* start homing */
  PA_ACT_SAVE = 0x10,     /* store the configuration in EEPROM */
  PA_ACT_CONFIG = 0x20,   /* geometry, gains or limits changed */
  PA_ACT_MOTOR = 0x40     /* enable/disable/e-stop changed */
};

typedef struct pa_core {
  pa_geom geom;
  uint32_t uid;
  uint8_t node;            /* 1..127; 127 = not yet assigned */
  uint8_t flags;           /* PA_FLAG_* */
  uint8_t hold;            /* display frozen until LATCH (latched plan) */
  uint8_t feedback_period; /* x 10 ms, 0 = only on request */
  int32_t acc;             /* accumulated shape at this module, hu */
  int32_t shown;           /* what the display follows, hu */
  /* frames handled (decoded and meant for this module); here, so that everything a term
   * touches is within 64 bytes of the start (one AVR pointer with displacements). */
  uint32_t frames;
  uint16_t level; /* height of a zero accumulator, hu (default half stroke) */
  uint16_t lim_min, lim_max;
  uint16_t timeout_ms;  /* command timeout, 0 = none */
  uint16_t kp, ki, kd;  /* Q8.8 */
  uint16_t host_seq;    /* last host heartbeat sequence */
  uint16_t rejects;     /* saturating count of frames that did not decode (0..65535) */
  uint8_t rx_overflows; /* set by the driver */
} pa_core;

/* Defaults: node as given, 1x1 array at (0, 0), level half stroke, full limits, no timeout. */
void pa_core_init(pa_core* c, uint32_t uid, uint8_t node);
/* Set geometry; returns 0 or -1 (then the old geometry stays). */
int pa_core_set_geometry(pa_core* c, uint8_t x, uint8_t y, uint16_t cols, uint16_t rows);
/* Handle one received frame; returns PA_ACT_* bits. Frames not for this node are ignored,
 * frames that do not decode are counted in rejects and change nothing else. */
uint8_t pa_core_handle(pa_core* c, const pa_frame* fr);
/* Handle an already decoded message (the decode result was PA_OK). */
uint8_t pa_core_apply(pa_core* c, const pa_msg* m);
/* The position target the display follows, hu: level + shown, clamped to the limits. */
uint16_t pa_core_target(const pa_core* c);

#ifdef __cplusplus
}
#endif
#endif /* PINARRAY_MODULE_CORE_H */
