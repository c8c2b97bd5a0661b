// Small builders shared by the daemon tests: encoded frames and plan_t messages.
#pragma once

#include <cstdint>           // int32_t
#include <initializer_list>  // std::initializer_list
#include <vector>            // std::vector

#include "pinarray/plan_t.hpp"  // pinarray::plan_t
#include "pinarray/protocol.h"  // pa_msg, pa_encode

namespace testing_pa {

inline pa_frame frame(uint8_t kind, uint8_t node, std::initializer_list<int32_t> f,
                      bool replace = false) {
  pa_msg m{};
  m.kind = kind;
  m.node = node;
  m.replace = replace ? 1 : 0;
  int i = 0;
  for (int32_t v : f) m.f[i++] = v;
  pa_frame fr{};
  pa_encode(&m, &fr, nullptr);
  return fr;
}

inline pinarray::plan_item_t item(int16_t kind, int16_t node, std::initializer_list<int32_t> f,
                                  bool replace = false) {
  pinarray::plan_item_t it{};
  it.kind = kind;
  it.node = node;
  it.replace = replace;
  for (int i = 0; i < 7; ++i) it.field[i] = 0;
  int i = 0;
  for (int32_t v : f) it.field[i++] = v;
  return it;
}

inline pinarray::plan_t plan(std::vector<pinarray::plan_item_t> items, int8_t display = 0,
                             bool clear_first = false, int64_t id = 1) {
  pinarray::plan_t p;
  p.utime = 0;
  p.version = pinarray::plan_t::VERSION;
  p.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
  p.first_item = 0;  // a whole plan, not a streamed part
  p.more = false;
  p.plan_id = id;
  p.source = "test";
  p.display = display;
  p.clear_first = clear_first;
  p.rows = 4;
  p.cols = 4;
  p.t_msg_s = 0;
  p.start_utime = 0;
  p.addressing = pinarray::plan_t::ADDRESS_NODE;
  p.num_items = static_cast<int32_t>(items.size());
  p.items = std::move(items);
  return p;
}

inline std::vector<uint8_t> bytes(const pinarray::plan_t& p) {
  std::vector<uint8_t> b(static_cast<size_t>(p.getEncodedSize()));
  p.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

inline bool same(const pa_frame& a, const pa_frame& b) {
  if (a.id != b.id || a.dlc != b.dlc) return false;
  for (int i = 0; i < 8; ++i) {
    if (a.data[i] != b.data[i]) return false;
  }
  return true;
}

}  // namespace testing_pa
