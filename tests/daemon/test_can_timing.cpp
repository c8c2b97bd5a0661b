// Frame bit counts (CRC-15, stuffing) against frames worked out by polynomial long division.
#include <gtest/gtest.h>  // TEST, EXPECT_EQ

#include <random>  // std::mt19937

#include "can_timing.hpp"  // can_frame_bits, can_crc15, can_frame_ns

using pinarrayd::can_frame_bits;

namespace {
pa_frame fr(uint16_t id, std::initializer_list<uint8_t> d) {
  pa_frame f{};
  f.id = id;
  f.dlc = static_cast<uint8_t>(d.size());
  int i = 0;
  for (uint8_t b : d) f.data[i++] = b;
  return f;
}
// CRC of the SOF..data bits of a frame, via the bit-region helper.
uint16_t crc_of(const pa_frame& f) {
  uint8_t bits[98];
  const int n = pinarrayd::can_frame_stuffed_region(f, bits);
  uint16_t c = 0;
  for (int i = n - 15; i < n; ++i) c = static_cast<uint16_t>((c << 1) | bits[i]);
  return c;
}
}  // namespace

// Expected values: bit string SOF, id, RTR, IDE, r0, DLC, data; CRC = remainder of the string
// times x^15 modulo 0xC599 (long division, not the shift register); stuffing counted on the
// string with the CRC appended; 13 fixed bits (CRC delimiter, ACK, ACK delimiter, EOF, IFS).
struct Case {
  pa_frame f;
  uint16_t crc;
  int unstuffed, stuff;
};

TEST(CanTiming, HandComputedFrames) {
  const Case cases[] = {
      {fr(0x000, {0, 0, 0, 0, 0, 0, 0, 0}), 0x145b, 111, 16},
      {fr(0x7FF, {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF}), 0x4c89, 111, 15},
      {fr(0x105, {0x00, 0x40, 0x00, 0x04, 0, 0, 0, 0}), 0x1281, 111, 14},
      {fr(0x123, {0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88}), 0x4237, 111, 1},
      {fr(0x080, {}), 0x1c05, 47, 4},
      {fr(0x000, {0xAA}), 0x07b7, 55, 5},
      {fr(0x10F, {0x0F, 0x0F, 0x0F, 0x0F, 0x0F, 0x0F, 0x0F, 0x0F}), 0x2a08, 111, 2},
      {fr(0x7E0, {0xF0, 0x78, 0x3C, 0x1E, 0x0F, 0x87, 0xC3, 0xE1}), 0x60e0, 111, 15},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.f.id);
    EXPECT_EQ(crc_of(c.f), c.crc);
    const auto b = can_frame_bits(c.f);
    EXPECT_EQ(b.unstuffed, c.unstuffed);
    EXPECT_EQ(b.stuff, c.stuff);
  }
}

TEST(CanTiming, StuffedLengthBoundsOverRandomFrames) {
  // 98 stuffable bits for 8 bytes: at most one stuff bit per 4 bits after the first 5 -> 24.
  std::mt19937 rng(7);
  int max_total = 0;
  for (int i = 0; i < 200000; ++i) {
    pa_frame f{};
    f.id = static_cast<uint16_t>(rng() & 0x7FF);
    f.dlc = 8;
    for (auto& b : f.data) b = static_cast<uint8_t>(rng() & (i % 2 ? 0xFF : 0x01));
    const auto b = can_frame_bits(f);
    ASSERT_EQ(b.unstuffed, 111);
    ASSERT_LE(b.stuff, 24);
    max_total = std::max(max_total, b.total());
  }
  EXPECT_LE(max_total, 135);
  EXPECT_GE(max_total, 125);  // the sparse-data half reaches long runs
}

TEST(CanTiming, DurationAtBitrate) {
  const pa_frame f = fr(0x123, {0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88});  // 112 bits
  EXPECT_EQ(pinarrayd::can_frame_ns(f, 500000), 224000);
  EXPECT_EQ(pinarrayd::can_frame_ns(f, 1000000), 112000);
  EXPECT_EQ(pinarrayd::can_frame_ns(f, 125000), 896000);
}
