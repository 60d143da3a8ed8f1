// twi.cpp - the AVR core's TWI driver interface (utility/twi.h of the
// installed Wire library) on the board's I2C bus model (library_state.h):
// the AVR core's own Wire.cpp (TwoWire) runs unchanged on top of it.
//
// Master mode: a transaction costs its bits at the bus clock (start,
// address byte and each data byte 9 bit-times with the ACK, stop 1; the
// CPU waits for it, ISRs run meanwhile), then the device acts: a write sets
// its register pointer from the first byte and stores the rest, a read
// returns registers from the pointer (library_state.h). No device at the
// address: NACK (twi_writeTo 2, twi_readFrom 0 bytes), counted. Slave mode
// (Wire.begin(address), onReceive/onRequest) has no master on the modelled
// bus: it sees no traffic.
#include <stdint.h>

#include "library_state.h"
#include "rtod_core.h"

using namespace rtod;

static constexpr uint8_t kBufferLength = 32;   // TWI_BUFFER_LENGTH

static void bus_time(unsigned bytes) {
  uint64_t bits = 9ull * (1 + bytes) + 2;   // start + address/data bytes with ACK + stop
  charge_ns(bits * 1'000'000'000ull / (lib.i2c.clock_hz ? lib.i2c.clock_hz : 1));
}

// One master transaction on the bus: its time (the address byte only when
// nobody ACKs it), counted; the addressed device, or null (a NACK, counted).
static I2cDevice* transaction(uint8_t address, unsigned bytes) {
  mutate();
  lib.i2c.transactions++;
  I2cDevice* d = lib.i2c.find(address);
  bus_time(d ? bytes : 0);
  if (!d) lib.i2c.nacks++;
  return d;
}

extern "C" {

void twi_init(void) {}
void twi_disable(void) {}
void twi_setAddress(uint8_t) {}

void twi_setFrequency(uint32_t frequency) {
  if (frequency != lib.i2c.clock_hz) {
    mutate();
    lib.i2c.clock_hz = frequency;
  }
}

uint8_t twi_readFrom(uint8_t address, uint8_t* data, uint8_t length, uint8_t sendStop) {
  (void)sendStop;
  if (length > kBufferLength) return 0;
  I2cDevice* d = transaction(address, length);
  if (!d) return 0;
  for (uint8_t i = 0; i < length; i++) {
    data[i] = d->regs[d->ptr];
    d->ptr = (d->ptr + 1) % d->regs.size();
  }
  d->reads++;
  return length;
}

uint8_t twi_writeTo(uint8_t address, uint8_t* data, uint8_t length, uint8_t wait, uint8_t sendStop) {
  (void)wait;
  (void)sendStop;
  if (length > kBufferLength) return 1;
  I2cDevice* d = transaction(address, length);
  if (!d) return 2;
  if (length > 0) {
    d->ptr = data[0] % d->regs.size();
    for (uint8_t i = 1; i < length; i++) {
      d->regs[d->ptr] = data[i];
      d->ptr = (d->ptr + 1) % d->regs.size();
    }
  }
  d->writes++;
  return 0;
}

uint8_t twi_transmit(const uint8_t*, uint8_t) { return 2; }   // not a slave transmitter now
void twi_attachSlaveRxEvent(void (*)(uint8_t*, int)) {}
void twi_attachSlaveTxEvent(void (*)(void)) {}
void twi_reply(uint8_t) {}
void twi_stop(void) {}
void twi_releaseBus(void) {}
void twi_setTimeoutInMicros(uint32_t, bool) {}
void twi_handleTimeout(bool) {}
bool twi_manageTimeoutFlag(bool) { return false; }

}  // extern "C"
