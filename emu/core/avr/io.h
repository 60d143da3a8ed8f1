// avr/io.h - native stand-in: the ATmega328P's memory sizes only (the AVR
// EEPROM library needs E2END). No registers: code that touches them does
// not compile natively, as the rig models the hardware behind the API.
#ifndef RTOD_AVR_IO_H
#define RTOD_AVR_IO_H
#if defined(RTOD_BOARD_ROMEO)
#define E2END 0x3FF
#define E2PAGESIZE 4
#define RAMSTART 0x100
#define RAMEND 0x8FF
#define FLASHEND 0x7FFF
#endif
#include "interrupt.h"
#endif
