/* Frame codec for the layout in pinarray/protocol.h: total decode, saturating encode. */
#include "pinarray/protocol.h" /* pa_frame, pa_msg, PA_KINDS, PA_FIELDS_* */

#ifdef __AVR__
#include <avr/pgmspace.h> /* PROGMEM, pgm_read_byte: the tables stay in flash, not RAM */
#define PA_ROM PROGMEM
#define PA_ROM_BYTE(p) pgm_read_byte(p)
#else
#define PA_ROM
#define PA_ROM_BYTE(p) (*(p))
#endif

/* Per kind: function code, opcode/form (0xFF: none), DLC (0xFF: any). */
typedef struct {
  uint8_t fc, op, dlc;
} pa_kind_info;

#define PA_X_INFO(k, fc, op, dlc, doc) {(uint8_t)(fc), (uint8_t)(op), (uint8_t)(dlc)},
static const pa_kind_info pa_kinds[PA_K_COUNT] PA_ROM = {{0xFF, 0xFF, 0xFF}, PA_KINDS(PA_X_INFO)};
#undef PA_X_INFO

/* Bits of data byte b inside the field [s, s + w). Constant-folded into the mask table. */
#define PA_BM(s, w, b)                                                        \
  (((s) + (w) <= (b)*8 || (s) >= (b)*8 + 8)                                   \
       ? 0u                                                                   \
       : ((0xFFu << ((s) > (b)*8 ? (s) - (b)*8 : 0)) &                        \
          (0xFFu >> ((s) + (w) < (b)*8 + 8 ? (b)*8 + 8 - ((s) + (w)) : 0))) & \
             0xFFu)
#define PA_XBM0(k, n, s, w, g, lo, hi, sc, u, d) | PA_BM(s, w, 0)
#define PA_XBM1(k, n, s, w, g, lo, hi, sc, u, d) | PA_BM(s, w, 1)
#define PA_XBM2(k, n, s, w, g, lo, hi, sc, u, d) | PA_BM(s, w, 2)
#define PA_XBM3(k, n, s, w, g, lo, hi, sc, u, d) | PA_BM(s, w, 3)
#define PA_XBM4(k, n, s, w, g, lo, hi, sc, u, d) | PA_BM(s, w, 4)
#define PA_XBM5(k, n, s, w, g, lo, hi, sc, u, d) | PA_BM(s, w, 5)
#define PA_XBM6(k, n, s, w, g, lo, hi, sc, u, d) | PA_BM(s, w, 6)
#define PA_XBM7(k, n, s, w, g, lo, hi, sc, u, d) | PA_BM(s, w, 7)
/* The opcode byte of CONTROL and CONFIG kinds counts as used. */
#define PA_OPBYTE(fc) (((fc) == PA_FC_CONTROL || (fc) == PA_FC_CONFIG) ? 0xFFu : 0u)
#define PA_OPBYTE_OR(fc) | PA_OPBYTE(fc)

#if defined(__GNUC__)
#define PA_INLINE static inline __attribute__((always_inline))
#else
#define PA_INLINE static inline
#endif

/* Read width (1..32) bits at bit start; (start % 8) + width <= 32 for every field (tested).
 * Always called with constants, so it folds to byte loads and one short 16-bit shift for the
 * fields that fit 16 bits (the AVR shifts 32-bit values one bit per instruction). */
PA_INLINE uint32_t pa_get_bits(const uint8_t* d, uint8_t start, uint8_t width) {
  const uint8_t* p = d + (start >> 3);
  uint8_t sh = (uint8_t)(start & 7u);
  if (sh + width <= 8u) return (uint8_t)((uint8_t)(p[0] >> sh) & (uint8_t)(0xFFu >> (8u - width)));
  if (sh + width <= 16u) {
    uint16_t v = (uint16_t)(p[0] | ((uint16_t)p[1] << 8));
    return (uint16_t)((uint16_t)(v >> sh) & (uint16_t)(0xFFFFu >> (16u - width)));
  }
  {
    uint32_t v = (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16);
    if (sh + width > 24u) v |= (uint32_t)p[3] << 24;
    v >>= sh;
    if (width < 32u) v &= (((uint32_t)1u << width) - 1u);
    return v;
  }
}

static inline void pa_put_bits(uint8_t* d, uint8_t start, uint8_t width, uint32_t v) {
  uint8_t bit = start;
  uint8_t left = width;
  while (left > 0u) {
    uint8_t shift = (uint8_t)(bit & 7u);
    uint8_t take = (uint8_t)(8u - shift);
    uint8_t mask;
    if (take > left) take = left;
    mask = (uint8_t)(((1u << take) - 1u) << shift);
    d[bit >> 3] = (uint8_t)((d[bit >> 3] & (uint8_t)~mask) | (uint8_t)((v << shift) & mask));
    v >>= take;
    bit = (uint8_t)(bit + take);
    left = (uint8_t)(left - take);
  }
}

/* Raw field value from its bits: sign-extended when the field is signed. */
static inline int32_t pa_field_value(uint32_t bits, uint8_t width, uint8_t sgn) {
  if (sgn && width < 32u && (bits & ((uint32_t)1u << (width - 1u)))) {
    return (int32_t)(bits | ~((((uint32_t)1u << width) - 1u)));
  }
  return (int32_t)bits;
}

/* Unsigned fields 32 bits wide are bit patterns: full range, never clamped or rejected. */
#define PA_FULL32(w, g) ((w) >= 32 && !(g))
/* A field whose range is everything its bits can hold needs no check (folds to 1). */
#define PA_NATURAL(w, g, lo, hi)                                                           \
  ((g) ? ((long long)(lo) == -(1ll << ((w)-1)) && (long long)(hi) == (1ll << ((w)-1)) - 1) \
       : ((long long)(lo) == 0 && (long long)(hi) == (1ll << (w)) - 1))
#define PA_IN_RANGE(v, w, g, lo, hi) \
  (PA_FULL32(w, g) || PA_NATURAL(w, g, lo, hi) || ((v) >= (int32_t)(lo) && (v) <= (int32_t)(hi)))

#define PA_X_GET(k, name, s, w, g, lo, hi, sc, u, doc)                       \
  m->f[PA_##k##_##name] = pa_field_value(pa_get_bits(fr->data, s, w), w, g); \
  if (!PA_IN_RANGE(m->f[PA_##k##_##name], w, g, lo, hi)) bad = 1;
/* Reserved bits of byte b of kind k: constant masks from the field table. */
#define PA_RSV(d, k, fc, X, b) ((d)[b] & (uint8_t) ~(uint8_t)(0u X(fc) PA_FIELDS_##k(PA_XBM##b)))
#define PA_NOOP(fc) | 0u
#define PA_X_DECODE_CASE(k, fc, op, dlc, doc)                                               \
  case PA_K_##k:                                                                            \
    if (PA_RSV(fr->data, k, fc, PA_OPBYTE_OR, 0) | PA_RSV(fr->data, k, fc, PA_NOOP, 1) |    \
        PA_RSV(fr->data, k, fc, PA_NOOP, 2) | PA_RSV(fr->data, k, fc, PA_NOOP, 3) |         \
        PA_RSV(fr->data, k, fc, PA_NOOP, 4) | PA_RSV(fr->data, k, fc, PA_NOOP, 5) |         \
        PA_RSV(fr->data, k, fc, PA_NOOP, 6) | PA_RSV(fr->data, k, fc, PA_NOOP, 7)) {        \
      return pa_reject(m, PA_ERR_RESERVED);                                                 \
    }                                                                                       \
    PA_FIELDS_##k(PA_X_GET) for (i = PA_##k##_NFIELDS; i < PA_MAX_FIELDS; ++i) m->f[i] = 0; \
    break;

/* (function code, opcode/form) -> kind: a switch the compiler turns into a jump table or a
 * binary search, so the AVR RX path does not scan the kind table. */
#define PA_X_CASE(k, fc, op, dlc, doc)                   \
  case (((unsigned)(fc) << 8) | ((unsigned)(op)&0xFFu)): \
    return PA_K_##k;
static uint8_t pa_find_kind(uint8_t fc, uint8_t op) {
  switch (((unsigned)fc << 8) | op) {
    PA_KINDS(PA_X_CASE)
    default:
      return PA_K_NONE;
  }
}
#undef PA_X_CASE

/* A rejection: no kind, all fields zero. */
static int pa_reject(pa_msg* m, int status) {
  uint8_t i;
  m->kind = PA_K_NONE;
  for (i = 0; i < PA_MAX_FIELDS; ++i) m->f[i] = 0;
  return status;
}

/* The term forms 1..6 are the consecutive kinds T_DCT1D..T_WAVE: the RX fast path indexes them. */
typedef char pa_assert_term_order[(PA_K_T_WAVE - PA_K_T_DCT1D == 5) ? 1 : -1];

int pa_decode(const pa_frame* fr, pa_msg* m) {
  uint8_t i, fc, low, kind, dlc, bad = 0;
  m->kind = PA_K_NONE;
  m->node = 0;
  m->replace = 0;
  if (fr->id > 0x7FFu) return pa_reject(m, PA_ERR_ID);
  if (fr->dlc > 8u) return pa_reject(m, PA_ERR_DLC);
  fc = PA_ID_FC(fr->id);
  low = PA_ID_LOW(fr->id);
  switch (fc) {
    case PA_FC_ESTOP: /* never rejected: any length, any data stops the motor */
      (void)pa_reject(m, PA_OK);
      m->kind = PA_K_ESTOP;
      m->node = low;
      return PA_OK;
    case PA_FC_CONTROL:
    case PA_FC_CONFIG:
      if (fr->dlc != 8u) return pa_reject(m, PA_ERR_DLC);
      kind = pa_find_kind(fc, fr->data[0]);
      if (kind == PA_K_NONE) return pa_reject(m, PA_ERR_OPCODE);
      m->node = low;
      break;
    case PA_FC_TERM: {
      uint8_t form = (uint8_t)(low & ~PA_TERM_REPLACE);
      if (form < 1u || form > 6u) return pa_reject(m, PA_ERR_ID);
      kind = (uint8_t)(PA_K_T_DCT1D - 1u + form);
      m->replace = (uint8_t)((low & PA_TERM_REPLACE) ? 1u : 0u);
      break;
    }
    case PA_FC_SETPOINT:
    case PA_FC_FEEDBACK:
    case PA_FC_IDENT:
    case PA_FC_STATS:
    case PA_FC_HEARTBEAT:
      kind = pa_find_kind(fc, 0xFFu);
      m->node = low;
      break;
    default:
      return pa_reject(m, PA_ERR_ID);
  }
  dlc = PA_ROM_BYTE(&pa_kinds[kind].dlc);
  if (dlc != 0xFFu && fr->dlc != dlc) return pa_reject(m, PA_ERR_DLC);
  switch (kind) { PA_KINDS(PA_X_DECODE_CASE) default : break; }
  if (bad) return pa_reject(m, PA_ERR_RANGE);
  m->kind = kind;
  return PA_OK;
}

#define PA_X_PUT(k, name, s, w, g, lo, hi, sc, u, doc) \
  {                                                    \
    int32_t v = m->f[PA_##k##_##name];                 \
    if (!PA_FULL32(w, g)) {                            \
      if (v < (int32_t)(lo)) {                         \
        v = (int32_t)(lo);                             \
        clamp |= (uint8_t)(1u << PA_##k##_##name);     \
      } else if (v > (int32_t)(hi)) {                  \
        v = (int32_t)(hi);                             \
        clamp |= (uint8_t)(1u << PA_##k##_##name);     \
      }                                                \
    }                                                  \
    pa_put_bits(fr->data, s, w, (uint32_t)v);          \
  }
#define PA_X_ENCODE_CASE(k, fc, op, dlc, doc) \
  case PA_K_##k:                              \
    PA_FIELDS_##k(PA_X_PUT) break;

int pa_encode(const pa_msg* m, pa_frame* fr, uint8_t* clamped) {
  uint8_t i, fc, op, dlc, clamp = 0;
  fr->id = 0;
  fr->dlc = 0;
  for (i = 0; i < 8u; ++i) fr->data[i] = 0;
  if (clamped) *clamped = 0;
  if (m->kind == PA_K_NONE || m->kind >= PA_K_COUNT || m->node > PA_NODE_MAX) return PA_ERR_KIND;
  fc = PA_ROM_BYTE(&pa_kinds[m->kind].fc);
  op = PA_ROM_BYTE(&pa_kinds[m->kind].op);
  dlc = PA_ROM_BYTE(&pa_kinds[m->kind].dlc);
  if (fc == PA_FC_TERM) {
    fr->id = PA_ID(fc, (uint8_t)(op | (m->replace ? PA_TERM_REPLACE : 0u)));
  } else {
    fr->id = PA_ID(fc, m->node);
  }
  fr->dlc = (uint8_t)(dlc == 0xFFu ? 0u : dlc);
  if (fc == PA_FC_CONTROL || fc == PA_FC_CONFIG) fr->data[0] = op;
  switch (m->kind) { PA_KINDS(PA_X_ENCODE_CASE) default : break; }
  if (clamped) *clamped = clamp;
  return clamp ? PA_SATURATED : PA_OK;
}

#define PA_X_NF(k, fc, op, dlc, doc) (uint8_t) PA_##k##_NFIELDS,
static const uint8_t pa_nfields[PA_K_COUNT] PA_ROM = {0, PA_KINDS(PA_X_NF)};
#undef PA_X_NF

uint8_t pa_kind_nfields(uint8_t kind) {
  return kind < PA_K_COUNT ? PA_ROM_BYTE(&pa_nfields[kind]) : 0u;
}

#ifndef __AVR__
/* Names and the layout hash are for hosts (logs, tools, tests); the AVR carries the constant. */
const char* pa_kind_name(uint8_t kind) {
#define PA_X_NAME(k, fc, op, dlc, doc) #k,
  static const char* const names[PA_K_COUNT] = {"NONE", PA_KINDS(PA_X_NAME)};
#undef PA_X_NAME
  return kind < PA_K_COUNT ? names[kind] : "INVALID";
}

const char* pa_status_name(int status) {
  switch (status) {
    case PA_OK:
      return "ok";
    case PA_SATURATED:
      return "saturated";
    case PA_ERR_ID:
      return "unknown identifier";
    case PA_ERR_DLC:
      return "wrong data length";
    case PA_ERR_OPCODE:
      return "unknown opcode";
    case PA_ERR_RESERVED:
      return "reserved bit set";
    case PA_ERR_RANGE:
      return "field out of range";
    case PA_ERR_KIND:
      return "invalid kind or node";
    case PA_ERR_DIRECTION:
      return "wrong direction";
    default:
      return "unknown status";
  }
}

static uint32_t pa_fnv_bytes(uint32_t h, const void* p, unsigned n) {
  const uint8_t* b = (const uint8_t*)p;
  unsigned i;
  for (i = 0; i < n; ++i) {
    h ^= b[i];
    h *= 16777619u;
  }
  return h;
}
static uint32_t pa_fnv_str(uint32_t h, const char* s) {
  while (*s) h = pa_fnv_bytes(h, s++, 1);
  return pa_fnv_bytes(h, "", 1); /* terminator: "AB","C" differs from "A","BC" */
}
static uint32_t pa_fnv_u32(uint32_t h, uint32_t v) {
  uint8_t b[4];
  b[0] = (uint8_t)v;
  b[1] = (uint8_t)(v >> 8);
  b[2] = (uint8_t)(v >> 16);
  b[3] = (uint8_t)(v >> 24);
  return pa_fnv_bytes(h, b, 4);
}

/* A field's scale as round(scale * 2^40), 64 bits: a change of units changes the hash too. */
static uint32_t pa_fnv_scale(uint32_t h, double scale) {
  const uint64_t q = (uint64_t)(scale * 1099511627776.0 + 0.5);
  h = pa_fnv_u32(h, (uint32_t)q);
  return pa_fnv_u32(h, (uint32_t)(q >> 32));
}

uint32_t pa_layout_hash(void) {
  uint32_t h = 2166136261u;
#define PA_X_HK(k, fc, op, dlc, doc)          \
  h = pa_fnv_str(h, #k);                      \
  h = pa_fnv_u32(h, (uint32_t)(fc));          \
  h = pa_fnv_u32(h, (uint32_t)(int32_t)(op)); \
  h = pa_fnv_u32(h, (uint32_t)(int32_t)(dlc));
#define PA_X_HF(k, name, s, w, g, lo, hi, sc, u, doc) \
  h = pa_fnv_str(h, #k "." #name);                    \
  h = pa_fnv_u32(h, (uint32_t)(s));                   \
  h = pa_fnv_u32(h, (uint32_t)(w));                   \
  h = pa_fnv_u32(h, (uint32_t)(g));                   \
  h = pa_fnv_u32(h, (uint32_t)(lo));                  \
  h = pa_fnv_u32(h, (uint32_t)(hi));                  \
  h = pa_fnv_scale(h, sc);                            \
  h = pa_fnv_str(h, u);
  PA_KINDS(PA_X_HK)
  PA_FIELDS(PA_X_HF)
#undef PA_X_HK
#undef PA_X_HF
  return h;
}
#endif
