// Plan and command validation: every field checked against protocol.h, frames encoded exactly.
#include "plan_validate.hpp"

#include <cmath>    // std::isfinite, std::lround, std::fabs
#include <cstdio>   // std::snprintf
#include <cstring>  // std::memcmp
#include <string>   // std::to_string

#include "pinarray/command_t.hpp"  // pinarray::command_t
#include "pinarray/plan_t.hpp"     // pinarray::plan_t, pinarray::plan_item_t

namespace pinarrayd {

namespace {

struct FieldInfo {
  uint8_t kind;
  const char* name;
  int width;
  bool sgn;
  int64_t lo, hi;
};

#define PAD_X_FIELD(k, name, start, width, sgn, lo, hi, scale, unit, doc) \
  {PA_K_##k, #name, width, (sgn) != 0, static_cast<int64_t>(lo), static_cast<int64_t>(hi)},
const FieldInfo kFields[] = {PA_FIELDS(PAD_X_FIELD)};
#undef PAD_X_FIELD

const FieldInfo* field_info(uint8_t kind, int index) {
  int i = 0;
  for (const FieldInfo& fi : kFields) {
    if (fi.kind != kind) continue;
    if (i++ == index) return &fi;
  }
  return nullptr;
}

// Big-endian reads, as LCM encodes.
int64_t be(const uint8_t* p, int bytes) {
  uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  if (bytes < 8 && (v & (1ULL << (bytes * 8 - 1)))) v |= ~((1ULL << (bytes * 8)) - 1);  // sign
  return static_cast<int64_t>(v);
}

constexpr size_t kItemWire = 2 + 2 + 1 + 7 * 4;  // plan_item_t: kind, node, replace, field[7]

std::string item_name(size_t i, int kind) {
  return "item " + std::to_string(i) + " (" +
         ((kind > 0 && kind < PA_K_COUNT) ? pa_kind_name(static_cast<uint8_t>(kind)) : "?") + ")";
}

}  // namespace

bool field_in_range(uint8_t kind, int index, int64_t value) {
  const FieldInfo* fi = field_info(kind, index);
  if (!fi) return false;
  if (fi->width >= 32 && !fi->sgn) return true;  // the int32 holds the bit pattern
  return value >= fi->lo && value <= fi->hi;
}

std::string check_plan_wire(const void* buf, size_t n) {
  const uint8_t* b = static_cast<const uint8_t*>(buf);
  size_t pos = 0;
  auto need = [&](size_t k) { return pos + k <= n; };
  if (!need(8)) return "plan: shorter than the type fingerprint";
  if (static_cast<uint64_t>(be(b, 8)) != static_cast<uint64_t>(pinarray::plan_t::getHash())) {
    return "plan: wrong type fingerprint (not a pinarray.plan_t, or another version)";
  }
  pos = 8 + 8 + 4 + 4 + 8;  // fingerprint, utime, version, layout_hash, plan_id
  if (!need(4)) return "plan: truncated before source";
  const int64_t slen = be(b + pos, 4);
  pos += 4;
  if (slen < 1 || static_cast<size_t>(slen) > n - pos) return "plan: bad source string length";
  if (static_cast<size_t>(slen) - 1 > kMaxSourceLen) return "plan: source longer than 256 bytes";
  if (b[pos + static_cast<size_t>(slen) - 1] != 0) return "plan: source not NUL-terminated";
  pos += static_cast<size_t>(slen);
  // display, clear_first, rows, cols, t_msg_s, start_utime, addressing, first_item, more
  pos += 1 + 1 + 2 + 2 + 8 + 8 + 1 + 4 + 1;
  if (!need(4)) return "plan: truncated before num_items";
  const int64_t items = be(b + pos, 4);
  pos += 4;
  if (items < 0) return "plan: negative num_items";
  if (static_cast<size_t>(items) > kMaxPlanItems) {
    return "plan: num_items " + std::to_string(items) + " above the limit " +
           std::to_string(kMaxPlanItems);
  }
  if (n - pos != static_cast<size_t>(items) * kItemWire) {
    return "plan: " + std::to_string(n) + " bytes do not match num_items " + std::to_string(items);
  }
  return "";
}

size_t max_plan_wire_bytes() {
  // fingerprint .. plan_id, source (length, text, NUL), display .. more, num_items, the items
  return 8 + 8 + 4 + 4 + 8 + 4 + kMaxSourceLen + 1 + (1 + 1 + 2 + 2 + 8 + 8 + 1 + 4 + 1) + 4 +
         kMaxPlanItems * kItemWire;
}

std::string check_command_wire(const void* buf, size_t n) {
  const uint8_t* b = static_cast<const uint8_t*>(buf);
  constexpr size_t kWire = 8 + 8 + 4 + 4 + 1 + 2 + 8;  // ..., version, layout_hash, ...
  if (n != kWire)
    return "command: " + std::to_string(n) + " bytes, expected " + std::to_string(kWire);
  if (static_cast<uint64_t>(be(b, 8)) != static_cast<uint64_t>(pinarray::command_t::getHash())) {
    return "command: wrong type fingerprint";
  }
  return "";
}

bool encode_exact(const pa_msg& m, pa_frame* f, std::string* reason) {
  uint8_t clamped = 0;
  const int st = pa_encode(&m, f, &clamped);
  if (st != PA_OK) {
    *reason = std::string("encode: ") + pa_status_name(st);
    if (st == PA_SATURATED) *reason += " (clamped field mask 0x" + std::to_string(clamped) + ")";
    return false;
  }
  pa_msg back{};
  const int ds = pa_decode(f, &back);
  if (ds != PA_OK) {
    *reason = std::string("encoded frame does not decode: ") + pa_status_name(ds);
    return false;
  }
  const uint8_t nf = pa_kind_nfields(m.kind);
  bool same = back.kind == m.kind && back.replace == m.replace;
  // Terms carry no node (broadcast); everything else must address the same node.
  if (!pa_kind_is_term(m.kind)) same = same && back.node == m.node;
  for (uint8_t i = 0; i < nf; ++i) same = same && back.f[i] == m.f[i];
  if (!same) {
    *reason = "encoded frame does not decode to the same message";
    return false;
  }
  return true;
}

namespace {

// One plan item -> frame, or why not. layout null: the item is for a module of another bus;
// everything but its node's place in this bus's layout is checked (all buses reject alike).
bool item_to_frame(const pinarray::plan_item_t& it, size_t idx, const Layout* layout, pa_frame* f,
                   std::string* reason) {
  const std::string who = item_name(idx, it.kind);
  if (it.kind <= PA_K_NONE || it.kind >= PA_K_COUNT) {
    *reason = "item " + std::to_string(idx) + ": unknown kind " + std::to_string(it.kind);
    return false;
  }
  const uint8_t kind = static_cast<uint8_t>(it.kind);
  if (kind == PA_K_ESTOP) {
    *reason = who + ": e-stop goes through the command channel, not a plan";
    return false;
  }
  if (kind == PA_K_FEEDBACK || kind == PA_K_IDENT || kind == PA_K_STATS || kind == PA_K_HEARTBEAT) {
    *reason = who + ": a module -> host kind";
    return false;
  }
  if (it.node < 0 || it.node > static_cast<int>(PA_NODE_MAX)) {
    *reason = who + ": node " + std::to_string(it.node) + " outside 0..127";
    return false;
  }
  const bool term = pa_kind_is_term(kind) != 0;
  if (term && it.node != 0) {
    *reason = who + ": terms are broadcast, node must be 0";
    return false;
  }
  if (!term && it.replace) {
    *reason = who + ": replace is only for terms";
    return false;
  }
  if (kind == PA_K_CFG_ASSIGN && it.node != 0) {
    *reason = who + ": CFG_ASSIGN goes to node 0";
    return false;
  }
  if (kind == PA_K_CFG_GEOMETRY && it.node == 0) {
    *reason = who + ": CFG_GEOMETRY needs a node";
    return false;
  }
  if (layout && !term && kind != PA_K_CFG_ASSIGN && it.node != 0 && !layout->has_node(it.node)) {
    *reason = who + ": node " + std::to_string(it.node) + " is not in the array layout";
    return false;
  }
  const uint8_t nf = pa_kind_nfields(kind);
  pa_msg m{};
  m.kind = kind;
  m.node = static_cast<uint8_t>(it.node);
  m.replace = it.replace ? 1 : 0;
  for (int i = 0; i < 7; ++i) {
    if (i >= nf) {
      if (it.field[i] != 0) {
        *reason = who + ": field[" + std::to_string(i) + "] set but the kind has " +
                  std::to_string(nf) + " fields";
        return false;
      }
      continue;
    }
    if (!field_in_range(kind, i, it.field[i])) {
      const FieldInfo* fi = field_info(kind, i);
      *reason = who + ": " + fi->name + " = " + std::to_string(it.field[i]) + " outside " +
                std::to_string(fi->lo) + ".." + std::to_string(fi->hi);
      return false;
    }
    m.f[i] = it.field[i];
  }
  // What a module would reject: say so here instead of sending it.
  if (kind == PA_K_CFG_LIMITS && m.f[PA_CFG_LIMITS_MIN] > m.f[PA_CFG_LIMITS_MAX]) {
    *reason = who + ": MIN above MAX";
    return false;
  }
  if (kind == PA_K_CFG_GEOMETRY && (m.f[PA_CFG_GEOMETRY_COL] > m.f[PA_CFG_GEOMETRY_COLS_M1] ||
                                    m.f[PA_CFG_GEOMETRY_ROW] > m.f[PA_CFG_GEOMETRY_ROWS_M1])) {
    *reason = who + ": position outside the array size it gives";
    return false;
  }
  std::string why;
  if (!encode_exact(m, f, &why)) {
    *reason = who + ": " + why;
    return false;
  }
  return true;
}

// "0x1234abcd, this daemon's is 0x69be40f8 (...)": both hashes, and what to do about it.
std::string layout_skew(int32_t sender_hash) {
  char buf[200];
  std::snprintf(buf, sizeof buf,
                "0x%08x, this daemon's is 0x%08x (PA_LAYOUT_HASH): sender and daemon were built "
                "from different protocol.h; rebuild one of them",
                static_cast<uint32_t>(sender_hash), static_cast<uint32_t>(PA_LAYOUT_HASH));
  return buf;
}

pa_frame control_frame(uint8_t kind, int32_t f0 = 0) {
  pa_msg m{};
  m.kind = kind;
  m.f[0] = f0;
  pa_frame f{};
  (void)pa_encode(&m, &f, nullptr);  // constant, in-range fields: cannot clamp
  return f;
}

}  // namespace

PlanResult validate_plan(const pinarray::plan_t& p, const Layout& layout) {
  PlanResult r;
  if (p.version != pinarray::plan_t::VERSION) {
    r.reason = "plan version " + std::to_string(p.version) + ", expected " +
               std::to_string(pinarray::plan_t::VERSION);
    return r;
  }
  if (static_cast<uint32_t>(p.layout_hash) != PA_LAYOUT_HASH) {
    r.reason = "plan made for frame layout " + layout_skew(p.layout_hash);
    return r;
  }
  if (p.display != pinarray::plan_t::DISPLAY_PROGRESSIVE &&
      p.display != pinarray::plan_t::DISPLAY_LATCHED &&
      p.display != pinarray::plan_t::DISPLAY_RAW) {
    r.reason = "unknown display " + std::to_string(p.display);
    return r;
  }
  if (p.display == pinarray::plan_t::DISPLAY_RAW && p.clear_first) {
    r.reason = "clear_first with DISPLAY_RAW (raw adds nothing)";
    return r;
  }
  if (!(p.rows == 0 && p.cols == 0) && (p.rows != layout.rows || p.cols != layout.cols)) {
    r.reason = "plan for " + std::to_string(p.rows) + "x" + std::to_string(p.cols) +
               ", the array is " + std::to_string(layout.rows) + "x" + std::to_string(layout.cols);
    return r;
  }
  if (!std::isfinite(p.t_msg_s) ||
      (p.t_msg_s != 0.0 && (p.t_msg_s < kMinTmsg || p.t_msg_s > kMaxTmsg))) {
    r.reason = "t_msg_s " + std::to_string(p.t_msg_s) + " not 0 or in 0.0002..0.1";
    return r;
  }
  if (p.num_items < 0 || static_cast<size_t>(p.num_items) != p.items.size() ||
      p.items.size() > kMaxPlanItems) {
    r.reason = "num_items " + std::to_string(p.num_items) + " absurd or not the item count";
    return r;
  }
  if (p.source.size() > kMaxSourceLen) {
    r.reason = "source longer than 256 bytes";
    return r;
  }
  if (p.start_utime < 0) {
    r.reason = "start_utime " + std::to_string(p.start_utime) + " negative";
    return r;
  }
  if (p.first_item < 0 || static_cast<size_t>(p.first_item) > kMaxPlanItems) {
    r.reason = "first_item " + std::to_string(p.first_item) + " outside 0.." +
               std::to_string(kMaxPlanItems);
    return r;
  }
  const bool part = p.first_item > 0 || p.more;  // a part of a streamed plan
  if (part && p.start_utime != 0) {
    // A shared start fixes every frame's slot in advance; a stream's parts come when the
    // planner has them. Kept apart: a streamed plan starts at once.
    r.reason = "a streamed plan (first_item > 0 or more) must have start_utime 0";
    return r;
  }
  if (static_cast<size_t>(p.first_item) + p.items.size() > kMaxPlanItems) {
    r.reason = "streamed plan beyond " + std::to_string(kMaxPlanItems) + " items (first_item " +
               std::to_string(p.first_item) + " + " + std::to_string(p.items.size()) + ")";
    return r;
  }
  const bool by_module = p.addressing == pinarray::plan_t::ADDRESS_MODULE;
  if (!by_module && p.addressing != pinarray::plan_t::ADDRESS_NODE) {
    r.reason = "unknown addressing " + std::to_string(p.addressing);
    return r;
  }
  if (by_module && (p.rows == 0 || p.cols == 0)) {
    r.reason = "ADDRESS_MODULE needs the plan's rows and cols";
    return r;
  }
  // ADDRESS_MODULE: module 1 + y * cols + x -> the node at (x, y) on this bus, 0 if none.
  std::vector<uint8_t> node_of;
  if (by_module) {
    node_of.assign(static_cast<size_t>(layout.rows) * static_cast<size_t>(layout.cols), 0);
    for (const ModulePlace& m : layout.modules) {
      node_of[static_cast<size_t>(m.y) * static_cast<size_t>(layout.cols) + m.x] = m.node;
    }
  }
  const bool latched = p.display == pinarray::plan_t::DISPLAY_LATCHED;
  std::vector<pa_frame>& out = r.plan.frames;
  std::vector<int32_t>& slots = r.plan.slots;
  out.reserve(p.items.size() + 2);
  slots.reserve(p.items.size() + 2);
  int32_t slot = 0;  // every item has its time slot, sent here or not
  auto put = [&](const pa_frame& f) {
    out.push_back(f);
    slots.push_back(slot++);
  };
  // A stream's CLEAR goes before its first part only, its LATCH after its last part only.
  const bool first_part = p.first_item == 0;
  if (latched && first_part) put(control_frame(PA_K_CTL_CLEAR, 1));  // hold until LATCH
  if (!latched && p.clear_first && first_part) put(control_frame(PA_K_CTL_CLEAR, 0));
  const size_t base = static_cast<size_t>(p.first_item);  // items named by their index in the plan
  for (size_t i = 0; i < p.items.size(); ++i) {
    const int k = p.items[i].kind;
    if (latched && (k == PA_K_CTL_CLEAR || k == PA_K_CTL_LATCH)) {
      r.reason = item_name(base + i, k) + ": a latched plan brings its own CLEAR and LATCH";
      out.clear();
      return r;
    }
    pinarray::plan_item_t it = p.items[i];
    const bool addressed =
        !(k > PA_K_NONE && k < PA_K_COUNT && pa_kind_is_term(static_cast<uint8_t>(k))) &&
        k != PA_K_CFG_ASSIGN && it.node != 0;
    if (by_module && addressed) {
      const int modules = p.rows * p.cols;
      if (it.node < 1 || it.node > modules) {
        r.reason = item_name(base + i, k) + ": module " + std::to_string(it.node) + " outside 1.." +
                   std::to_string(modules);
        out.clear();
        return r;
      }
      it.node = node_of[static_cast<size_t>(it.node - 1)];
      if (it.node == 0) {  // a module of another bus: its slot stays empty here
        pa_frame f{};
        pinarray::plan_item_t other = p.items[i];
        other.node = 1;  // a valid node id: the module number itself may exceed 127
        if (!item_to_frame(other, base + i, nullptr, &f, &r.reason)) {
          out.clear();
          return r;
        }
        ++slot;
        continue;
      }
    }
    pa_frame f{};
    if (!item_to_frame(it, base + i, &layout, &f, &r.reason)) {
      out.clear();
      return r;
    }
    put(f);
  }
  if (latched && !p.more) put(control_frame(PA_K_CTL_LATCH));
  // The last part of a stream may be empty: it only says the stream is complete.
  if (p.items.empty() && out.empty() && (first_part || p.more)) {
    r.reason = first_part ? "plan without frames (use command CANCEL to stop a plan)"
                          : "a streamed part without items must be the last (more = false)";
    return r;
  }
  r.first_item = p.first_item;
  r.more = p.more;
  r.items = static_cast<int32_t>(p.items.size());
  r.slots = slot;
  r.display = p.display;
  r.rows = p.rows;
  r.cols = p.cols;
  r.addressing = p.addressing;
  r.t_msg_s = p.t_msg_s;
  r.start_utime = p.start_utime;
  r.plan.id = p.plan_id;
  r.plan.t_msg_ns = static_cast<int64_t>(std::llround(p.t_msg_s * 1e9));
  r.ok = true;
  return r;
}

CommandResult validate_command(const pinarray::command_t& c, const Layout& layout) {
  using pinarray::command_t;
  CommandResult r;
  if (c.version != command_t::VERSION) {
    r.reason = "command version " + std::to_string(c.version) + ", expected " +
               std::to_string(command_t::VERSION);
    return r;
  }
  // An e-stop is taken whatever layout its sender was built with: stopping is never refused.
  if (c.command != command_t::ESTOP && static_cast<uint32_t>(c.layout_hash) != PA_LAYOUT_HASH) {
    r.reason = "command made for frame layout " + layout_skew(c.layout_hash);
    return r;
  }
  if (c.node < 0 || c.node > static_cast<int>(PA_NODE_MAX) ||
      (c.node != 0 && !layout.has_node(c.node))) {
    r.reason = "command node " + std::to_string(c.node) + " not 0 or a node of the layout";
    return r;
  }
  if (!std::isfinite(c.period_s)) {
    r.reason = "command period_s not finite";
    return r;
  }
  pa_msg m{};
  m.node = static_cast<uint8_t>(c.node);
  switch (c.command) {
    case command_t::ESTOP:
      m.kind = PA_K_ESTOP;
      r.action = CommandAction::Estop;
      break;
    case command_t::ESTOP_RESET:
      m.kind = PA_K_CTL_ESTOP_RESET;
      break;
    case command_t::CLEAR:
      m.kind = PA_K_CTL_CLEAR;
      break;
    case command_t::HOME:
      m.kind = PA_K_CTL_HOME;
      break;
    case command_t::ENABLE:
      m.kind = PA_K_CTL_ENABLE;
      break;
    case command_t::DISABLE:
      m.kind = PA_K_CTL_DISABLE;
      break;
    case command_t::HOLD:
      m.kind = PA_K_CTL_HOLD;
      break;
    case command_t::CANCEL:
      r.action = CommandAction::Cancel;
      r.ok = true;
      return r;
    case command_t::FEEDBACK: {
      const double ticks = c.period_s * 100.0;  // PERIOD is in 10 ms
      if (c.period_s < 0 || ticks > 255.0 + 1e-9 || std::fabs(ticks - std::round(ticks)) > 1e-6) {
        r.reason = "feedback period_s " + std::to_string(c.period_s) +
                   " not a multiple of 0.01 in 0..2.55";
        return r;
      }
      m.kind = PA_K_CTL_FEEDBACK;
      m.f[PA_CTL_FEEDBACK_PERIOD] = static_cast<int32_t>(std::lround(ticks));
      break;
    }
    case command_t::IDENTIFY:
      m.kind = PA_K_CTL_IDENTIFY;
      break;
    default:
      r.reason = "unknown command " + std::to_string(c.command);
      return r;
  }
  if (!encode_exact(m, &r.frame, &r.reason)) return r;
  r.ok = true;
  return r;
}

PlanResult plan_from_bytes(const void* buf, size_t n, const Layout& layout) {
  PlanResult r;
  r.reason = check_plan_wire(buf, n);
  if (!r.reason.empty()) return r;
  pinarray::plan_t p;
  if (p.decode(buf, 0, static_cast<int>(n)) != static_cast<int>(n)) {
    r.reason = "plan: LCM decode failed";
    return r;
  }
  return validate_plan(p, layout);
}

CommandResult command_from_bytes(const void* buf, size_t n, const Layout& layout) {
  CommandResult r;
  r.reason = check_command_wire(buf, n);
  if (!r.reason.empty()) return r;
  pinarray::command_t c;
  if (c.decode(buf, 0, static_cast<int>(n)) != static_cast<int>(n)) {
    r.reason = "command: LCM decode failed";
    return r;
  }
  return validate_command(c, layout);
}

std::vector<pa_frame> geometry_frames(const Layout& layout, uint16_t level_hu) {
  std::vector<pa_frame> v;
  for (const ModulePlace& mp : layout.modules) {
    pa_msg m{};
    m.kind = PA_K_CFG_GEOMETRY;
    m.node = mp.node;
    m.f[PA_CFG_GEOMETRY_COL] = mp.x;
    m.f[PA_CFG_GEOMETRY_ROW] = mp.y;
    m.f[PA_CFG_GEOMETRY_COLS_M1] = layout.cols - 1;
    m.f[PA_CFG_GEOMETRY_ROWS_M1] = layout.rows - 1;
    m.f[PA_CFG_GEOMETRY_LEVEL] = level_hu;
    pa_frame f{};
    std::string why;
    if (encode_exact(m, &f, &why)) v.push_back(f);
  }
  return v;
}

}  // namespace pinarrayd
