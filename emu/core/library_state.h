// library_state.h - board-side models behind the Arduino libraries
// (emu/core/libraries/README.md): EEPROM cells, the I2C bus with its
// register-map devices, the SPI bus, the tone timer.
//
// Core state, not sketch memory: the fast-forward does not compare it
// (core.cpp fiber_exclusions), so every change the firmware makes goes
// through mutate() and every change made from Python bumps g.ff.epoch.
// Always linked (the Python API reaches it for every image); the libraries'
// code that uses it is linked only into images whose sketch calls it.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include <deque>
#include <vector>

namespace rtod {

// ATmega328P: 1 KiB EEPROM, erased cells read 0xFF; a write takes 3.3 ms
// (datasheet, "EEPROM programming time", Table 8-1) during which the next
// access waits (avr-libc's eeprom_* poll EEPE first).
struct EepromModel {
  static constexpr size_t kSize = 1024;
  static constexpr uint64_t kWriteNs = 3'300'000;
  static constexpr uint64_t kAccessNs = 1'000;   // rig choice: a call of ~16 cycles
  uint8_t mem[kSize];
  uint64_t busy_until = 0;
  uint64_t reads = 0, writes = 0;
  EepromModel();
};

// A generic register-map I2C device: a master write sets the register
// pointer from its first byte and stores the rest from there on; a read
// returns registers from the pointer; both advance it, wrapping at the
// map's end (the usual auto-increment of sensors and IMUs).
struct I2cDevice {
  uint8_t addr = 0;
  std::vector<uint8_t> regs;
  size_t ptr = 0;
  uint64_t reads = 0, writes = 0;
};

struct I2cBus {
  std::vector<I2cDevice> devices;
  uint32_t clock_hz = 100000;   // TWI_FREQ
  uint64_t transactions = 0, nacks = 0;
  I2cDevice* find(uint8_t addr) {
    for (auto& d : devices)
      if (d.addr == addr) return &d;
    return nullptr;
  }
};

// SPI master: MOSI bytes are logged; MISO is the next byte queued from
// Python, or the MOSI byte itself when none is (MISO wired to MOSI).
struct SpiBus {
  std::deque<uint8_t> miso;
  std::vector<uint8_t> mosi_log;
  uint64_t bytes = 0;
};

struct ToneState {
  int pin = -1;
  uint32_t gen = 0;      // tone() / noTone() calls: a scheduled end of an older tone is ignored
};

struct LibState {
  EepromModel eeprom;
  I2cBus i2c;
  SpiBus spi;
  ToneState tone;
  // an edge applied to an input pin (core.cpp apply_edge): the listening
  // SoftwareSerial's decoder, null when none listens
  void (*edge_hook)(int pin, int level) = nullptr;
};

extern LibState lib;

// Pin-event kinds of the libraries (besides K_LEVEL/K_PWM/K_MODE)
enum LibEventKind { K_TONE = 3, K_SERVO = 4 };

// Run fn(a, b) on the firmware fiber when the board's clock reaches t (a
// timer of the board: the end of a tone), like an input event.
void schedule_call(uint64_t t, void (*fn)(int, int), int a, int b);

}  // namespace rtod
