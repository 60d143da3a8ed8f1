// avr/eeprom.h - avr-libc's EEPROM access, on the board's EEPROM model
// (library_state.h; emu/core/libraries/README.md). ROMEO only. The AVR
// core's own EEPROM library (EEPROM.h from arduino-core-avr) calls these.
#ifndef RTOD_AVR_EEPROM_H
#define RTOD_AVR_EEPROM_H
#include <stddef.h>
#include <stdint.h>

#if !defined(RTOD_BOARD_ROMEO)
#error "avr/eeprom.h: the HUZZAH32 (ESP32) has no AVR EEPROM (arduino-esp32's EEPROM is not modelled)"
#endif

#define EEMEM

#ifdef __cplusplus
extern "C" {
#endif
uint8_t eeprom_read_byte(const uint8_t* p);
uint16_t eeprom_read_word(const uint16_t* p);
uint32_t eeprom_read_dword(const uint32_t* p);
float eeprom_read_float(const float* p);
void eeprom_read_block(void* dst, const void* src, size_t n);
void eeprom_write_byte(uint8_t* p, uint8_t value);
void eeprom_write_word(uint16_t* p, uint16_t value);
void eeprom_write_dword(uint32_t* p, uint32_t value);
void eeprom_write_float(float* p, float value);
void eeprom_write_block(const void* src, void* dst, size_t n);
void eeprom_update_byte(uint8_t* p, uint8_t value);
void eeprom_update_word(uint16_t* p, uint16_t value);
void eeprom_update_dword(uint32_t* p, uint32_t value);
void eeprom_update_float(float* p, float value);
void eeprom_update_block(const void* src, void* dst, size_t n);
int eeprom_is_ready(void);
#ifdef __cplusplus
}
#endif
#define eeprom_busy_wait() \
  do {                     \
  } while (!eeprom_is_ready())
#endif
