// pins_arduino.h - the board's pin maps as the AVR core's variant (standard,
// the Uno's) gives them: which port and bit a pin is on, its port
// registers, its pin-change interrupt. Through these pointers a register is
// a byte of the unmodelled register file (avr/io.h): code that drives pins
// through portOutputRegister() compiles and runs, but does not reach the
// pins (the names DDRx/PORTx/PINx do). HUZZAH32: its pins are in Arduino.h.
#pragma once
#include "Arduino.h"
#if defined(RTOD_BOARD_ROMEO)
#include <avr/io.h>
#define PA 1
#define PB 2
#define PC 3
#define PD 4
#define digitalPinToPort(P) ((P) < 8 ? PD : (P) < 14 ? PB : (P) < 20 ? PC : NOT_A_PIN)
#define digitalPinToBitMask(P) ((uint8_t)(1u << ((P) < 8 ? (P) : (P) < 14 ? (P) - 8 : (P) - 14)))
#define rtod_port_reg(port, pin_addr) \
  ((volatile uint8_t*)&rtod_avr_io[(port) == PB ? (pin_addr) : (port) == PC ? (pin_addr) + 3 : (pin_addr) + 6])
#define portInputRegister(port) rtod_port_reg(port, 0x23)
#define portModeRegister(port) rtod_port_reg(port, 0x24)
#define portOutputRegister(port) rtod_port_reg(port, 0x25)
#define digitalPinToTimer(P) NOT_ON_TIMER
#define analogPinToChannel(P) (P)
#define analogInputToDigitalPin(p) (((p) < 6) ? (p) + 14 : -1)
#define digitalPinToPCICR(p) (((p) >= 0 && (p) <= 21) ? (&PCICR) : ((volatile uint8_t*)0))
#define digitalPinToPCICRbit(p) (((p) <= 7) ? 2 : (((p) <= 13) ? 0 : 1))
#define digitalPinToPCMSK(p) (((p) <= 7) ? (&PCMSK2) : (((p) <= 13) ? (&PCMSK0) : (((p) <= 21) ? (&PCMSK1) : ((volatile uint8_t*)0))))
#define digitalPinToPCMSKbit(p) (((p) <= 7) ? (p) : (((p) <= 13) ? ((p) - 8) : ((p) - 14)))
#ifndef cbi
#define cbi(sfr, bit) ((sfr) &= ~_BV(bit))
#endif
#ifndef sbi
#define sbi(sfr, bit) ((sfr) |= _BV(bit))
#endif
#endif
