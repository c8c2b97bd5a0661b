/* The Nano module's logic around pa_core: homing, limits, timeout, PID, feedback, heartbeat,
 * stats. */
/*
 * Hardware-free C99 (compiled unchanged for the host tests and the ATmega328P). Two sides:
 *  - the receive side, pa_module_rx(), hands each frame to the shared pa_core_handle()
 *    (decode, evaluate, accumulate) and records the requested actions; the Nano firmware calls
 *    it from its main loop for the frames its receive interrupt queued in a RAM ring;
 *  - the control side, pa_module_tick(), runs every 16 ms on a snapshot taken by
 *    pa_module_sync() (called with reception blocked if the receive side runs in an interrupt),
 *    so a long control computation only delays frames in the ring, it never loses them.
 * The control side never writes pa_core, except rx_overflows, which only the driver sets.
 */
#ifndef PA_NANO_MODULE_H
#define PA_NANO_MODULE_H

#include <stdint.h>               /* int32_t, uint8_t */
#include "pinarray/module_core.h" /* pa_core, pa_core_handle, PA_ACT_* */
#include "pinarray/protocol.h"    /* pa_frame, PA_FLAG_* */
#include "config.h"               /* pa_nano_cfg */
#include "pid.h"                  /* pa_pid */

#ifdef __cplusplus
extern "C" {
#endif

enum pa_mode { PA_MODE_IDLE = 0, PA_MODE_HOMING = 1, PA_MODE_RUN = 2 };

/* Frames the control side asks the firmware to send (bits of pa_module_out.tx). */
enum pa_tx {
  PA_TX_FEEDBACK = 0x01,
  PA_TX_HEARTBEAT = 0x02,
  PA_TX_IDENT = 0x04,
  PA_TX_STATS = 0x08 /* the tick after each HEARTBEAT, with the counters of that tick's input */
};

typedef struct pa_module_in {
  int32_t enc;        /* encoder count, free running */
  uint8_t lim_lo;     /* lower limit switch pressed */
  uint8_t lim_hi;     /* upper limit switch pressed */
  uint8_t lo_hit;     /* the lower switch closed since the last tick ... */
  int32_t lo_hit_enc; /* ... at this encoder count (latched in the encoder interrupt): homing
                       * zeroes there, not where the slider stopped after overrunning it */
  /* CAN controller state for STATS: the firmware reads the MCP2515 right after it sends
   * HEARTBEAT, so the values of the tick after it are the ones STATS reports. */
  uint8_t tec, rec, eflg;
  uint16_t rx_overflows; /* saturating total since reset */
} pa_module_in;

typedef struct pa_module_out {
  int16_t pwm;      /* -255..255: > 0 drives up (away from the lower switch) */
  uint8_t brake;    /* 1: both bridge inputs high (e-stop); pwm is 0 then */
  uint8_t tx;       /* PA_TX_* bits */
  uint8_t refilter; /* node id changed: reprogram the acceptance filters */
  uint8_t save;     /* write pa_module_cfg() to EEPROM */
} pa_module_out;

/* What the control side sees of the receive side, copied atomically. */
typedef struct pa_module_snap {
  uint32_t frames;
  uint16_t target; /* hu */
  uint8_t flags;   /* pa_core flags: ENABLED, ESTOP, HOLD */
  uint8_t pending; /* PA_ACT_* since the last sync */
  uint8_t node;
  uint8_t feedback_period;
  uint16_t timeout_ms;
  uint16_t kp, ki, kd;
  uint16_t level, lim_min, lim_max;
  uint8_t col, row, cols_m1, rows_m1;
  uint16_t rejects;
} pa_module_snap;

typedef struct pa_module {
  pa_core core;             /* receive side */
  volatile uint8_t pending; /* PA_ACT_* accumulated by pa_module_rx */
  pa_module_snap snap;      /* control side from here on */
  pa_nano_cfg cfg;
  pa_pid pid;
  uint32_t cps; /* encoder counts per stroke */
  int32_t zero; /* encoder count at the lower limit switch */
  int32_t pos;  /* counts above the lower limit (valid when homed) */
  int32_t hold; /* counts held while timed out */
  uint32_t last_frames;
  uint16_t idle_ms, homing_ms, fb_ms, hb_ms, ms;
  uint16_t uptime_s;
  uint8_t status; /* PA_FLAG_HOMED, LIMIT_LO, LIMIT_HI, TIMEOUT, FAULT */
  uint8_t mode;   /* enum pa_mode */
  uint8_t fb_seq;
  uint8_t stats_seq;
  uint8_t stats_due; /* HEARTBEAT went out on the last tick: STATS on this one */
  uint8_t tec, rec, eflg;
  uint16_t rx_overflows; /* as last given in pa_module_in */
  int16_t pwm;           /* last command */
} pa_module;

void pa_module_init(pa_module* m, const pa_nano_cfg* cfg);
/* Receive side: one frame from the bus. Returns the PA_ACT_* bits of pa_core_handle(). */
uint8_t pa_module_rx(pa_module* m, const pa_frame* fr);
/* Copy the receive side's state for the control side; call with reception blocked. */
void pa_module_sync(pa_module* m);
/* Control side, every PA_PID_PERIOD_MS. */
void pa_module_tick(pa_module* m, const pa_module_in* in, pa_module_out* out);
/* Build an outgoing frame (which: one PA_TX_* bit). Returns 0, or -1 for an unknown kind. */
int pa_module_frame(pa_module* m, uint8_t which, pa_frame* fr);
/* Present configuration (for CFG_SAVE), as the control side knows it. */
void pa_module_cfg(const pa_module* m, pa_nano_cfg* cfg);
/* Position in hu (0 = lower limit), saturated to 0..65535; 0 when not homed. */
uint16_t pa_module_position_hu(const pa_module* m);
/* Counts for a position in hu, and back. */
int32_t pa_module_hu_to_counts(const pa_module* m, uint16_t hu);

#ifdef __cplusplus
}
#endif
#endif /* PA_NANO_MODULE_H */
