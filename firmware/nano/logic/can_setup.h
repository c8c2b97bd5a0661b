/* MCP2515 settings derived from numbers, not registers: bit timing and acceptance filters. */
/*
 * Kept hardware-free so the host tests can check them against the frame layout (every
 * identifier a module must act on passes the filters) and against the bit-rate arithmetic.
 */
#ifndef PA_NANO_CAN_SETUP_H
#define PA_NANO_CAN_SETUP_H

#include <stdint.h> /* uint8_t, uint16_t */

#ifdef __cplusplus
extern "C" {
#endif

typedef struct pa_can_timing {
  uint8_t cnf1, cnf2, cnf3;                      /* MCP2515 register values */
  uint8_t brp, prseg, ps1, ps2, sjw, tq_per_bit; /* decoded, for logs and tests */
} pa_can_timing;

/* 0: in spec; 1: only possible below the datasheet's PS2 >= 2 TQ minimum (1 Mbit/s with an 8 MHz
 * crystal: 4 TQ per bit, as the widespread mcp_can tables use; prefer a 16 MHz crystal);
 * -1: no setting (unsupported rate or crystal). Sample point about 75..87.5 %. */
int pa_can_timing_for(uint8_t xtal_mhz, uint16_t kbps, pa_can_timing* t);

/* Acceptance masks and filters for node `node` (standard identifiers, 11 bits):
 * RXB0: mask 0x780, RXF0 = terms (PA_FILTER_TERMS_ID), RXF1 = every e-stop (function code 0).
 *   Terms are the high-rate traffic: with BUKT they roll over into RXB1, so both buffers
 *   absorb a term burst.
 * RXB1: mask 0x6FF (function codes 1 and 3 differ only in bit 8), RXF2 = CONTROL/SETPOINT to
 *   node, RXF3 = CONTROL/SETPOINT to all, RXF4 = CONFIG to node, RXF5 = CONFIG to all.
 *   The mask also passes IDENT (fc 6) for node and 0; the core ignores those. */
typedef struct pa_can_filters {
  uint16_t mask[2];
  uint16_t filt[6];
} pa_can_filters;
void pa_can_filters_for(uint8_t node, pa_can_filters* f);
/* Whether an identifier passes the filters (the MCP2515's rule, for tests and the simulator). */
int pa_can_filters_accept(const pa_can_filters* f, uint16_t id);

#ifdef __cplusplus
}
#endif
#endif /* PA_NANO_CAN_SETUP_H */
