// SoftwareSerial.h - the AVR SoftwareSerial library's API, the rig's own (the
// AVR library is pin-change-interrupt and cycle-counted delay code). ROMEO
// only. Contract (emu/core/libraries/SoftwareSerial/README.md):
//
// TX is bit-timed on the TX pin: write() drives the start bit, 8 data bits
// (LSB first) and the stop bit as level changes (pin events of kind 0), one
// bit time (1e9/baud ns) each, with interrupts off for the frame as the AVR
// library does (cli), so the call blocks ~10 bit times.
// RX decodes the edges applied to the RX pin (Board.drive_pin; the helpers
// in rtod_emu.soft_uart turn bytes into edges and TX pin events back into
// bytes, for the rig's UART channel part): a start edge while idle starts a
// frame; each data bit is the pin's level at the middle of its bit cell; the
// byte enters the 64-byte ring at the middle of the stop bit (as the AVR ISR
// stores it without checking the stop bit). Only the listening object
// receives (listen(); begin() listens). A full ring drops the byte and sets
// overflow(). inverse_logic inverts both lines (idle LOW).
#ifndef SoftwareSerial_h
#define SoftwareSerial_h

#include <Arduino.h>
#include <inttypes.h>

#include "Stream.h"

#if !defined(RTOD_BOARD_ROMEO)
#error "SoftwareSerial.h: the rig models the AVR SoftwareSerial library (ROMEO) only"
#endif

#ifndef _SS_MAX_RX_BUFF
#define _SS_MAX_RX_BUFF 64   // RX buffer size
#endif

class SoftwareSerial : public Stream {
 public:
  SoftwareSerial(uint8_t receivePin, uint8_t transmitPin, bool inverse_logic = false);
  ~SoftwareSerial();
  void begin(long speed);
  bool listen();
  void end();
  bool isListening() { return this == active_; }
  bool stopListening();
  bool overflow() {
    bool r = overflow_;
    overflow_ = false;
    return r;
  }
  int peek();

  virtual size_t write(uint8_t byte);
  virtual int read();
  virtual int available();
  virtual void flush();
  operator bool() { return true; }

  using Print::write;

  // the rig's decoder (SoftwareSerial.cpp): an edge of the listening RX pin,
  // the frame's end timer
  static void on_edge(int pin, int level);
  static void on_frame_end(int pin, int gen);

 private:
  void sample_until(uint64_t t, int level);

  uint8_t rx_pin_, tx_pin_;
  bool inverse_;
  uint64_t bit_ns_ = 0;
  uint8_t buf_[_SS_MAX_RX_BUFF];
  volatile uint8_t head_ = 0, tail_ = 0;
  bool overflow_ = false;
  // frame being received
  bool receiving_ = false;
  uint64_t start_t_ = 0;
  uint8_t sampled_ = 0;   // bit samples taken (8 data bits, then the stop bit)
  uint8_t byte_ = 0;
  int line_ = 1;          // the RX line's logical level since the last edge
  int gen_ = 0;           // frames started: a stale end timer is ignored

  static SoftwareSerial* active_;
};

#endif
