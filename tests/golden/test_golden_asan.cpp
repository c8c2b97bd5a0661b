// pa_decode/pa_encode/pa_eval under ASan+UBSan: 10^6 random frames and every golden frame.
//
// This binary compiles the codec and the term evaluation itself with -fsanitize=address,undefined
// and -fno-sanitize-recover, so an out-of-bounds read or a signed overflow aborts the test.
#include <cstdint>  // uint64_t

#include <gtest/gtest.h>      // TEST, ASSERT_EQ
#include <nlohmann/json.hpp>  // nlohmann::json

#include "golden_io.hpp"         // golden::load, frame, kinds
#include "pinarray/protocol.h"   // pa_decode, pa_encode, PA_K_*
#include "pinarray/term_eval.h"  // pa_geom_init, pa_eval

namespace {

struct Rng {  // splitmix64: reproducible failures
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
};

// What every decode must satisfy, and for accepted frames: re-encoding gives the same frame,
// every field is in range, and pa_eval runs (sanitized) at a few module positions.
void check(const pa_frame& fr, Rng& rng, int* accepted) {
  pa_msg m;
  int st = pa_decode(&fr, &m);
  if (st != PA_OK) {
    ASSERT_LT(st, 0);
    ASSERT_EQ(m.kind, PA_K_NONE);
    for (int i = 0; i < PA_MAX_FIELDS; ++i) ASSERT_EQ(m.f[i], 0);
    return;
  }
  ++*accepted;
  ASSERT_GT(m.kind, PA_K_NONE);
  ASSERT_LT(m.kind, PA_K_COUNT);
  const auto& k = golden::kinds()[m.kind - 1u];
  for (const auto& f : k.fields) {
    if (!f.full32()) {
      ASSERT_GE(m.f[f.index], f.lo);
      ASSERT_LE(m.f[f.index], f.hi);
    }
  }
  pa_frame again;
  uint8_t clamped = 0xFF;
  ASSERT_EQ(pa_encode(&m, &again, &clamped), PA_OK);
  ASSERT_EQ(clamped, 0);
  if (m.kind == PA_K_ESTOP) {  // any DLC and data decode to ESTOP; it encodes with DLC 0
    ASSERT_EQ(again.id, fr.id);
    return;
  }
  ASSERT_EQ(again.id, fr.id);
  ASSERT_EQ(again.dlc, fr.dlc);
  for (int i = 0; i < 8; ++i) ASSERT_EQ(again.data[i], fr.data[i]);
  if (pa_kind_is_term(m.kind)) {
    for (int i = 0; i < 3; ++i) {
      uint16_t cols = (uint16_t)(1u + rng.next() % 256u);
      uint16_t rows = (uint16_t)(1u + rng.next() % 256u);
      pa_geom g;
      ASSERT_EQ(
          pa_geom_init(&g, (uint8_t)(rng.next() % cols), (uint8_t)(rng.next() % rows), cols, rows),
          0);
      int32_t v = pa_eval(&g, &m);
      // |a| <= 2^15 units of 4 hu, times the DCT weight (at most 2 x 2 for DCT2D): 2^19 hu.
      ASSERT_LE(v, 1 << 19);
      ASSERT_GE(v, -(1 << 19));
    }
  }
}

// A third random bytes, a third valid frames of random kinds and fields (so the accepted path and
// pa_eval see every kind), a third valid frames with one identifier or data bit flipped.
pa_frame random_frame(Rng& rng, int i) {
  pa_frame fr{};
  uint64_t r = rng.next();
  if (i % 3 == 0) {
    fr.id = (uint16_t)(r & 0xFFFu);       // beyond 11 bits too
    fr.dlc = (uint8_t)((r >> 12) & 15u);  // 0..15: DLC > 8 must be rejected, not read
    uint64_t d = rng.next();
    if ((r >> 16) & 1u) d &= rng.next() & rng.next();  // sparse: fewer reserved bits set
    for (int b = 0; b < 8; ++b) fr.data[b] = (uint8_t)(d >> (8 * b));
    return fr;
  }
  const auto& k = golden::kinds()[r % golden::kinds().size()];
  pa_msg m{};
  m.kind = (uint8_t)k.kind;
  m.node = (uint8_t)((r >> 8) & 0x7Fu);
  m.replace = (uint8_t)((r >> 15) & 1u);
  for (const auto& f : k.fields) {
    uint64_t v = rng.next();
    m.f[f.index] = f.full32() ? (int32_t)(uint32_t)v
                              : (int32_t)(f.lo + (int64_t)(v % (uint64_t)(f.hi - f.lo + 1)));
  }
  uint8_t clamped = 0;
  EXPECT_EQ(pa_encode(&m, &fr, &clamped), PA_OK) << k.name << " clamped " << (int)clamped;
  if (i % 3 == 2) {
    unsigned bit = (unsigned)((r >> 16) % 75u);  // 0..63 data, 64..74 identifier
    if (bit < 64) {
      fr.data[bit / 8] = (uint8_t)(fr.data[bit / 8] ^ (1u << (bit % 8)));
    } else {
      fr.id = (uint16_t)(fr.id ^ (1u << (bit - 64)));
    }
  }
  return fr;
}

TEST(GoldenAsan, RandomFramesDecodeTotally) {
  Rng rng{12345};
  int accepted = 0;
  for (int i = 0; i < 1000000; ++i) {
    check(random_frame(rng, i), rng, &accepted);
    if (HasFatalFailure()) return;
  }
  EXPECT_GT(accepted, 333333);  // every valid frame, plus the bit flips that stay valid
}

TEST(GoldenAsan, GoldenFrames) {
  const nlohmann::json j = golden::load(PINARRAY_GOLDEN_JSON);
  Rng rng{99};
  int accepted = 0;
  size_t n = 0;
  for (const char* list : {"frames", "decode"}) {
    for (const auto& v : j.at(list)) {
      SCOPED_TRACE(v.at("name").get<std::string>());
      check(golden::frame(v), rng, &accepted);
      if (HasFatalFailure()) return;
      ++n;
    }
  }
  EXPECT_EQ(n, j.at("frames").size() + j.at("decode").size());
  EXPECT_GE((size_t)accepted, j.at("frames").size());
}

}  // namespace
