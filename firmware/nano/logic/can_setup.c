/* MCP2515 bit timing from crystal and rate, and acceptance filters from the frame layout. */
#include "can_setup.h"         /* pa_can_timing, pa_can_filters */
#include "pinarray/protocol.h" /* PA_ID, PA_FC_*, PA_FILTER_TERMS_* */

int pa_can_timing_for(uint8_t xtal_mhz, uint16_t kbps, pa_can_timing* t) {
  uint32_t fosc_khz = (uint32_t)xtal_mhz * 1000u;
  uint8_t brp;
  if ((xtal_mhz != 8u && xtal_mhz != 16u) ||
      (kbps != 125u && kbps != 250u && kbps != 500u && kbps != 1000u)) {
    return -1;
  }
  /* TQ = 2 (BRP + 1) / Fosc; take the smallest prescaler giving 8..16 TQ per bit. */
  for (brp = 0; brp < 64u; ++brp) {
    uint32_t div = 2u * ((uint32_t)brp + 1u) * kbps;
    uint32_t n;
    if (fosc_khz % div) continue;
    n = fosc_khz / div;
    if (n > 16u) continue;
    if (n < 8u && !(n == 4u && brp == 0u)) return -1;
    t->brp = brp;
    t->tq_per_bit = (uint8_t)n;
    t->sjw = 1;
    if (n == 4u) { /* 8 MHz, 1 Mbit/s: sync 1 + prop 1 + PS1 1 + PS2 1 */
      t->prseg = 1;
      t->ps1 = 1;
      t->ps2 = 1;
    } else {
      /* Sample point 87.5 % where PS2 >= 2 allows it (CiA 301), else 75 %. */
      uint8_t ps2 = (uint8_t)(n - (n * 7u + 4u) / 8u);
      uint8_t tseg1;
      if (ps2 < 2u) ps2 = 2u;
      tseg1 = (uint8_t)(n - 1u - ps2);
      t->ps2 = ps2;
      t->ps1 = (uint8_t)((tseg1 + 1u) / 2u);
      if (t->ps1 > 8u) t->ps1 = 8u;
      t->prseg = (uint8_t)(tseg1 - t->ps1);
    }
    t->cnf1 = (uint8_t)(((t->sjw - 1u) << 6) | t->brp);
    t->cnf2 = (uint8_t)(0x80u | ((t->ps1 - 1u) << 3) | (t->prseg - 1u)); /* BTLMODE, 1 sample */
    t->cnf3 = (uint8_t)(t->ps2 - 1u);
    return n == 4u ? 1 : 0;
  }
  return -1;
}

void pa_can_filters_for(uint8_t node, pa_can_filters* f) {
  f->mask[0] = PA_FILTER_TERMS_MASK;
  f->filt[0] = PA_FILTER_TERMS_ID;
  f->filt[1] = PA_ID(PA_FC_ESTOP, 0);
  f->mask[1] = 0x6FFu;
  f->filt[2] = PA_ID(PA_FC_CONTROL, node);
  f->filt[3] = PA_ID(PA_FC_CONTROL, PA_NODE_ALL);
  f->filt[4] = PA_ID(PA_FC_CONFIG, node);
  f->filt[5] = PA_ID(PA_FC_CONFIG, PA_NODE_ALL);
}

int pa_can_filters_accept(const pa_can_filters* f, uint16_t id) {
  uint8_t i;
  for (i = 0; i < 6u; ++i) {
    uint16_t m = f->mask[i < 2u ? 0 : 1];
    if (((id ^ f->filt[i]) & m) == 0u) return 1;
  }
  return 0;
}
