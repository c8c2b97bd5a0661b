/* simavr harness: the real firmware .elf with a simulated MCP2515, encoder, switches, motor. */
#ifndef PA_HARNESS_H
#define PA_HARNESS_H

#include <stdint.h>            /* uint64_t */
#include <simavr/sim_avr.h>    /* avr_t */
#include <simavr/sim_elf.h>    /* elf_firmware_t */
#include "mcp2515_sim.h"       /* mcp_sim */
#include "motor_model.h"       /* pa_motor_model */
#include "pinarray/protocol.h" /* pa_frame */

#ifdef __cplusplus
extern "C" {
#endif

#define H_MAX_FRAMES 12000
#define H_MAX_FN 4

typedef struct h_fn { /* a function timed by entry address and stack depth */
  uint32_t addr;
  int active;
  uint16_t sp0;
  uint64_t t0;
  uint64_t last, min, max, sum, n;
  int polluted; /* an interrupt vector ran inside: the sample is not the function alone */
} h_fn;

typedef struct harness {
  avr_t* avr;
  elf_firmware_t fw;
  mcp_sim mcp;
  /* Frames to deliver: at[i] is the cycle the frame's EOF ends on the bus. */
  pa_frame q[H_MAX_FRAMES];
  uint64_t at[H_MAX_FRAMES];
  int qn, qi;
  uint64_t int_at[H_MAX_FRAMES];  /* when each delivered frame asserted/was pending on INT */
  int8_t rx_result[H_MAX_FRAMES]; /* mcp_sim_receive: 1 stored, 0 filtered, -1 overflow */
  uint64_t done_at[H_MAX_FRAMES]; /* trace pin: frame accumulated */
  int ndone;
  /* Motor model (closed loop) or a constant-speed encoder. */
  int motor_on;
  pa_motor_model mm;
  uint64_t next_motor;
  int enc_const; /* constant speed: edge every enc_period cycles */
  double enc_period, enc_next;
  int32_t enc_count; /* count the pins show */
  int lim_lo, lim_hi;
  h_fn fn[H_MAX_FN];
  int nfn;
  uint32_t probe; /* data address of pa_probe[] */
  uint32_t end_bss;
  /* Optional: called after every instruction with its address and cycles (profiling). */
  void (*on_step)(struct harness* h, uint32_t pc, uint64_t cycles);
} harness;

int h_init(harness* h, const char* elf, const uint8_t* eeprom, int eesize);
uint32_t h_sym(const harness* h, const char* name);
void h_run_until(harness* h, uint64_t cycle);
void h_run_ms(harness* h, double ms);
/* Queue a frame to end on the bus at `cycle` (after the previous one). */
void h_queue(harness* h, const pa_frame* f, uint64_t cycle);
/* Queue and run until it has been accumulated (or timeout_ms). */
int h_send(harness* h, const pa_frame* f, double timeout_ms);
/* Firmware state through pa_probe. */
int32_t h_acc(const harness* h);
uint8_t h_rx_overflows(const harness* h);
uint16_t h_rejects(const harness* h);
int32_t h_fw_enc(const harness* h);
/* Deepest fill of the firmware's receive ring (frames). */
uint8_t h_rx_hwm(const harness* h);
/* SPDR writes during a transfer (write collisions) since the start. */
uint32_t h_spi_collisions(void);
/* Motor command the firmware drives: duty -1..1, *brake when both inputs are high. */
double h_duty(const harness* h, int* brake);
void h_set_limits(harness* h, int lo, int hi);
/* Drive an input pin (declared externally driven, so pull-up writes do not override it). */
void h_pin(harness* h, char port, int bit, int v);
void h_set_enc(harness* h, int32_t count);
int h_track(harness* h, const char* fn_name);
/* Deepest stack use so far (stack painting), bytes. */
int h_stack_used(const harness* h);

#ifdef __cplusplus
}
#endif
#endif /* PA_HARNESS_H */
