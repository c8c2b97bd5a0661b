// Exact on-wire length of a classical CAN data frame: CRC-15, bit stuffing, duration at a bitrate.
#pragma once

#include <cstdint>  // uint16_t, int64_t

#include "pinarray/protocol.h"  // pa_frame

namespace pinarrayd {

struct CanFrameBits {
  int unstuffed;  // SOF .. IFS without stuff bits: 47 + 8 * dlc (111 for 8 bytes)
  int stuff;      // stuff bits inserted between SOF and the end of the CRC field
  int total() const { return unstuffed + stuff; }
};

// CRC-15 (polynomial 0x4599) over the first n bits of bits[] (one bit per byte, 0/1).
uint16_t can_crc15(const uint8_t* bits, int n);
// The bit sequence SOF .. CRC (before stuffing) of a base-format data frame; returns its length.
// out must hold 98 bits (the length for 8 data bytes).
int can_frame_stuffed_region(const pa_frame& f, uint8_t* out);
// Count the bits of a base-format data frame on the wire, stuffing included.
CanFrameBits can_frame_bits(const pa_frame& f);
// Duration of that frame at bitrate bit/s, in nanoseconds (rounded up).
int64_t can_frame_ns(const pa_frame& f, int64_t bitrate);

}  // namespace pinarrayd
