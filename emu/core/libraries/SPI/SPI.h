// SPI.h - the AVR SPI library's API (SPIClass, SPISettings, the AVR's
// SPI_CLOCK_DIV*/SPI_MODE* values), the rig's own: the AVR library is
// register code. ROMEO only.
//
// The bus model (library_state.h): each transferred byte is logged (MOSI,
// Board.spi_take_mosi) and answered with the next byte queued from Python
// (Board.spi_queue_miso), or with itself when none is queued (MISO wired to
// MOSI: a loopback). A byte takes 8 clocks at the bus clock (default
// F_CPU/4 = 4 MHz; beginTransaction picks the fastest AVR divider not above
// the requested clock, as the AVR library) plus 1 us per call (rig choice).
// begin() sets SS, SCK and MOSI as outputs (SS driven HIGH first if it was
// an input), as the AVR library does.
#ifndef _SPI_H_INCLUDED
#define _SPI_H_INCLUDED

#include <Arduino.h>

#if !defined(RTOD_BOARD_ROMEO)
#error "SPI.h: the rig models the AVR SPI library (ROMEO) only"
#endif

#define SPI_HAS_TRANSACTION 1
#define SPI_HAS_NOTUSINGINTERRUPT 1
#define SPI_ATOMIC_VERSION 1

#define SPI_CLOCK_DIV4 0x00
#define SPI_CLOCK_DIV16 0x01
#define SPI_CLOCK_DIV64 0x02
#define SPI_CLOCK_DIV128 0x03
#define SPI_CLOCK_DIV2 0x04
#define SPI_CLOCK_DIV8 0x05
#define SPI_CLOCK_DIV32 0x06

#define SPI_MODE0 0x00
#define SPI_MODE1 0x04
#define SPI_MODE2 0x08
#define SPI_MODE3 0x0C

class SPISettings {
 public:
  SPISettings() : clock_(4000000), bit_order_(MSBFIRST), data_mode_(SPI_MODE0) {}
  SPISettings(uint32_t clock, uint8_t bitOrder, uint8_t dataMode)
      : clock_(clock), bit_order_(bitOrder), data_mode_(dataMode) {}

 private:
  uint32_t clock_;
  uint8_t bit_order_, data_mode_;
  friend class SPIClass;
};

class SPIClass {
 public:
  static void begin();
  static void end();
  static void beginTransaction(SPISettings settings);
  static void endTransaction();
  static uint8_t transfer(uint8_t data);
  static uint16_t transfer16(uint16_t data);
  static void transfer(void* buf, size_t count);
  static void setBitOrder(uint8_t bitOrder);
  static void setDataMode(uint8_t dataMode);
  static void setClockDivider(uint8_t clockDiv);
  static void usingInterrupt(uint8_t interruptNumber) { (void)interruptNumber; }
  static void notUsingInterrupt(uint8_t interruptNumber) { (void)interruptNumber; }
  static void attachInterrupt() {}
  static void detachInterrupt() {}
};

extern SPIClass SPI;

#endif
