// SPI.cpp - the SPI master on the board's bus model (contract in SPI.h).
#include "SPI.h"

#include "library_state.h"
#include "rtod_core.h"

using namespace rtod;

SPIClass SPI RTOD_CORE_OBJECT;

namespace {
constexpr uint64_t kCallNs = 1000;   // rig choice: the transfer call around the byte
uint32_t clock_hz = F_CPU / 4;
uint8_t bit_order = MSBFIRST;
int begun = 0;
}  // namespace

void SPIClass::begin() {
  if (begun++ == 0) {
    if (g.pins[SS].mode != RM_OUTPUT) digitalWrite(SS, HIGH);
    pinMode(SS, OUTPUT);
    pinMode(SCK, OUTPUT);
    pinMode(MOSI, OUTPUT);
  }
}

void SPIClass::end() {
  if (begun > 0) begun--;
}

void SPIClass::beginTransaction(SPISettings s) {
  uint32_t c = F_CPU / 2;
  while (c > s.clock_ && c > F_CPU / 128) c /= 2;
  clock_hz = c;
  bit_order = s.bit_order_;
  charge_ns(kCallNs);
}

void SPIClass::endTransaction() { charge_ns(kCallNs); }

uint8_t SPIClass::transfer(uint8_t data) {
  mutate();
  SpiBus& b = lib.spi;
  uint8_t in = data;
  if (!b.miso.empty()) {
    in = b.miso.front();
    b.miso.pop_front();
  }
  b.mosi_log.push_back(data);
  b.bytes++;
  charge_ns(kCallNs + 8ull * 1'000'000'000ull / clock_hz);
  return in;
}

uint16_t SPIClass::transfer16(uint16_t data) {
  uint8_t first = bit_order == LSBFIRST ? (uint8_t)data : (uint8_t)(data >> 8);
  uint8_t second = bit_order == LSBFIRST ? (uint8_t)(data >> 8) : (uint8_t)data;
  uint8_t a = transfer(first), b = transfer(second);
  return bit_order == LSBFIRST ? (uint16_t)(a | (b << 8)) : (uint16_t)((a << 8) | b);
}

void SPIClass::transfer(void* buf, size_t count) {
  uint8_t* p = (uint8_t*)buf;
  for (size_t i = 0; i < count; i++) p[i] = transfer(p[i]);
}

void SPIClass::setBitOrder(uint8_t order) { bit_order = order; }

void SPIClass::setDataMode(uint8_t) {}

void SPIClass::setClockDivider(uint8_t div) {
  static const uint8_t kDivisor[8] = {4, 16, 64, 128, 2, 8, 32, 32};
  clock_hz = F_CPU / kDivisor[div & 7];
}
