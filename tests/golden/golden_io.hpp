// Reading tests/golden/vectors.json into pa_frame / pa_msg, shared by the golden tests.
#pragma once

#include <cstdint>    // uint8_t, int64_t
#include <fstream>    // std::ifstream
#include <stdexcept>  // std::runtime_error
#include <string>     // std::string
#include <vector>     // std::vector

#include <nlohmann/json.hpp>  // nlohmann::json

#include "layout_table.hpp"     // pinarray::layout::Kind, kinds
#include "pinarray/protocol.h"  // pa_frame, pa_msg

namespace golden {

inline nlohmann::json load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  return nlohmann::json::parse(in);
}

inline const std::vector<pinarray::layout::Kind>& kinds() {
  static const std::vector<pinarray::layout::Kind> k = pinarray::layout::kinds();
  return k;
}

inline const pinarray::layout::Kind& kind(const std::string& name) {
  for (const auto& k : kinds()) {
    if (k.name == name) return k;
  }
  throw std::runtime_error("golden vector names an unknown kind " + name);
}

inline pa_frame frame(const nlohmann::json& v) {
  pa_frame fr{};
  fr.id = v.at("id").get<uint16_t>();
  fr.dlc = v.at("dlc").get<uint8_t>();
  const auto& d = v.at("data");
  if (d.size() != 8) throw std::runtime_error("data is not 8 bytes");
  for (size_t i = 0; i < 8; ++i) fr.data[i] = d[i].get<uint8_t>();
  return fr;
}

// A message from the named raw fields (32-bit unsigned values become their int32 bit pattern).
inline pa_msg msg(const nlohmann::json& v, const char* fields_key) {
  const auto& k = kind(v.at("kind").get<std::string>());
  pa_msg m{};
  m.kind = (uint8_t)k.kind;
  m.node = v.at("node").get<uint8_t>();
  m.replace = v.at("replace").get<bool>() ? 1 : 0;
  const auto& f = v.at(fields_key);
  if (f.size() != k.fields.size()) throw std::runtime_error("field count differs from layout");
  for (const auto& fd : k.fields) m.f[fd.index] = (int32_t)(uint32_t)f.at(fd.name).get<int64_t>();
  return m;
}

// The raw value of a decoded field as the vectors write it.
inline int64_t raw(const pinarray::layout::Field& f, int32_t v) {
  return f.full32() ? (int64_t)(uint32_t)v : (int64_t)v;
}

}  // namespace golden
