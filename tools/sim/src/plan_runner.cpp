// plan_t -> timed frames on the simulated buses.
#include "pinarray/sim/plan_runner.hpp"

#include <cmath>      // std::llround
#include <stdexcept>  // std::invalid_argument
#include <string>     // std::to_string
#include <vector>     // std::vector

#include "pinarray/protocol.h"  // PA_LAYOUT_HASH

namespace pinarray::sim {

namespace {
struct Slot {
  int bus;
  pa_frame f;
};

pa_frame encode_exact(const pa_msg& m, const std::string& what) {
  pa_frame f;
  uint8_t clamped = 0;
  const int st = pa_encode(&m, &f, &clamped);
  if (st != PA_OK) {
    throw std::invalid_argument(what + ": " + pa_status_name(st) +
                                (st == PA_SATURATED ? " (a field is out of range)" : ""));
  }
  return f;
}
}  // namespace

PlanSchedule schedule_plan(SimArray& a, const pinarray::plan_t& p, int64_t t0_ns,
                           double default_t_msg_s) {
  if (p.version != pinarray::plan_t::VERSION) {
    throw std::invalid_argument("plan version " + std::to_string(p.version) + ", expected " +
                                std::to_string(pinarray::plan_t::VERSION));
  }
  if (static_cast<uint32_t>(p.layout_hash) != PA_LAYOUT_HASH) {
    throw std::invalid_argument(
        "plan made for another frame layout (its layout_hash is not "
        "this build's PA_LAYOUT_HASH)");
  }
  if (p.first_item != 0 || p.more) {
    // Streamed parts are appended by pinarrayd as they come; the simulator schedules a whole
    // plan up front.
    throw std::invalid_argument("a streamed plan part (first_item " + std::to_string(p.first_item) +
                                (p.more ? ", more" : "") + "): the simulator takes whole plans");
  }
  if (p.num_items != static_cast<int32_t>(p.items.size())) {
    throw std::invalid_argument("num_items does not match the items");
  }
  if ((p.rows != 0 || p.cols != 0) && (p.rows != a.config().rows || p.cols != a.config().cols)) {
    throw std::invalid_argument(
        "plan for " + std::to_string(p.rows) + "x" + std::to_string(p.cols) + ", array is " +
        std::to_string(a.config().rows) + "x" + std::to_string(a.config().cols));
  }
  const double t_msg = p.t_msg_s > 0 ? p.t_msg_s : default_t_msg_s;
  if (!(t_msg >= 0.0002 && t_msg <= 0.1)) throw std::invalid_argument("t_msg outside 0.2..100 ms");
  std::vector<Slot> slots;
  auto control = [&](uint8_t kind, int32_t hold) {
    pa_msg m{};
    m.kind = kind;
    m.node = PA_NODE_ALL;
    if (kind == PA_K_CTL_CLEAR) m.f[PA_CTL_CLEAR_HOLD] = hold;
    slots.push_back({-1, encode_exact(m, pa_kind_name(kind))});
  };
  const bool latched = p.display == pinarray::plan_t::DISPLAY_LATCHED;
  if (latched)
    control(PA_K_CTL_CLEAR, 1);
  else if (p.display == pinarray::plan_t::DISPLAY_PROGRESSIVE && p.clear_first)
    control(PA_K_CTL_CLEAR, 0);
  else if (p.display != pinarray::plan_t::DISPLAY_RAW &&
           p.display != pinarray::plan_t::DISPLAY_PROGRESSIVE) {
    throw std::invalid_argument("unknown display mode " + std::to_string(p.display));
  }
  for (size_t i = 0; i < p.items.size(); ++i) {
    const pinarray::plan_item_t& it = p.items[i];
    const std::string what = "item " + std::to_string(i);
    if (it.kind <= PA_K_NONE || it.kind >= PA_K_COUNT)
      throw std::invalid_argument(what + ": bad kind");
    pa_msg m{};
    m.kind = static_cast<uint8_t>(it.kind);
    m.replace = it.replace ? 1 : 0;
    for (int k = 0; k < PA_MAX_FIELDS; ++k) m.f[k] = it.field[k];
    int bus = -1;
    if (!pa_kind_is_term(m.kind) && it.node != 0) {
      const int mod = it.node - 1;
      if (mod < 0 || mod >= a.size())
        throw std::invalid_argument(what + ": no module " + std::to_string(it.node));
      const Placement pl = a.placement(mod);
      bus = pl.bus;
      m.node = pl.node;
    }
    slots.push_back({bus, encode_exact(m, what + " " + pa_kind_name(m.kind))});
  }
  if (latched) control(PA_K_CTL_LATCH, 0);
  const auto tm = static_cast<int64_t>(std::llround(t_msg * 1e9));
  PlanSchedule s;
  for (size_t k = 0; k < slots.size(); ++k) {
    a.send(slots[k].bus, slots[k].f, t0_ns + static_cast<int64_t>(k) * tm);
  }
  s.frames = static_cast<int>(slots.size());
  s.t_end_ns = t0_ns + static_cast<int64_t>(slots.size()) * tm;
  return s;
}

}  // namespace pinarray::sim
