// Writes tests/golden/vectors.json: term parameters -> frame bytes -> module values, via
// pa_encode/pa_eval.
//
// The vectors are the contract between the host codec, the Python decoder, the DBC and (in
// simavr) the AVR firmware. Every case is fixed here or drawn from a seeded splitmix64, so the
// file is reproducible bit for bit; golden_vectors_up_to_date fails if it drifts.
#include <algorithm>  // std::max, std::min
#include <cstdint>    // uint64_t, int32_t, INT32_MIN
#include <cstdio>     // std::fprintf
#include <fstream>    // std::ofstream
#include <map>        // std::map
#include <stdexcept>  // std::runtime_error
#include <string>     // std::string
#include <utility>    // std::pair
#include <vector>     // std::vector

#include <CLI/CLI.hpp>        // CLI::App
#include <nlohmann/json.hpp>  // nlohmann::ordered_json

#include "layout_table.hpp"      // pinarray::layout::kinds, Kind, Field
#include "pinarray/protocol.h"   // pa_encode, pa_decode, pa_status_name, pa_kind_name
#include "pinarray/term_eval.h"  // pa_geom_init, pa_eval

namespace {

using nlohmann::ordered_json;
using pinarray::layout::Field;
using pinarray::layout::Kind;

// splitmix64: fully specified, unlike the <random> distributions, so the file never changes.
struct Rng {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  int64_t in(int64_t lo, int64_t hi) { return lo + (int64_t)(next() % (uint64_t)(hi - lo + 1)); }
};

std::string status_name(int st) {
  for (const auto& c : pinarray::layout::statuses()) {
    if (c.value == st) return c.name;
  }
  return "UNKNOWN";
}

// The raw value as the layout defines it: 32-bit unsigned fields are their bit pattern.
int64_t raw_value(const Field& f, int32_t v) {
  return f.full32() ? (int64_t)(uint32_t)v : (int64_t)v;
}

ordered_json frame_json(const pa_frame& fr) {
  ordered_json d = ordered_json::array();
  for (int i = 0; i < 8; ++i) d.push_back(fr.data[i]);
  return ordered_json{{"id", fr.id}, {"dlc", fr.dlc}, {"data", d}};
}

// Fields of a decoded message by name: raw, and physical = raw * scale.
void put_fields(ordered_json& j, const Kind& k, const pa_msg& m) {
  ordered_json raw = ordered_json::object(), phys = ordered_json::object();
  for (const Field& f : k.fields) {
    int64_t r = raw_value(f, m.f[f.index]);
    raw[f.name] = r;
    phys[f.name] = (double)r * f.scale;
  }
  j["fields"] = raw;
  j["physical"] = phys;
}

// Module coordinates at which term values are recorded, per array size (cols x rows).
const std::vector<std::pair<int, int>> kSizes = {{4, 4}, {16, 16}, {3, 5}, {256, 256}};

std::vector<std::pair<int, int>> points(int cols, int rows) {
  std::vector<std::pair<int, int>> c = {{0, 0},
                                        {cols - 1, 0},
                                        {0, rows - 1},
                                        {cols - 1, rows - 1},
                                        {cols / 2, rows / 2},
                                        {cols / 3, (2 * rows) / 3}};
  std::vector<std::pair<int, int>> out;
  for (auto p : c) {
    bool dup = false;
    for (auto q : out) dup = dup || q == p;
    if (!dup) out.push_back(p);
  }
  return out;
}

ordered_json eval_json(const pa_msg& m) {
  ordered_json out = ordered_json::array();
  for (auto [cols, rows] : kSizes) {
    for (auto [x, y] : points(cols, rows)) {
      pa_geom g;
      if (pa_geom_init(&g, (uint8_t)x, (uint8_t)y, (uint16_t)cols, (uint16_t)rows) != 0) {
        throw std::runtime_error("pa_geom_init rejected a golden coordinate");
      }
      out.push_back(ordered_json{
          {"cols", cols}, {"rows", rows}, {"x", x}, {"y", y}, {"hu", pa_eval(&g, &m)}});
    }
  }
  return out;
}

struct Case {
  std::string name;
  std::map<std::string, int64_t> set;  // fields not named here are taken from `base`
  enum { LO, HI, BELOW, ABOVE, MIN32, MAX32, RANDOM, MID } base;
};

// One encode vector: inputs -> pa_encode -> bytes -> pa_decode -> fields (and pa_eval).
ordered_json encode_vector(const Kind& k, const std::string& name, const std::vector<int64_t>& in,
                           int node, bool replace) {
  pa_msg m{};
  m.kind = (uint8_t)k.kind;
  m.node = (uint8_t)node;
  m.replace = (uint8_t)replace;
  ordered_json input = ordered_json::object();
  for (size_t i = 0; i < k.fields.size(); ++i) {
    m.f[k.fields[i].index] = (int32_t)in[i];
    input[k.fields[i].name] = raw_value(k.fields[i], (int32_t)in[i]);
  }
  pa_frame fr{};
  uint8_t clamped = 0;
  int st = pa_encode(&m, &fr, &clamped);
  pa_msg back{};
  int dst = pa_decode(&fr, &back);
  if (st < 0 || dst != PA_OK || back.kind != k.kind) {
    throw std::runtime_error("golden case " + k.name + "/" + name + " does not encode/decode");
  }
  ordered_json j;
  j["name"] = k.name + "/" + name;
  j["kind"] = k.name;
  j["node"] = k.is_term() ? 0 : node;
  j["replace"] = replace;
  j["input"] = input;
  j["encode_status"] = status_name(st);
  ordered_json cl = ordered_json::array();
  for (const Field& f : k.fields) {
    if (clamped & (1u << f.index)) cl.push_back(f.name);
  }
  j["clamped"] = cl;
  put_fields(j, k, back);
  j.update(frame_json(fr));
  if (k.is_term()) j["eval"] = eval_json(back);
  return j;
}

int64_t base_value(const Field& f, int base, Rng& rng) {
  // Just beyond the range, and as far as an int32 (pa_msg::f) goes; bit patterns have no beyond.
  int64_t below = f.full32() ? f.lo : std::max<int64_t>(INT32_MIN, f.lo - 1);
  int64_t above = f.full32() ? f.hi : std::min<int64_t>(INT32_MAX, f.hi + 1);
  switch (base) {
    case Case::LO:
      return f.lo;
    case Case::HI:
      return f.hi;
    case Case::BELOW:
      return below;
    case Case::ABOVE:
      return above;
    case Case::MIN32:
      return f.full32() ? f.lo : INT32_MIN;
    case Case::MAX32:
      return f.full32() ? f.hi : INT32_MAX;
    case Case::MID:
      return f.lo + (f.hi - f.lo) / 2;
    default:
      return rng.in(f.lo, f.hi);
  }
}

// Cases with a physical meaning, in raw units (see the scales in protocol.h).
std::map<std::string, std::vector<Case>> meaningful() {
  return {
      {"T_DCT1D",
       {{"dc_half_stroke", {{"A", 8192}, {"T", 0}}, Case::LO},
        {"t3_negative", {{"A", -16384}, {"T", 3}}, Case::LO},
        {"t_nyquist_256", {{"A", 4096}, {"T", 511}}, Case::LO}}},
      {"T_DCT2D",
       {{"u1_v0", {{"A", 4096}, {"U", 1}, {"V", 0}}, Case::LO},
        {"u3_v2_negative", {{"A", -8192}, {"U", 3}, {"V", 2}}, Case::LO},
        {"dc", {{"A", 16384}, {"U", 0}, {"V", 0}}, Case::LO}}},
      {"T_GABOR1D",
       {{"no_envelope", {{"A", 16384}, {"P", 0}, {"K", 256}, {"W", 0}, {"PHI", 0}}, Case::LO},
        {"centred_quarter_phase",
         {{"A", 12000}, {"P", 32768}, {"K", 512}, {"W", 0x340}, {"PHI", 64}},
         Case::LO},
        {"narrow_negative",
         {{"A", -9000}, {"P", 4096}, {"K", 100}, {"W", 0x780}, {"PHI", 200}},
         Case::LO}}},
      {"T_GABOR2D",
       {{"no_envelope",
         {{"A", 12000}, {"W", 0}, {"KY", 16}, {"PX", 0}, {"PY", 0}, {"KX", 16}, {"PHI", 0}},
         Case::LO},
        {"centred_3_2",
         {{"A", 12000}, {"W", 0x40}, {"KY", -16}, {"PX", 6}, {"PY", 4}, {"KX", 32}, {"PHI", 32}},
         Case::LO},
        {"wide_negative_ky",
         {{"A", -20000},
          {"W", 0x1F},
          {"KY", -128},
          {"PX", 255},
          {"PY", 300},
          {"KX", 127},
          {"PHI", 100}},
         Case::LO}}},
      {"T_RBF",
       {{"sigma2_at_1.5_2.25", {{"A", 16384}, {"W", 8192}, {"DX", 96}, {"DY", 144}}, Case::LO},
        {"flat", {{"A", -4096}, {"W", 0}, {"DX", 0}, {"DY", 0}}, Case::LO},
        {"outside_negative_centre",
         {{"A", 16384}, {"W", 1024}, {"DX", -640}, {"DY", 64}},
         Case::LO},
        {"sigma_quarter", {{"A", 16384}, {"W", 65535}, {"DX", 128}, {"DY", 128}}, Case::LO}}},
      {"T_WAVE",
       {{"k_sixteenth", {{"K", 1 << 28}, {"A", 8192}, {"B", -8192}}, Case::LO},
        {"k_zero", {{"K", 0}, {"A", 16384}, {"B", 16384}}, Case::LO},
        {"k_max", {{"K", 4294967295}, {"A", 32767}, {"B", -32768}}, Case::LO}}},
      {"SETPOINT",
       {{"plus_two_strokes", {{"VALUE", 131072}}, Case::LO},
        {"minus_quarter", {{"VALUE", -16384}}, Case::LO}}},
      {"HEARTBEAT",
       {{"this_build",
         {{"VERSION", PA_PROTOCOL_VERSION},
          {"LAYOUT_HASH", PA_LAYOUT_HASH},
          {"STATE", 3},
          {"UPTIME", 42}},
         Case::LO}}},
      {"STATS",
       {{"error_passive_tx",
         {{"TEC", 97},
          {"REC", 131},
          {"EFLG", 0x15},
          {"RX_OVERFLOWS", 3},
          {"REJECTS", 300},
          {"SEQ", 7}},
         Case::LO}}},
      {"CFG_GEOMETRY",
       {{"x3_y2_of_16x16",
         {{"COL", 3}, {"ROW", 2}, {"COLS_M1", 15}, {"ROWS_M1", 15}, {"LEVEL", 32768}},
         Case::LO}}},
  };
}

ordered_json encode_vectors(const std::vector<Kind>& ks, Rng& rng) {
  const std::vector<int> nodes = {0, 1, 5, 42, 127};
  auto extra = meaningful();
  ordered_json out = ordered_json::array();
  for (const Kind& k : ks) {
    std::vector<Case> cases = {{"lo", {}, Case::LO},           {"hi", {}, Case::HI},
                               {"mid", {}, Case::MID},         {"below_lo", {}, Case::BELOW},
                               {"above_hi", {}, Case::ABOVE},  {"int32_min", {}, Case::MIN32},
                               {"int32_max", {}, Case::MAX32}, {"random0", {}, Case::RANDOM},
                               {"random1", {}, Case::RANDOM},  {"random2", {}, Case::RANDOM}};
    if (k.fields.empty()) cases = {{"plain", {}, Case::LO}};
    for (const Case& c : extra[k.name]) cases.push_back(c);
    size_t i = 0;
    for (const Case& c : cases) {
      std::vector<int64_t> in;
      for (const Field& f : k.fields) {
        auto it = c.set.find(f.name);
        in.push_back(it != c.set.end() ? it->second : base_value(f, c.base, rng));
      }
      int node = nodes[i % nodes.size()];
      bool replace = k.is_term() && (i % 2 == 1);
      out.push_back(encode_vector(k, c.name, in, node, replace));
      ++i;
    }
    if (!k.is_term() && k.fields.empty()) {  // the node in the identifier, nothing else
      for (int node : {1, 127}) {
        out.push_back(encode_vector(k, "node" + std::to_string(node), {}, node, false));
      }
    }
  }
  return out;
}

ordered_json decode_vector(const std::vector<Kind>& ks, const std::string& name,
                           const pa_frame& fr) {
  pa_msg m{};
  int st = pa_decode(&fr, &m);
  ordered_json j;
  j["name"] = name;
  j.update(frame_json(fr));
  j["status"] = status_name(st);
  j["kind"] = pa_kind_name(m.kind);
  j["node"] = m.node;
  j["replace"] = m.replace != 0;
  if (st == PA_OK) {
    put_fields(j, ks[m.kind - 1u], m);
  } else {
    j["fields"] = ordered_json::object();
    j["physical"] = ordered_json::object();
  }
  return j;
}

pa_frame make(uint16_t id, uint8_t dlc, std::vector<uint8_t> data) {
  pa_frame fr{};
  fr.id = id;
  fr.dlc = dlc;
  for (size_t i = 0; i < data.size() && i < 8; ++i) fr.data[i] = data[i];
  return fr;
}

// Rejections and edge cases of pa_decode: every status it can give, then seeded random frames.
ordered_json decode_vectors(const std::vector<Kind>& ks, Rng& rng) {
  ordered_json out = ordered_json::array();
  auto add = [&](const std::string& n, const pa_frame& fr) {
    out.push_back(decode_vector(ks, n, fr));
  };
  add("estop_any_dlc_any_data", make(0x000, 3, {0xDE, 0xAD, 0xBE, 0, 0, 0, 0, 0xFF}));
  add("estop_node7_dlc8", make(0x007, 8, {1, 2, 3, 4, 5, 6, 7, 8}));
  add("id_beyond_11_bits", make(0x800, 8, {}));
  add("dlc_9", make(0x101, 9, {}));
  add("fc_7_unused", make(0x380, 8, {}));
  add("fc_13_unused", make(0x680, 8, {}));
  add("fc_15_unused", make(0x7FF, 8, {}));
  add("term_form_0", make(0x100, 8, {}));
  add("term_form_7", make(0x107, 8, {}));
  add("term_replace_form_63", make(0x17F, 8, {}));
  add("term_dlc_7", make(0x101, 7, {}));
  add("term_dlc_0", make(0x145, 0, {}));
  add("control_dlc_7", make(0x080, 7, {2}));
  add("control_opcode_0", make(0x080, 8, {0}));
  add("control_opcode_11", make(0x080, 8, {11}));
  add("control_opcode_255", make(0x085, 8, {255}));
  add("control_latch_reserved_byte7", make(0x080, 8, {2, 0, 0, 0, 0, 0, 0, 0x80}));
  add("control_clear_reserved_bit9", make(0x080, 8, {1, 2}));
  add("control_clear_hold_node3", make(0x083, 8, {1, 1}));
  add("config_opcode_6", make(0x200, 8, {6}));
  add("config_assign_node_0_out_of_range", make(0x200, 8, {4, 1, 2, 3, 4, 0, 5, 6}));
  add("config_geometry_reserved_byte7", make(0x205, 8, {1, 1, 2, 3, 3, 0, 0x80, 1}));
  add("setpoint_reserved_byte4", make(0x181, 8, {0, 0, 0, 0, 1}));
  add("setpoint_dlc_4", make(0x181, 4, {1, 0, 0, 0}));
  add("setpoint_int32_min_out_of_range", make(0x182, 8, {0, 0, 0, 0x80}));
  add("setpoint_plus_two_strokes", make(0x182, 8, {0, 0, 2, 0}));
  add("setpoint_just_above", make(0x182, 8, {1, 0, 2, 0}));
  add("feedback_all_ones", make(0x2FF, 8, {255, 255, 255, 255, 255, 255, 255, 255}));
  add("heartbeat_dlc_8", make(0x701, 8, {1, 0x88, 0x5B, 0xFF, 0x6C, 3, 42, 0}));
  add("ident_dlc_6", make(0x301, 6, {}));
  // Random frames: half fully random, half a valid frame of a random kind with one bit flipped.
  for (int i = 0; i < 200; ++i) {
    pa_frame fr{};
    if (i % 2 == 0) {
      fr.id = (uint16_t)rng.in(0, 0x7FF);
      fr.dlc = (uint8_t)(rng.next() % 4u == 0 ? rng.in(0, 8) : 8);
      for (auto& b : fr.data) b = (uint8_t)rng.next();
    } else {
      const Kind& k = ks[(size_t)rng.in(0, (int64_t)ks.size() - 1)];
      pa_msg m{};
      m.kind = (uint8_t)k.kind;
      m.node = (uint8_t)rng.in(0, 127);
      m.replace = (uint8_t)rng.in(0, 1);
      for (const Field& f : k.fields) m.f[f.index] = (int32_t)rng.in(f.lo, f.hi);
      (void)pa_encode(&m, &fr, nullptr);
      int bit = (int)rng.in(0, 64 + 10);  // 0..63 data, 64..74 identifier
      if (bit < 64) {
        fr.data[bit / 8] = (uint8_t)(fr.data[bit / 8] ^ (1u << (bit % 8)));
      } else {
        fr.id = (uint16_t)(fr.id ^ (1u << (bit - 64)));
      }
    }
    add("random" + std::to_string(i), fr);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Write the golden frame vectors (tests/golden/vectors.json)"};
  std::string out_path;
  app.add_option("--out", out_path, "output file")->required();
  CLI11_PARSE(app, argc, argv);
  try {
    const std::vector<Kind> ks = pinarray::layout::kinds();
    Rng rng{0x70696E6172726179ull};  // "pinarray"
    ordered_json frames = encode_vectors(ks, rng);
    ordered_json decodes = decode_vectors(ks, rng);
    ordered_json sizes = ordered_json::array();
    for (auto [c, r] : kSizes) sizes.push_back({{"cols", c}, {"rows", r}});
    // One vector per line: small, and a change shows as a one-line diff.
    std::ofstream o(out_path, std::ios::binary);
    o << "{\n\"generated_by\": \"tools/protocol/gen_golden (pa_encode, pa_decode, pa_eval)\",\n"
      << "\"protocol_version\": " << PA_PROTOCOL_VERSION << ",\n"
      << "\"layout_hash\": " << (uint32_t)PA_LAYOUT_HASH << ",\n"
      << "\"sizes\": " << sizes.dump() << ",\n";
    auto list = [&o](const char* key, const ordered_json& a, bool last) {
      o << "\"" << key << "\": [\n";
      for (size_t i = 0; i < a.size(); ++i) o << a[i].dump() << (i + 1 < a.size() ? ",\n" : "\n");
      o << "]" << (last ? "\n" : ",\n");
    };
    list("frames", frames, false);
    list("decode", decodes, true);
    o << "}\n";
    if (!o) throw std::runtime_error("cannot write " + out_path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gen_golden: %s\n", e.what());
    return 1;
  }
  return 0;
}
