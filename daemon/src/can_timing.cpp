// Bit-level model of a CAN 2.0A data frame, for the simulated bus's frame durations.
#include "can_timing.hpp"

namespace pinarrayd {

uint16_t can_crc15(const uint8_t* bits, int n) {
  // ISO 11898-1: shift register, polynomial x^15+x^14+x^10+x^8+x^7+x^4+x^3+1, initial 0.
  uint16_t crc = 0;
  for (int i = 0; i < n; ++i) {
    const unsigned nxt = (bits[i] & 1u) ^ ((crc >> 14) & 1u);
    crc = static_cast<uint16_t>((crc << 1) & 0x7FFFu);
    if (nxt) crc = static_cast<uint16_t>(crc ^ 0x4599u);
  }
  return crc;
}

namespace {
int put(uint8_t* out, int pos, unsigned value, int width) {
  for (int b = width - 1; b >= 0; --b) out[pos++] = static_cast<uint8_t>((value >> b) & 1u);
  return pos;
}
}  // namespace

int can_frame_stuffed_region(const pa_frame& f, uint8_t* out) {
  const int dlc = f.dlc > 8 ? 8 : f.dlc;
  int pos = 0;
  pos = put(out, pos, 0, 1);               // SOF (dominant)
  pos = put(out, pos, f.id & 0x7FFu, 11);  // identifier, MSB first
  pos = put(out, pos, 0, 1);               // RTR = 0: data frame
  pos = put(out, pos, 0, 1);               // IDE = 0: base format
  pos = put(out, pos, 0, 1);               // r0
  pos = put(out, pos, f.dlc & 0xFu, 4);    // DLC as sent
  for (int i = 0; i < dlc; ++i) pos = put(out, pos, f.data[i], 8);
  const uint16_t crc = can_crc15(out, pos);
  pos = put(out, pos, crc, 15);
  return pos;
}

CanFrameBits can_frame_bits(const pa_frame& f) {
  uint8_t bits[98];
  const int n = can_frame_stuffed_region(f, bits);
  // After five equal bits the transmitter inserts one complementary bit, which itself starts
  // the next run (so 0000011111 needs two stuff bits, not one).
  int stuff = 0;
  int run = 1;
  uint8_t last = bits[0];
  for (int i = 1; i < n; ++i) {
    if (bits[i] == last) {
      if (++run == 5) {
        ++stuff;
        last = static_cast<uint8_t>(!last);  // the stuff bit
        run = 1;
      }
    } else {
      last = bits[i];
      run = 1;
    }
  }
  // CRC delimiter 1, ACK slot 1, ACK delimiter 1, EOF 7, intermission 3: never stuffed.
  return CanFrameBits{n + 13, stuff};
}

int64_t can_frame_ns(const pa_frame& f, int64_t bitrate) {
  const int64_t bits = can_frame_bits(f).total();
  return (bits * 1000000000LL + bitrate - 1) / bitrate;
}

}  // namespace pinarrayd
