/* Length on the wire of a classical CAN data frame, with the real bit stuffing. */
#ifndef PA_CAN_BITS_H
#define PA_CAN_BITS_H

#include <stdint.h> /* uint8_t, uint16_t */

/* Bit times from SOF to the end of the 3-bit intermission: 47 + 8 dlc + stuff bits + 3
 * (111..135 for 8 data bytes). */
int can_frame_bits(uint16_t id, uint8_t dlc, const uint8_t* data);

#endif /* PA_CAN_BITS_H */
