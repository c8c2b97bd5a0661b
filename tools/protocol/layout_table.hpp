// The frame layout of pinarray/protocol.h as C++ data, expanded from its X-macro tables.
//
// gen_protocol (DBC, docs table, layout JSON), gen_golden and the golden tests all read the
// layout through this one expansion, so none of them carries a hand-copied field list.
#pragma once

#include <cstdint>  // int64_t
#include <string>   // std::string
#include <vector>   // std::vector

#include "pinarray/protocol.h"  // PA_KINDS, PA_FIELDS_*, PA_FC_*, PA_K_*

namespace pinarray::layout {

struct Field {
  std::string name;  // "A"
  int index;         // position in pa_msg::f (PA_<KIND>_<NAME>)
  int start;         // first bit (bit b is bit b % 8 of byte b / 8)
  int width;         // bits
  bool is_signed;
  int64_t lo, hi;  // valid raw range, unless full32()
  double scale;    // physical = raw * scale
  std::string unit;
  std::string doc;

  // Unsigned 32-bit fields are bit patterns, never clamped or rejected (protocol.c PA_FULL32).
  bool full32() const { return width >= 32 && !is_signed; }
};

struct Kind {
  std::string name;  // "T_RBF"
  int kind;          // enum pa_kind value
  int fc;            // function code, identifier bits [10:7]
  int op;            // CONTROL/CONFIG opcode (byte 0) or term form; -1: none
  int dlc;           // -1: any
  std::string doc;
  std::vector<Field> fields;

  bool is_term() const { return fc == PA_FC_TERM; }
  bool has_opcode() const { return fc == PA_FC_CONTROL || fc == PA_FC_CONFIG; }
  // Sent by the modules (the rest is sent by the host).
  bool from_module() const {
    return fc == PA_FC_FEEDBACK || fc == PA_FC_IDENT || fc == PA_FC_STATS || fc == PA_FC_HEARTBEAT;
  }
};

// Every kind in PA_KINDS order (index i holds enum value i + 1), each with its fields.
inline std::vector<Kind> kinds() {
  std::vector<Kind> out;
#define PA_LT_FIELD(k, nm, s, w, g, lo_, hi_, sc, u, d) \
  out.back().fields.push_back(                          \
      Field{#nm, PA_##k##_##nm, s, w, (g) != 0, (int64_t)(lo_), (int64_t)(hi_), sc, u, d});
#define PA_LT_KIND(k, fc_, op_, dlc_, d)                    \
  out.push_back(Kind{#k, PA_K_##k, fc_, op_, dlc_, d, {}}); \
  PA_FIELDS_##k(PA_LT_FIELD)
  PA_KINDS(PA_LT_KIND)
#undef PA_LT_KIND
#undef PA_LT_FIELD
  return out;
}

// Name and value of every function code (enum pa_fc has no X-macro; values are the enum's).
struct Code {
  const char* name;
  int value;
};
inline std::vector<Code> function_codes() {
  return {{"ESTOP", PA_FC_ESTOP},       {"CONTROL", PA_FC_CONTROL}, {"TERM", PA_FC_TERM},
          {"SETPOINT", PA_FC_SETPOINT}, {"CONFIG", PA_FC_CONFIG},   {"FEEDBACK", PA_FC_FEEDBACK},
          {"IDENT", PA_FC_IDENT},       {"STATS", PA_FC_STATS},     {"HEARTBEAT", PA_FC_HEARTBEAT}};
}
inline std::vector<Code> statuses() {
  return {{"OK", PA_OK},
          {"SATURATED", PA_SATURATED},
          {"ERR_ID", PA_ERR_ID},
          {"ERR_DLC", PA_ERR_DLC},
          {"ERR_OPCODE", PA_ERR_OPCODE},
          {"ERR_RESERVED", PA_ERR_RESERVED},
          {"ERR_RANGE", PA_ERR_RANGE},
          {"ERR_KIND", PA_ERR_KIND},
          {"ERR_DIRECTION", PA_ERR_DIRECTION}};
}
inline std::vector<Code> flags() {
  return {{"HOMED", PA_FLAG_HOMED},       {"ENABLED", PA_FLAG_ENABLED},
          {"ESTOP", PA_FLAG_ESTOP},       {"LIMIT_LO", PA_FLAG_LIMIT_LO},
          {"LIMIT_HI", PA_FLAG_LIMIT_HI}, {"TIMEOUT", PA_FLAG_TIMEOUT},
          {"HOLD", PA_FLAG_HOLD},         {"FAULT", PA_FLAG_FAULT}};
}

// The DBC message a kind belongs to: CONTROL and CONFIG kinds share one multiplexed message.
inline std::string dbc_message_name(const Kind& k) {
  if (k.fc == PA_FC_CONTROL) return "CONTROL";
  if (k.fc == PA_FC_CONFIG) return "CONFIG";
  return k.name;
}
// Signal names must be unique within a DBC message, so multiplexed kinds prefix their fields
// with the kind name minus its group prefix (CFG_GEOMETRY.COL -> GEOMETRY_COL).
// A field named like a DBC keyword (HEARTBEAT.VERSION) takes its kind's name as prefix too.
inline std::string dbc_signal_name(const Kind& k, const Field& f) {
  static const char* const keywords[] = {
      "VERSION",     "FILTER",     "NS_",      "NS_DESC_",   "BS_",           "BU_",
      "BO_",         "SG_",        "CM_",      "BA_",        "BA_DEF_",       "BA_DEF_DEF_",
      "VAL_",        "VAL_TABLE_", "EV_",      "SIG_GROUP_", "SIG_VALTYPE_",  "BO_TX_BU_",
      "SG_MUL_VAL_", "CAT_",       "CAT_DEF_", "SGTYPE_",    "SIG_TYPE_REF_", "ENVVAR_DATA_"};
  if (!k.has_opcode()) {
    for (const char* w : keywords) {
      if (f.name == w) return k.name + "_" + f.name;
    }
    return f.name;
  }
  const std::string& n = k.name;
  return n.substr(n.find('_') + 1) + "_" + f.name;
}

}  // namespace pinarray::layout
