// The C codec and pa_eval reproduce every golden vector: fields, bytes, statuses, module values.
#include <set>     // std::set
#include <string>  // std::string

#include <gtest/gtest.h>      // TEST, EXPECT_EQ
#include <nlohmann/json.hpp>  // nlohmann::json

#include "golden_io.hpp"         // golden::load, frame, msg, kind, raw
#include "pinarray/protocol.h"   // pa_decode, pa_encode, pa_kind_name, PA_LAYOUT_HASH
#include "pinarray/term_eval.h"  // pa_geom_init, pa_eval

namespace {

const nlohmann::json& vectors() {
  static const nlohmann::json j = golden::load(PINARRAY_GOLDEN_JSON);
  return j;
}

std::string status_name(int st) {
  for (const auto& c : pinarray::layout::statuses()) {
    if (c.value == st) return c.name;
  }
  return "UNKNOWN";
}

TEST(Golden, MadeFromThisHeader) {
  EXPECT_EQ(vectors().at("protocol_version").get<int>(), PA_PROTOCOL_VERSION);
  EXPECT_EQ(vectors().at("layout_hash").get<uint32_t>(), PA_LAYOUT_HASH);
  EXPECT_EQ(pa_layout_hash(), PA_LAYOUT_HASH);
}

// Every kind has vectors, every term form with and without replace, every decode status.
TEST(Golden, CoversEveryKindAndStatus) {
  std::set<std::string> kinds, replaced, statuses;
  for (const auto& v : vectors().at("frames")) {
    kinds.insert(v.at("kind").get<std::string>());
    if (v.at("replace").get<bool>()) replaced.insert(v.at("kind").get<std::string>());
  }
  for (const auto& v : vectors().at("decode")) statuses.insert(v.at("status").get<std::string>());
  for (const auto& k : golden::kinds()) {
    EXPECT_TRUE(kinds.count(k.name)) << k.name;
    if (k.is_term()) {
      EXPECT_TRUE(replaced.count(k.name)) << k.name;
    }
  }
  for (const char* s : {"OK", "ERR_ID", "ERR_DLC", "ERR_OPCODE", "ERR_RESERVED", "ERR_RANGE"}) {
    EXPECT_TRUE(statuses.count(s)) << s;
  }
}

TEST(Golden, FramesDecodeToTheirFields) {
  for (const auto& v : vectors().at("frames")) {
    SCOPED_TRACE(v.at("name").get<std::string>());
    const auto& k = golden::kind(v.at("kind").get<std::string>());
    pa_frame fr = golden::frame(v);
    pa_msg m;
    ASSERT_EQ(pa_decode(&fr, &m), PA_OK);
    EXPECT_STREQ(pa_kind_name(m.kind), k.name.c_str());
    EXPECT_EQ(m.node, v.at("node").get<int>());
    EXPECT_EQ(m.replace != 0, v.at("replace").get<bool>());
    for (const auto& f : k.fields) {
      int64_t r = golden::raw(f, m.f[f.index]);
      EXPECT_EQ(r, v.at("fields").at(f.name).get<int64_t>()) << f.name;
      EXPECT_EQ((double)r * f.scale, v.at("physical").at(f.name).get<double>()) << f.name;
    }
  }
}

TEST(Golden, InputsEncodeToTheBytes) {
  for (const auto& v : vectors().at("frames")) {
    SCOPED_TRACE(v.at("name").get<std::string>());
    const auto& k = golden::kind(v.at("kind").get<std::string>());
    const pa_frame want = golden::frame(v);
    for (const char* key : {"input", "fields"}) {
      pa_msg m = golden::msg(v, key);
      pa_frame fr;
      uint8_t clamped = 0xFF;
      int st = pa_encode(&m, &fr, &clamped);
      EXPECT_EQ(fr.id, want.id) << key;
      EXPECT_EQ(fr.dlc, want.dlc) << key;
      for (int i = 0; i < 8; ++i) EXPECT_EQ(fr.data[i], want.data[i]) << key << " byte " << i;
      if (std::string(key) == "fields") {
        EXPECT_EQ(st, PA_OK);  // decoded fields are in range: nothing to clamp
        EXPECT_EQ(clamped, 0);
        continue;
      }
      EXPECT_EQ(status_name(st), v.at("encode_status").get<std::string>());
      std::set<std::string> names;
      for (const auto& f : k.fields) {
        if (clamped & (1u << f.index)) names.insert(f.name);
      }
      std::set<std::string> want_names;
      for (const auto& n : v.at("clamped")) want_names.insert(n.get<std::string>());
      EXPECT_EQ(names, want_names);
    }
  }
}

TEST(Golden, TermValuesAtModules) {
  size_t n = 0;
  for (const auto& v : vectors().at("frames")) {
    const auto& k = golden::kind(v.at("kind").get<std::string>());
    if (!k.is_term()) {
      EXPECT_FALSE(v.contains("eval"));
      continue;
    }
    SCOPED_TRACE(v.at("name").get<std::string>());
    pa_frame fr = golden::frame(v);
    pa_msg m;
    ASSERT_EQ(pa_decode(&fr, &m), PA_OK);
    ASSERT_FALSE(v.at("eval").empty());
    for (const auto& p : v.at("eval")) {
      pa_geom g;
      ASSERT_EQ(pa_geom_init(&g, p.at("x").get<uint8_t>(), p.at("y").get<uint8_t>(),
                             p.at("cols").get<uint16_t>(), p.at("rows").get<uint16_t>()),
                0);
      EXPECT_EQ(pa_eval(&g, &m), p.at("hu").get<int32_t>()) << p.dump();
      ++n;
    }
  }
  EXPECT_GT(n, 500u);
}

TEST(Golden, DecodeStatusesAndFields) {
  for (const auto& v : vectors().at("decode")) {
    SCOPED_TRACE(v.at("name").get<std::string>());
    pa_frame fr = golden::frame(v);
    pa_msg m;
    int st = pa_decode(&fr, &m);
    EXPECT_EQ(status_name(st), v.at("status").get<std::string>());
    EXPECT_STREQ(pa_kind_name(m.kind), v.at("kind").get<std::string>().c_str());
    EXPECT_EQ(m.node, v.at("node").get<int>());
    EXPECT_EQ(m.replace != 0, v.at("replace").get<bool>());
    if (st != PA_OK) {
      EXPECT_TRUE(v.at("fields").empty());
      for (int i = 0; i < PA_MAX_FIELDS; ++i) EXPECT_EQ(m.f[i], 0);
      continue;
    }
    const auto& k = golden::kind(v.at("kind").get<std::string>());
    for (const auto& f : k.fields) {
      EXPECT_EQ(golden::raw(f, m.f[f.index]), v.at("fields").at(f.name).get<int64_t>());
    }
  }
}

}  // namespace
