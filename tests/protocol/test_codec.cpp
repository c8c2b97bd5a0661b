// Codec tests: layout sanity, exhaustive edges, randomized round trips, total decode of any bytes.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <cstdint>  // uint8_t, int32_t
#include <cstring>  // std::memcmp
#include <random>   // std::mt19937_64
#include <string>   // std::string
#include <vector>   // std::vector

#include "pinarray/protocol.h"  // pa_encode, pa_decode, PA_KINDS, PA_FIELDS

namespace {

struct Field {
  uint8_t kind;
  int index;
  const char* name;
  int start, width;
  bool sgn;
  long long lo, hi;
};

std::vector<Field> all_fields() {
  std::vector<Field> v;
  int idx[PA_K_COUNT] = {};
#define PA_X_FIELD(k, name, s, w, g, lo, hi, sc, u, doc)                                    \
  v.push_back(Field{PA_K_##k, idx[PA_K_##k]++, #k "." #name, s, w, g != 0, (long long)(lo), \
                    (long long)(hi)});
  PA_FIELDS(PA_X_FIELD)
#undef PA_X_FIELD
  return v;
}

struct Kind {
  uint8_t kind;
  int fc, op, dlc;
};

std::vector<Kind> all_kinds() {
  std::vector<Kind> v;
#define PA_X_K(k, fc, op, dlc, doc) v.push_back(Kind{PA_K_##k, fc, op, dlc});
  PA_KINDS(PA_X_K)
#undef PA_X_K
  return v;
}

bool node_addressed(int fc) {
  return fc != PA_FC_TERM;
}

TEST(Layout, HashConstantIsCurrent) {
  EXPECT_EQ(PA_LAYOUT_HASH, pa_layout_hash())
      << "the layout tables changed: bump PA_PROTOCOL_VERSION and set PA_LAYOUT_HASH to 0x"
      << std::hex << pa_layout_hash();
}

TEST(Layout, FieldsFitTheirFrameWithoutOverlap) {
  for (const Kind& k : all_kinds()) {
    uint64_t used = (k.fc == PA_FC_CONTROL || k.fc == PA_FC_CONFIG) ? 0xFFull : 0ull;
    int count = 0;
    for (const Field& f : all_fields()) {
      if (f.kind != k.kind) continue;
      ++count;
      ASSERT_GE(f.width, 1) << f.name;
      ASSERT_LE(f.start + f.width, k.dlc < 0 ? 64 : 8 * k.dlc) << f.name;
      ASSERT_LE(f.start % 8 + f.width, 32) << f.name << ": the bit reader takes 32 bits at most";
      const uint64_t bits = (f.width == 64 ? ~0ull : ((1ull << f.width) - 1)) << f.start;
      EXPECT_EQ(0u, used & bits) << f.name << " overlaps another field";
      used |= bits;
      const long long rmin = f.sgn ? -(1ll << (f.width - 1)) : 0;
      const long long rmax = f.sgn ? (1ll << (f.width - 1)) - 1 : (1ll << f.width) - 1;
      EXPECT_GE(f.lo, rmin) << f.name;
      EXPECT_LE(f.hi, rmax) << f.name;
      EXPECT_LE(f.lo, f.hi) << f.name;
    }
    EXPECT_EQ(count, pa_kind_nfields(k.kind)) << pa_kind_name(k.kind);
    EXPECT_LE(count, PA_MAX_FIELDS);
  }
}

TEST(Layout, IdentifiersAreDistinctAndPrioritiesDeliberate) {
  // Every (fc, opcode) pair names one kind; e-stop wins arbitration over everything.
  for (const Kind& a : all_kinds())
    for (const Kind& b : all_kinds())
      if (a.kind != b.kind) {
        EXPECT_FALSE(a.fc == b.fc && a.op == b.op) << pa_kind_name(a.kind);
      }
  EXPECT_LT(PA_ID(PA_FC_ESTOP, 127), PA_ID(PA_FC_CONTROL, 0));
  EXPECT_LT(PA_ID(PA_FC_CONTROL, 127), PA_ID(PA_FC_TERM, 0));
  EXPECT_LT(PA_ID(PA_FC_TERM, 127), PA_ID(PA_FC_SETPOINT, 0));
  EXPECT_LT(PA_ID(PA_FC_CONFIG, 127), PA_ID(PA_FC_FEEDBACK, 0));
  EXPECT_LT(PA_ID(PA_FC_FEEDBACK, 127), PA_ID(PA_FC_HEARTBEAT, 0));
  // The term filter accepts exactly the term identifiers.
  for (unsigned id = 0; id < 0x800; ++id)
    EXPECT_EQ((id & PA_FILTER_TERMS_MASK) == PA_FILTER_TERMS_ID, PA_ID_FC(id) == PA_FC_TERM);
}

// Encode, decode, compare fields, re-encode, compare bytes.
void round_trip(const pa_msg& m) {
  pa_frame fr{};
  uint8_t clamped = 0xAA;
  ASSERT_EQ(PA_OK, pa_encode(&m, &fr, &clamped)) << pa_kind_name(m.kind);
  ASSERT_EQ(0, clamped);
  pa_msg d{};
  ASSERT_EQ(PA_OK, pa_decode(&fr, &d)) << pa_kind_name(m.kind);
  ASSERT_EQ(m.kind, d.kind);
  if (m.kind != PA_K_ESTOP && !pa_kind_is_term(m.kind)) {
    ASSERT_EQ(m.node, d.node);
  }
  if (pa_kind_is_term(m.kind)) {
    ASSERT_EQ(m.replace != 0, d.replace != 0);
  }
  for (int i = 0; i < PA_MAX_FIELDS; ++i)
    ASSERT_EQ(m.f[i], d.f[i]) << pa_kind_name(m.kind) << " field " << i;
  pa_frame again{};
  ASSERT_EQ(PA_OK, pa_encode(&d, &again, nullptr));
  ASSERT_EQ(fr.id, again.id);
  ASSERT_EQ(fr.dlc, again.dlc);
  ASSERT_EQ(0, std::memcmp(fr.data, again.data, 8));
}

TEST(Codec, RandomRoundTripEveryKind) {
  std::mt19937_64 rng(20261214);
  const auto fields = all_fields();
  long long cases = 0;
  for (const Kind& k : all_kinds()) {
    for (int i = 0; i < 10000; ++i) {
      pa_msg m{};
      m.kind = k.kind;
      m.node = node_addressed(k.fc) ? static_cast<uint8_t>(rng() % 128) : 0;
      m.replace = pa_kind_is_term(k.kind) ? static_cast<uint8_t>(rng() & 1) : 0;
      for (const Field& f : fields) {
        if (f.kind != k.kind) continue;
        // A third of the values sit on or next to the range edges.
        const uint64_t r = rng();
        long long v;
        switch (r % 6) {
          case 0:
            v = f.lo;
            break;
          case 1:
            v = f.hi;
            break;
          case 2:
            v = f.lo + (f.hi > f.lo ? 1 : 0);
            break;
          default:
            v = f.lo + static_cast<long long>((r >> 8) % static_cast<uint64_t>(f.hi - f.lo + 1));
            break;
        }
        m.f[f.index] = static_cast<int32_t>(static_cast<uint32_t>(v));
      }
      round_trip(m);
      if (HasFatalFailure()) return;
      ++cases;
    }
  }
  EXPECT_GE(cases, 100000);
}

TEST(Codec, SaturatesExactlyAtEveryRangeEdge) {
  for (const Field& f : all_fields()) {
    if (f.width >= 32) continue;  // full-range bit patterns cannot leave their range
    for (int side = 0; side < 2; ++side) {
      pa_msg m{};
      m.kind = f.kind;
      // Other fields at a valid value (their lo) so that only f can clamp.
      for (const Field& o : all_fields())
        if (o.kind == f.kind) m.f[o.index] = static_cast<int32_t>(o.lo);
      const long long edge = side ? f.hi : f.lo;
      const long long out = side ? f.hi + 1 : f.lo - 1;
      pa_frame fr{};
      uint8_t clamped = 0;
      m.f[f.index] = static_cast<int32_t>(edge);
      EXPECT_EQ(PA_OK, pa_encode(&m, &fr, &clamped)) << f.name;
      EXPECT_EQ(0, clamped) << f.name;
      m.f[f.index] = static_cast<int32_t>(out);
      EXPECT_EQ(PA_SATURATED, pa_encode(&m, &fr, &clamped)) << f.name << " " << out;
      EXPECT_EQ(1u << f.index, clamped) << f.name;
      pa_msg d{};
      ASSERT_EQ(PA_OK, pa_decode(&fr, &d)) << f.name;
      EXPECT_EQ(edge, d.f[f.index]) << f.name << " must clamp to its edge, never wrap";
      m.f[f.index] = side ? INT32_MAX : INT32_MIN;
      EXPECT_EQ(PA_SATURATED, pa_encode(&m, &fr, &clamped)) << f.name;
      ASSERT_EQ(PA_OK, pa_decode(&fr, &d));
      EXPECT_EQ(edge, d.f[f.index]) << f.name;
    }
  }
}

TEST(Codec, RejectsWithDefinedReasons) {
  pa_frame fr{};
  pa_msg m{};
  fr.id = PA_ID(PA_FC_TERM, 1);
  fr.dlc = 7;
  EXPECT_EQ(PA_ERR_DLC, pa_decode(&fr, &m));
  EXPECT_EQ(PA_K_NONE, m.kind);
  fr.dlc = 9;
  EXPECT_EQ(PA_ERR_DLC, pa_decode(&fr, &m));
  fr.dlc = 8;
  fr.id = PA_ID(PA_FC_TERM, 0x10 | 1);  // reserved identifier bit
  EXPECT_EQ(PA_ERR_ID, pa_decode(&fr, &m));
  fr.id = PA_ID(PA_FC_TERM, 7);  // no such form
  EXPECT_EQ(PA_ERR_ID, pa_decode(&fr, &m));
  fr.id = PA_ID(9, 1);  // unused function code
  EXPECT_EQ(PA_ERR_ID, pa_decode(&fr, &m));
  fr.id = 0x800;
  EXPECT_EQ(PA_ERR_ID, pa_decode(&fr, &m));
  fr.id = PA_ID(PA_FC_CONTROL, 0);
  fr.data[0] = 0;  // opcode 0 is not a command
  EXPECT_EQ(PA_ERR_OPCODE, pa_decode(&fr, &m));
  fr.data[0] = 2;  // LATCH with a stray argument byte
  fr.data[3] = 1;
  EXPECT_EQ(PA_ERR_RESERVED, pa_decode(&fr, &m));
  // Setpoint beyond +-2 strokes: decodes to a range rejection, never to a wrapped height.
  pa_frame sp{};
  sp.id = PA_ID(PA_FC_SETPOINT, 3);
  sp.dlc = 8;
  const uint32_t big = 131073;
  std::memcpy(sp.data, &big, 4);  // little-endian host
  EXPECT_EQ(PA_ERR_RANGE, pa_decode(&sp, &m));
  for (int i = 0; i < PA_MAX_FIELDS; ++i) EXPECT_EQ(0, m.f[i]);
  // An e-stop is never rejected, whatever it carries.
  pa_frame es{};
  es.id = PA_ID(PA_FC_ESTOP, 5);
  es.dlc = 3;
  es.data[0] = 0xFF;
  EXPECT_EQ(PA_OK, pa_decode(&es, &m));
  EXPECT_EQ(PA_K_ESTOP, m.kind);
  EXPECT_EQ(5, m.node);
  // Encode refuses kinds and nodes outside the protocol.
  pa_msg bad{};
  bad.kind = PA_K_COUNT;
  EXPECT_EQ(PA_ERR_KIND, pa_encode(&bad, &fr, nullptr));
  bad.kind = PA_K_SETPOINT;
  bad.node = 128;
  EXPECT_EQ(PA_ERR_KIND, pa_encode(&bad, &fr, nullptr));
}

TEST(Codec, EveryReservedBitIsRejected) {
  for (const Kind& k : all_kinds()) {
    if (k.kind == PA_K_ESTOP) continue;
    pa_msg m{};
    m.kind = k.kind;
    for (const Field& f : all_fields())
      if (f.kind == k.kind) m.f[f.index] = static_cast<int32_t>(f.lo);
    pa_frame fr{};
    ASSERT_EQ(PA_OK, pa_encode(&m, &fr, nullptr));
    for (int bit = 0; bit < 64; ++bit) {
      pa_frame t = fr;
      t.data[bit / 8] = static_cast<uint8_t>(t.data[bit / 8] ^ (1u << (bit % 8)));
      pa_msg d{};
      const int st = pa_decode(&t, &d);
      bool in_field = (k.fc == PA_FC_CONTROL || k.fc == PA_FC_CONFIG) && bit < 8;
      for (const Field& f : all_fields())
        if (f.kind == k.kind && bit >= f.start && bit < f.start + f.width) in_field = true;
      if (!in_field) {
        EXPECT_EQ(PA_ERR_RESERVED, st) << pa_kind_name(k.kind) << " bit " << bit;
      }
    }
  }
}

// Any 8 bytes with any identifier and length: a defined result, and an accepted frame is
// exactly the encoding of what it decoded to (nothing is accepted that the encoder would not
// produce, except an e-stop's ignored payload). Run under ASan/UBSan as protocol_asan_ubsan.
TEST(Codec, DecodeIsTotalOnRandomFrames) {
  std::mt19937_64 rng(7);
  long long ok = 0;
  for (int i = 0; i < 1000000; ++i) {
    pa_frame fr{};
    const uint64_t r = rng();
    fr.id = static_cast<uint16_t>(r & 0xFFF);  // includes ids beyond 11 bits
    fr.dlc = static_cast<uint8_t>((r >> 12) % 10);
    const uint64_t data = rng();
    // Mostly sparse data so that valid frames (reserved bits zero) are hit often.
    const uint64_t mask = (r >> 20) & 1 ? rng() & rng() & rng() : ~0ull;
    for (int b = 0; b < 8; ++b) fr.data[b] = static_cast<uint8_t>((data & mask) >> (8 * b));
    if ((r >> 21) & 1) fr.data[0] = static_cast<uint8_t>((r >> 24) % 12);  // plausible opcodes
    pa_msg m{};
    const int st = pa_decode(&fr, &m);
    ASSERT_LE(st, PA_OK);
    if (st != PA_OK) {
      ASSERT_EQ(PA_K_NONE, m.kind);
      continue;
    }
    ++ok;
    if (m.kind == PA_K_ESTOP) continue;
    pa_frame again{};
    ASSERT_EQ(PA_OK, pa_encode(&m, &again, nullptr));
    ASSERT_EQ(fr.id, again.id);
    ASSERT_EQ(fr.dlc, again.dlc);
    ASSERT_EQ(0, std::memcmp(fr.data, again.data, 8)) << pa_kind_name(m.kind);
  }
  EXPECT_GT(ok, 10000);  // the generator does reach valid frames of many kinds
}

}  // namespace
