/* CAN 2.0A frame length: CRC-15 over SOF..data, stuff bits over SOF..CRC (ISO 11898-1). */
#include "can_bits.h" /* can_frame_bits */

int can_frame_bits(uint16_t id, uint8_t dlc, const uint8_t* data) {
  uint8_t bits[128];
  int n = 0, i, b, stuff = 0, run = 0, prev = -1;
  uint16_t crc = 0;
  bits[n++] = 0; /* SOF */
  for (i = 10; i >= 0; --i) bits[n++] = (uint8_t)((id >> i) & 1);
  bits[n++] = 0; /* RTR */
  bits[n++] = 0; /* IDE */
  bits[n++] = 0; /* r0 */
  for (i = 3; i >= 0; --i) bits[n++] = (uint8_t)((dlc >> i) & 1);
  for (i = 0; i < dlc && i < 8; ++i) {
    for (b = 7; b >= 0; --b) bits[n++] = (uint8_t)((data[i] >> b) & 1);
  }
  for (i = 0; i < n; ++i) { /* CRC-15, polynomial 0x4599 */
    int nxt = bits[i] ^ ((crc >> 14) & 1);
    crc = (uint16_t)((crc << 1) & 0x7FFF);
    if (nxt) crc ^= 0x4599;
  }
  for (i = 14; i >= 0; --i) bits[n++] = (uint8_t)((crc >> i) & 1);
  /* After five equal bits the transmitter inserts the complement, which starts a new run. */
  for (i = 0; i < n; ++i) {
    if (bits[i] == prev) {
      ++run;
    } else {
      prev = bits[i];
      run = 1;
    }
    if (run == 5) {
      ++stuff;
      prev = !bits[i];
      run = 1;
    }
  }
  /* CRC delimiter, ACK slot, ACK delimiter, 7 EOF, 3 intermission. */
  return n + stuff + 1 + 1 + 1 + 7 + 3;
}
