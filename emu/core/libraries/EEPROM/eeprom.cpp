// eeprom.cpp - avr-libc's eeprom_* (avr/eeprom.h) on the board's EEPROM model
// (library_state.h): what the AVR core's own EEPROM library calls.
//
// Timing as on the ATmega328P: a write starts at once and programs for
// 3.3 ms; any access waits for a write in progress first (in virtual time,
// ISRs run meanwhile, as avr-libc polls EEPE with interrupts on). The
// address wraps at 1 KiB, as the 10-bit EEAR does.
#include <avr/eeprom.h>
#include <string.h>

#include "library_state.h"
#include "rtod_core.h"

using namespace rtod;

static size_t cell(const volatile void* p) { return (size_t)(uintptr_t)p % EepromModel::kSize; }

static void wait_ready() {
  EepromModel& e = lib.eeprom;
  if (g.now < e.busy_until) wait_until(e.busy_until, [] { return false; });
}

static uint8_t read_cell(size_t i) {
  wait_ready();
  charge_ns(EepromModel::kAccessNs);
  return lib.eeprom.mem[i];
}

static void write_cell(size_t i, uint8_t v) {
  wait_ready();
  mutate();
  EepromModel& e = lib.eeprom;
  e.mem[i] = v;
  e.writes++;
  e.busy_until = g.now + EepromModel::kWriteNs;
  charge_ns(EepromModel::kAccessNs);
}

static void read_block(void* dst, const void* src, size_t n) {
  uint8_t* d = (uint8_t*)dst;
  size_t a = cell(src);
  for (size_t k = 0; k < n; k++) d[k] = read_cell((a + k) % EepromModel::kSize);
}

static void write_block(const void* src, void* dst, size_t n, bool update) {
  const uint8_t* s = (const uint8_t*)src;
  size_t a = cell(dst);
  for (size_t k = 0; k < n; k++) {
    size_t i = (a + k) % EepromModel::kSize;
    if (!update || read_cell(i) != s[k]) write_cell(i, s[k]);
  }
}

extern "C" {

uint8_t eeprom_read_byte(const uint8_t* p) { return read_cell(cell(p)); }
uint16_t eeprom_read_word(const uint16_t* p) { uint16_t v; read_block(&v, p, sizeof v); return v; }
uint32_t eeprom_read_dword(const uint32_t* p) { uint32_t v; read_block(&v, p, sizeof v); return v; }
float eeprom_read_float(const float* p) { float v; read_block(&v, p, sizeof v); return v; }
void eeprom_read_block(void* dst, const void* src, size_t n) { read_block(dst, src, n); }
void eeprom_write_byte(uint8_t* p, uint8_t value) { write_cell(cell(p), value); }
void eeprom_write_word(uint16_t* p, uint16_t value) { write_block(&value, p, sizeof value, false); }
void eeprom_write_dword(uint32_t* p, uint32_t value) { write_block(&value, p, sizeof value, false); }
void eeprom_write_float(float* p, float value) { write_block(&value, p, sizeof value, false); }
void eeprom_write_block(const void* src, void* dst, size_t n) { write_block(src, dst, n, false); }
void eeprom_update_byte(uint8_t* p, uint8_t value) { write_block(&value, p, 1, true); }
void eeprom_update_word(uint16_t* p, uint16_t value) { write_block(&value, p, sizeof value, true); }
void eeprom_update_dword(uint32_t* p, uint32_t value) { write_block(&value, p, sizeof value, true); }
void eeprom_update_float(float* p, float value) { write_block(&value, p, sizeof value, true); }
void eeprom_update_block(const void* src, void* dst, size_t n) { write_block(src, dst, n, true); }
int eeprom_is_ready(void) {
  charge_ns(EepromModel::kAccessNs);
  return g.now >= lib.eeprom.busy_until;
}

}  // extern "C"
