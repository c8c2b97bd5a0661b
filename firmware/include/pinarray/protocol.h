/* pinarray frame layout: CAN identifiers and every frame's fields — the one source of truth. */
/*
 * This header is compiled unchanged into the AVR firmware (avr-gcc -std=c99), the daemon, the
 * planners, the simulator and the tests. It needs nothing beyond <stdint.h>. The DBC file
 * (docs/pinarray.dbc), the human table (docs/protocol.md) and the Python decoder are generated
 * from the PA_FIELDS_* tables below by tools/gen_protocol and checked by tests, never edited.
 *
 * Identifier (CAN 2.0A, 11 bits):  [10:7] function code   [6:0] node id, or term form.
 *   Lower identifiers win arbitration, so the function codes are ordered by urgency:
 *   e-stop, control, broadcast terms, sequential setpoints, configuration, then what modules
 *   send back (feedback, ident, stats, heartbeat). The layout follows CANopen's COB-ID split so
 *   that one MCP2515 mask/filter pair selects "all terms" (mask 0x780, filter 0x100) and another
 *   "everything addressed to me" (mask 0x07F, filter = node id).
 *
 * Term identifiers: 0x100 | replace << 6 | form. replace = 1 clears the accumulator before the
 *   term is added, so a one-term shape stream (traveling wave, tracker RBF) needs one frame.
 *
 * Data bytes are little endian; field bit b is bit (b % 8) of byte (b / 8) (DBC "@1", Intel).
 * Encoding clamps every field to its range and says which fields it clamped; decoding is total:
 * any (id, dlc, 8 bytes) decode to a defined message or a defined rejection (enum pa_status).
 */
#ifndef PINARRAY_PROTOCOL_H
#define PINARRAY_PROTOCOL_H

#include <stdint.h> /* uint8_t, int32_t, ... */

#ifdef __cplusplus
extern "C" {
#endif

/* Bumped on any change of PA_KINDS or PA_FIELDS_*; modules report both in their heartbeat. */
#define PA_PROTOCOL_VERSION 2
/* FNV-1a 32 over the layout tables, scales and units included (pa_layout_hash()); a test
 * fails if it is stale. */
#define PA_LAYOUT_HASH 0x69bd11f8u

/* Physical units. One height unit (hu) is 2^-16 of the full stroke (70 mm -> 1.07 um). */
#define PA_HU_PER_STROKE 65536L
/* Term amplitudes are in units of 4 hu (2^-14 stroke): int16 covers +-2 strokes. */
#define PA_AMP_HU 4

/* Function codes: identifier bits [10:7]. */
enum pa_fc {
  PA_FC_ESTOP = 0,     /* host -> modules, node 0 = all; any DLC, any data: never rejected */
  PA_FC_CONTROL = 1,   /* host -> modules, node 0 = all; byte 0 = opcode */
  PA_FC_TERM = 2,      /* host -> all modules; low bits = form (+ replace flag) */
  PA_FC_SETPOINT = 3,  /* host -> one module: the sequential method */
  PA_FC_CONFIG = 4,    /* host -> one module (node 0 only for ASSIGN); byte 0 = opcode */
  PA_FC_FEEDBACK = 5,  /* module -> host */
  PA_FC_IDENT = 6,     /* module -> host, answer to CONTROL IDENTIFY */
  PA_FC_STATS = 13,    /* module -> host, CAN error state, right after each HEARTBEAT */
  PA_FC_HEARTBEAT = 14 /* module -> host, about 1 Hz, like CANopen's 0x700 + node */
};

#define PA_ID(fc, low) ((uint16_t)(((unsigned)(fc) << 7) | ((unsigned)(low)&0x7Fu)))
#define PA_ID_FC(id) ((uint8_t)(((id) >> 7) & 0x0Fu))
#define PA_ID_LOW(id) ((uint8_t)((id)&0x7Fu))
#define PA_TERM_REPLACE 0x40u /* in the low bits of a term identifier */
#define PA_NODE_ALL 0u
#define PA_NODE_MAX 127u
/* Acceptance filters a module programs into its MCP2515 (see firmware/src/mcp2515.c). */
#define PA_FILTER_TERMS_MASK 0x780u
#define PA_FILTER_TERMS_ID 0x100u

/*
 * Message kinds: X(KIND, function code, opcode or term form (-1: none), DLC (-1: any), doc).
 * For CONTROL and CONFIG the opcode is byte 0; for TERM it is the form in the identifier.
 */
#define PA_KINDS(X)                                                                       \
  X(ESTOP, 0, -1, -1, "emergency stop: motor off, latched until CONTROL ESTOP_RESET")     \
  X(CTL_CLEAR, 1, 1, 8, "zero the accumulator; HOLD=1 keeps the display until LATCH")     \
  X(CTL_LATCH, 1, 2, 8, "show the accumulated shape now (double-buffer swap, like SYNC)") \
  X(CTL_HOME, 1, 3, 8, "home against the lower limit switch")                             \
  X(CTL_ENABLE, 1, 4, 8, "enable the motor driver")                                       \
  X(CTL_DISABLE, 1, 5, 8, "disable the motor driver (coast)")                             \
  X(CTL_HOLD, 1, 6, 8, "hold the present position, ignore terms until CLEAR")             \
  X(CTL_FEEDBACK, 1, 7, 8, "send FEEDBACK once (PERIOD=0) or every PERIOD x 10 ms")       \
  X(CTL_HEARTBEAT, 1, 8, 8, "host heartbeat; resets every module's command timeout")      \
  X(CTL_IDENTIFY, 1, 9, 8, "answer with an IDENT frame")                                  \
  X(CTL_ESTOP_RESET, 1, 10, 8, "leave the e-stop state (motor stays disabled)")           \
  X(T_DCT1D, 2, 1, 8, "paper eq. 1: DCT-II term over the raster index n")                 \
  X(T_DCT2D, 2, 2, 8, "separable 2-D DCT-II term over (x, y)")                            \
  X(T_GABOR1D, 2, 3, 8, "paper eq. 3: periodic Gabor atom over the raster index n")       \
  X(T_GABOR2D, 2, 4, 8, "2-D Gabor atom over (x, y), isotropic Gaussian envelope")        \
  X(T_RBF, 2, 5, 8, "paper eq. 4: Gaussian radial basis function over (x, y)")            \
  X(T_WAVE, 2, 6, 8, "paper eq. 6: a sin(k n) + b cos(k n), the traveling-wave pair")     \
  X(SETPOINT, 3, -1, 8, "sequential method: this module's accumulator := VALUE")          \
  X(CFG_GEOMETRY, 4, 1, 8, "module coordinates and array size")                           \
  X(CFG_PID, 4, 2, 8, "position PID gains")                                               \
  X(CFG_LIMITS, 4, 3, 8, "soft limits and command timeout")                               \
  X(CFG_ASSIGN, 4, 4, 8, "to node 0: the module with UID takes NODE and (COL, ROW)")      \
  X(CFG_SAVE, 4, 5, 8, "store the configuration in EEPROM")                               \
  X(FEEDBACK, 5, -1, 8, "module state")                                                   \
  X(IDENT, 6, -1, 8, "module identity and geometry")                                      \
  X(HEARTBEAT, 14, -1, 8, "protocol version and layout hash the firmware was built with") \
  X(STATS, 13, -1, 8, "CAN controller error state and receive counters, after each HEARTBEAT")

enum pa_kind {
  PA_K_NONE = 0,
#define PA_X_KIND_ENUM(k, fc, op, dlc, doc) PA_K_##k,
  PA_KINDS(PA_X_KIND_ENUM)
#undef PA_X_KIND_ENUM
      PA_K_COUNT
};

/*
 * Fields: X(KIND, NAME, first bit, width, signed, lo, hi, scale, unit, doc)
 * lo..hi is the valid raw range (encode clamps to it, decode rejects outside it); the physical
 * value is raw x scale in unit. Bits not covered by a field are reserved and must be zero.
 * "stroke" is the full actuator stroke; "module" is the pitch between neighbouring modules;
 * "turn" is one full period of the cosine (2 pi rad).
 */
#define PA_FIELDS_ESTOP(X)
#define PA_FIELDS_CTL_CLEAR(X) \
  X(CTL_CLEAR, HOLD, 8, 1, 0, 0, 1, 1.0, "", "1: do not show terms until LATCH")
#define PA_FIELDS_CTL_LATCH(X)
#define PA_FIELDS_CTL_HOME(X)
#define PA_FIELDS_CTL_ENABLE(X)
#define PA_FIELDS_CTL_DISABLE(X)
#define PA_FIELDS_CTL_HOLD(X)
#define PA_FIELDS_CTL_FEEDBACK(X) \
  X(CTL_FEEDBACK, PERIOD, 8, 8, 0, 0, 255, 0.01, "s", "feedback period; 0 = once, now")
#define PA_FIELDS_CTL_HEARTBEAT(X) \
  X(CTL_HEARTBEAT, SEQ, 8, 16, 0, 0, 65535, 1.0, "", "sequence number")
#define PA_FIELDS_CTL_IDENTIFY(X)
#define PA_FIELDS_CTL_ESTOP_RESET(X)
#define PA_FIELDS_T_DCT1D(X)                                                         \
  X(T_DCT1D, A, 0, 16, 1, -32768, 32767, 6.103515625e-05, "stroke", "amplitude a_t") \
  X(T_DCT1D, T, 16, 16, 0, 0, 65535, 1.0, "", "frequency index t (k_t = pi t / 2N)")
#define PA_FIELDS_T_DCT2D(X)                                                          \
  X(T_DCT2D, A, 0, 16, 1, -32768, 32767, 6.103515625e-05, "stroke", "amplitude a_uv") \
  X(T_DCT2D, U, 16, 8, 0, 0, 255, 1.0, "", "frequency index along x")                 \
  X(T_DCT2D, V, 24, 8, 0, 0, 255, 1.0, "", "frequency index along y")
#define PA_FIELDS_T_GABOR1D(X)                                                             \
  X(T_GABOR1D, A, 0, 16, 1, -32768, 32767, 6.103515625e-05, "stroke", "amplitude a_t")     \
  X(T_GABOR1D, P, 16, 16, 0, 0, 65535, 1.52587890625e-05, "period", "position p_t / N")    \
  X(T_GABOR1D, K, 32, 12, 0, 0, 4095, 0.0001220703125, "turn/module", "frequency k_t / N") \
  X(T_GABOR1D, W, 44, 12, 0, 0, 4095, 1.0, "code",                                         \
    "envelope: 0 none; else M=(256+(W&255))*2^((W>>8)-6), sqrt(pi)N/s=M")                  \
  X(T_GABOR1D, PHI, 56, 8, 0, 0, 255, 0.00390625, "turn", "phase phi_t")
#define PA_FIELDS_T_GABOR2D(X)                                                          \
  X(T_GABOR2D, A, 0, 16, 1, -32768, 32767, 6.103515625e-05, "stroke", "amplitude")      \
  X(T_GABOR2D, W, 16, 8, 0, 0, 255, 1.0, "code",                                        \
    "envelope: 0 none; else M=(32+(W&31))*2^((W>>5)+4), 65536 sqrt(pi)/(2s)=M")         \
  X(T_GABOR2D, KY, 24, 8, 1, -128, 127, 0.00390625, "turn/module", "frequency along y") \
  X(T_GABOR2D, PX, 32, 9, 0, 0, 511, 0.5, "module", "centre x")                         \
  X(T_GABOR2D, PY, 41, 9, 0, 0, 511, 0.5, "module", "centre y")                         \
  X(T_GABOR2D, KX, 50, 7, 0, 0, 127, 0.00390625, "turn/module", "frequency along x")    \
  X(T_GABOR2D, PHI, 57, 7, 0, 0, 127, 0.0078125, "turn", "phase")
#define PA_FIELDS_T_RBF(X)                                                                         \
  X(T_RBF, A, 0, 16, 1, -32768, 32767, 6.103515625e-05, "stroke", "amplitude a_t")                 \
  X(T_RBF, W, 16, 16, 0, 0, 65535, 1.0, "code", "inverse width: sigma = 16384/W module; 0 = flat") \
  X(T_RBF, DX, 32, 16, 1, -32768, 32767, 0.015625, "module", "centre d_x")                         \
  X(T_RBF, DY, 48, 16, 1, -32768, 32767, 0.015625, "module", "centre d_y")
#define PA_FIELDS_T_WAVE(X)                                                           \
  X(T_WAVE, K, 0, 32, 0, 0, 4294967295, 2.3283064365386963e-10, "turn/module", "k_N") \
  X(T_WAVE, A, 32, 16, 1, -32768, 32767, 6.103515625e-05, "stroke", "a (sin part)")   \
  X(T_WAVE, B, 48, 16, 1, -32768, 32767, 6.103515625e-05, "stroke", "b (cos part)")
#define PA_FIELDS_SETPOINT(X) \
  X(SETPOINT, VALUE, 0, 32, 1, -131072, 131072, 1.52587890625e-05, "stroke", "height above LEVEL")
#define PA_FIELDS_CFG_GEOMETRY(X)                                                 \
  X(CFG_GEOMETRY, COL, 8, 8, 0, 0, 255, 1.0, "module", "column x of this module") \
  X(CFG_GEOMETRY, ROW, 16, 8, 0, 0, 255, 1.0, "module", "row y of this module")   \
  X(CFG_GEOMETRY, COLS_M1, 24, 8, 0, 0, 255, 1.0, "", "array columns - 1")        \
  X(CFG_GEOMETRY, ROWS_M1, 32, 8, 0, 0, 255, 1.0, "", "array rows - 1")           \
  X(CFG_GEOMETRY, LEVEL, 40, 16, 0, 0, 65535, 1.52587890625e-05, "stroke",        \
    "height shown for a zero accumulator")
#define PA_FIELDS_CFG_PID(X)                                                        \
  X(CFG_PID, KP, 8, 16, 0, 0, 65535, 0.00390625, "pwm/count", "proportional gain")  \
  X(CFG_PID, KI, 24, 16, 0, 0, 65535, 0.00390625, "pwm/(count s)", "integral gain") \
  X(CFG_PID, KD, 40, 16, 0, 0, 65535, 0.00390625, "pwm s/count", "derivative gain")
#define PA_FIELDS_CFG_LIMITS(X)                                                            \
  X(CFG_LIMITS, MIN, 8, 16, 0, 0, 65535, 1.52587890625e-05, "stroke", "lower soft limit")  \
  X(CFG_LIMITS, MAX, 24, 16, 0, 0, 65535, 1.52587890625e-05, "stroke", "upper soft limit") \
  X(CFG_LIMITS, TIMEOUT, 40, 16, 0, 0, 65535, 0.001, "s", "command timeout; 0 = none")
#define PA_FIELDS_CFG_ASSIGN(X)                                                             \
  X(CFG_ASSIGN, UID, 8, 32, 0, 0, 4294967295, 1.0, "", "unique id of the module to assign") \
  X(CFG_ASSIGN, NODE, 40, 7, 0, 1, 127, 1.0, "", "new node id")                             \
  X(CFG_ASSIGN, COL, 48, 8, 0, 0, 255, 1.0, "module", "column x")                           \
  X(CFG_ASSIGN, ROW, 56, 8, 0, 0, 255, 1.0, "module", "row y")
#define PA_FIELDS_CFG_SAVE(X)
#define PA_FIELDS_FEEDBACK(X)                                                                 \
  X(FEEDBACK, POSITION, 0, 16, 0, 0, 65535, 1.52587890625e-05, "stroke", "measured position") \
  X(FEEDBACK, TARGET, 16, 16, 0, 0, 65535, 1.52587890625e-05, "stroke", "position target")    \
  X(FEEDBACK, FLAGS, 32, 8, 0, 0, 255, 1.0, "", "PA_FLAG_* bits")                             \
  X(FEEDBACK, RX_OVERFLOWS, 40, 8, 0, 0, 255, 1.0, "", "MCP2515 RX overflows (saturating)")   \
  X(FEEDBACK, REJECTS, 48, 8, 0, 0, 255, 1.0, "", "frames rejected by decode (saturating)")   \
  X(FEEDBACK, SEQ, 56, 8, 0, 0, 255, 1.0, "", "feedback sequence number")
#define PA_FIELDS_IDENT(X)                                          \
  X(IDENT, UID, 0, 32, 0, 0, 4294967295, 1.0, "", "unique id")      \
  X(IDENT, COL, 32, 8, 0, 0, 255, 1.0, "module", "column x")        \
  X(IDENT, ROW, 40, 8, 0, 0, 255, 1.0, "module", "row y")           \
  X(IDENT, COLS_M1, 48, 8, 0, 0, 255, 1.0, "", "array columns - 1") \
  X(IDENT, ROWS_M1, 56, 8, 0, 0, 255, 1.0, "", "array rows - 1")
#define PA_FIELDS_HEARTBEAT(X)                                                  \
  X(HEARTBEAT, VERSION, 0, 8, 0, 0, 255, 1.0, "", "PA_PROTOCOL_VERSION")        \
  X(HEARTBEAT, LAYOUT_HASH, 8, 32, 0, 0, 4294967295, 1.0, "", "PA_LAYOUT_HASH") \
  X(HEARTBEAT, STATE, 40, 8, 0, 0, 255, 1.0, "", "PA_FLAG_* bits")              \
  X(HEARTBEAT, UPTIME, 48, 16, 0, 0, 65535, 1.0, "s", "seconds since reset (wraps)")
#define PA_FIELDS_STATS(X)                                                                  \
  X(STATS, TEC, 0, 8, 0, 0, 255, 1.0, "", "MCP2515 transmit error counter (TEC, 0x1C)")     \
  X(STATS, REC, 8, 8, 0, 0, 255, 1.0, "", "MCP2515 receive error counter (REC, 0x1D)")      \
  X(STATS, EFLG, 16, 8, 0, 0, 255, 1.0, "", "MCP2515 error flags (EFLG, 0x2D)")             \
  X(STATS, RX_OVERFLOWS, 24, 16, 0, 0, 65535, 1.0, "", "MCP2515 RX overflows (saturating)") \
  X(STATS, REJECTS, 40, 16, 0, 0, 65535, 1.0, "", "frames rejected by decode (saturating)") \
  X(STATS, SEQ, 56, 8, 0, 0, 255, 1.0, "", "stats sequence number")

/* Every field of every kind, in kind order. (clang-format cannot settle on a layout for this
 * macro, so it is left as written.) */
/* clang-format off */
#define PA_FIELDS(X) \
  PA_FIELDS_ESTOP(X) \
  PA_FIELDS_CTL_CLEAR(X) \
  PA_FIELDS_CTL_LATCH(X) \
  PA_FIELDS_CTL_HOME(X) \
  PA_FIELDS_CTL_ENABLE(X) \
  PA_FIELDS_CTL_DISABLE(X) \
  PA_FIELDS_CTL_HOLD(X) \
  PA_FIELDS_CTL_FEEDBACK(X) \
  PA_FIELDS_CTL_HEARTBEAT(X) \
  PA_FIELDS_CTL_IDENTIFY(X) \
  PA_FIELDS_CTL_ESTOP_RESET(X) \
  PA_FIELDS_T_DCT1D(X) \
  PA_FIELDS_T_DCT2D(X) \
  PA_FIELDS_T_GABOR1D(X) \
  PA_FIELDS_T_GABOR2D(X) \
  PA_FIELDS_T_RBF(X) \
  PA_FIELDS_T_WAVE(X) \
  PA_FIELDS_SETPOINT(X) \
  PA_FIELDS_CFG_GEOMETRY(X) \
  PA_FIELDS_CFG_PID(X) \
  PA_FIELDS_CFG_LIMITS(X) \
  PA_FIELDS_CFG_ASSIGN(X) \
  PA_FIELDS_CFG_SAVE(X) \
  PA_FIELDS_FEEDBACK(X) \
  PA_FIELDS_IDENT(X) \
  PA_FIELDS_HEARTBEAT(X) \
  PA_FIELDS_STATS(X)
/* clang-format on */

/* Field indices within a kind: PA_T_DCT1D_A == 0, PA_T_DCT1D_T == 1, ... */
#define PA_X_FIELD_ENUM(k, name, start, width, sgn, lo, hi, scale, unit, doc) PA_##k##_##name,
#define PA_X_KIND_FIELD_ENUM(k, fc, op, dlc, doc) \
  enum { PA_FIELDS_##k(PA_X_FIELD_ENUM) PA_##k##_NFIELDS };
PA_KINDS(PA_X_KIND_FIELD_ENUM)
#undef PA_X_KIND_FIELD_ENUM
#undef PA_X_FIELD_ENUM

#define PA_MAX_FIELDS 7

/* Bits of FEEDBACK.FLAGS and HEARTBEAT.STATE. */
enum pa_flag {
  PA_FLAG_HOMED = 0x01,
  PA_FLAG_ENABLED = 0x02,
  PA_FLAG_ESTOP = 0x04,
  PA_FLAG_LIMIT_LO = 0x08,
  PA_FLAG_LIMIT_HI = 0x10,
  PA_FLAG_TIMEOUT = 0x20,
  PA_FLAG_HOLD = 0x40, /* display held: latched plan in progress, or CONTROL HOLD */
  PA_FLAG_FAULT = 0x80
};

/* One classical CAN data frame (no RTR, no extended identifiers in this protocol). */
typedef struct pa_frame {
  uint16_t id; /* 11-bit identifier */
  uint8_t dlc; /* 0..8 */
  uint8_t data[8];
} pa_frame;

/* A decoded message: raw field values in the order of the kind's PA_FIELDS_* list. */
typedef struct pa_msg {
  uint8_t kind;             /* enum pa_kind */
  uint8_t node;             /* addressed/sending node, 0 = all; unused for terms */
  uint8_t replace;          /* terms: clear the accumulator first */
  int32_t f[PA_MAX_FIELDS]; /* 32-bit unsigned fields hold their bit pattern */
} pa_msg;

enum pa_status {
  PA_OK = 0,
  PA_SATURATED = 1,     /* encode: at least one field was clamped (bit i of *clamped) */
  PA_ERR_ID = -1,       /* identifier not in this protocol (function code, form, flags) */
  PA_ERR_DLC = -2,      /* data length not the kind's */
  PA_ERR_OPCODE = -3,   /* unknown CONTROL/CONFIG opcode */
  PA_ERR_RESERVED = -4, /* a reserved bit is set */
  PA_ERR_RANGE = -5,    /* a field outside lo..hi */
  PA_ERR_KIND = -6,     /* encode: kind out of range, or node > 127 */
  PA_ERR_DIRECTION = -7 /* not used by the codec itself; for callers that filter */
};

/* Decode a received frame. Total: never reads past data[7], never fails to set m->kind. */
int pa_decode(const pa_frame* fr, pa_msg* m);
/* Encode; clamps fields to lo..hi. *clamped (may be NULL) gets a bit per clamped field. */
int pa_encode(const pa_msg* m, pa_frame* fr, uint8_t* clamped);
/* Short name of a kind ("T_DCT1D") and of a status, for logs. */
const char* pa_kind_name(uint8_t kind);
const char* pa_status_name(int status);
/* Number of fields of a kind, and whether a kind is a broadcast term. */
uint8_t pa_kind_nfields(uint8_t kind);
static inline int pa_kind_is_term(uint8_t kind) {
  return kind >= PA_K_T_DCT1D && kind <= PA_K_T_WAVE;
}
/* FNV-1a 32 over the layout tables; equals PA_LAYOUT_HASH when the constant is current. */
uint32_t pa_layout_hash(void);

#ifdef __cplusplus
}
#endif
#endif /* PINARRAY_PROTOCOL_H */
