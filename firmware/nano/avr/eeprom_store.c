/* Non-blocking EEPROM writer for the configuration image. */
#include "eeprom_store.h" /* pa_ee_* */
#include <avr/eeprom.h>   /* eeprom_read_block, eeprom_is_ready, eeprom_write_byte */

static uint8_t pending[PA_CFG_SIZE];
static uint8_t next = PA_CFG_SIZE; /* index of the next byte to write; SIZE = idle */

void pa_ee_read(uint8_t img[PA_CFG_SIZE]) {
  eeprom_read_block(img, (const void*)PA_EEPROM_CFG_ADDR, PA_CFG_SIZE);
}

void pa_ee_start(const uint8_t img[PA_CFG_SIZE]) {
  uint8_t i;
  for (i = 0; i < PA_CFG_SIZE; ++i) pending[i] = img[i];
  next = 0;
}

uint8_t pa_ee_pump(void) {
  uint8_t* addr;
  if (next >= PA_CFG_SIZE) return 0;
  if (!eeprom_is_ready()) return 1;
  addr = (uint8_t*)(PA_EEPROM_CFG_ADDR + next);
  if (eeprom_read_byte(addr) != pending[next]) eeprom_write_byte(addr, pending[next]);
  ++next;
  return 1;
}
