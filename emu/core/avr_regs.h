// avr_regs.h - the modelled ATmega328P registers as code on the chip sees
// them (ROMEO, avr/io.h): each name is a proxy that reads and writes through
// the board (avr_regs.cpp). `PORTB |= _BV(PB5)` is a read, an OR and a
// write, as the chip's IN/OR/OUT (an SBI where the compiler could: the same
// effect, no interrupt can come between on the rig either).
#pragma once
#include <stdint.h>

namespace rtod_avr {

enum RegId : uint8_t {
  R_PINB, R_DDRB, R_PORTB, R_PINC, R_DDRC, R_PORTC, R_PIND, R_DDRD, R_PORTD,
  R_EIMSK, R_EICRA, R_EIFR, R_SREG,
  R_TCCR1A, R_TCCR1B, R_TIMSK1, R_TIFR1, R_TCNT1, R_ICR1, R_OCR1A, R_OCR1B,
};

uint16_t reg_read(RegId r);
void reg_write(RegId r, uint16_t v);

template <class T>
struct Reg {
  RegId id;
  operator T() const { return (T)reg_read(id); }
  const Reg& operator=(T v) const { reg_write(id, v); return *this; }
  const Reg& operator=(const Reg& o) const { reg_write(id, (T)o); return *this; }
  const Reg& operator|=(T v) const { reg_write(id, (T)(reg_read(id) | v)); return *this; }
  const Reg& operator&=(T v) const { reg_write(id, (T)(reg_read(id) & v)); return *this; }
  const Reg& operator^=(T v) const { reg_write(id, (T)(reg_read(id) ^ v)); return *this; }
  const Reg& operator+=(T v) const { reg_write(id, (T)(reg_read(id) + v)); return *this; }
  const Reg& operator-=(T v) const { reg_write(id, (T)(reg_read(id) - v)); return *this; }
  const Reg& operator<<=(int v) const { reg_write(id, (T)(reg_read(id) << v)); return *this; }
  const Reg& operator>>=(int v) const { reg_write(id, (T)(reg_read(id) >> v)); return *this; }
  T operator++(int) const { T v = (T)reg_read(id); reg_write(id, (T)(v + 1)); return v; }
  T operator--(int) const { T v = (T)reg_read(id); reg_write(id, (T)(v - 1)); return v; }
  const Reg& operator++() const { return *this += 1; }
  const Reg& operator--() const { return *this -= 1; }
};
typedef Reg<uint8_t> Reg8;
typedef Reg<uint16_t> Reg16;

}  // namespace rtod_avr
