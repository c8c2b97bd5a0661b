/* Configuration image in EEPROM: read at boot, written byte by byte without blocking. */
#ifndef PA_NANO_EEPROM_STORE_H
#define PA_NANO_EEPROM_STORE_H

#include <stdint.h> /* uint8_t */
#include "config.h" /* PA_CFG_SIZE */

#define PA_EEPROM_CFG_ADDR 0u

void pa_ee_read(uint8_t img[PA_CFG_SIZE]);
/* Start writing img (copied); a write in progress restarts with the new image. */
void pa_ee_start(const uint8_t img[PA_CFG_SIZE]);
/* Call from the main loop: writes the next changed byte when the EEPROM is ready (3.4 ms per
 * byte), so the PID and the receive path never wait for it. Returns 1 while busy. */
uint8_t pa_ee_pump(void);

#endif /* PA_NANO_EEPROM_STORE_H */
