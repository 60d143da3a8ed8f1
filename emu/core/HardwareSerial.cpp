// HardwareSerial.cpp - UART front end; the line model is in core.cpp.
#include "HardwareSerial.h"

#include "Arduino.h"
#include "rtod_core.h"

using namespace rtod;

// bits on the line per frame for a config value
static uint32_t frame_bits(uint32_t config) {
#if defined(RTOD_BOARD_ROMEO)
  uint32_t data = ((config >> 1) & 3) + 5;
  uint32_t parity = (config & 0x30) ? 1 : 0;
  uint32_t stop = (config & 0x08) ? 2 : 1;
#else
  uint32_t data = ((config >> 2) & 3) + 5;
  uint32_t parity = (config & 3) ? 1 : 0;
  uint32_t stop = (((config >> 4) & 3) == 3) ? 2 : 1;
#endif
  return 1 + data + parity + stop;
}

HardwareSerial::HardwareSerial(int uart_nr) : port_(uart_nr) {}

#if defined(RTOD_BOARD_ROMEO)
HardwareSerial Serial RTOD_CORE_OBJECT(0);

void HardwareSerial::begin(unsigned long baud, uint8_t config) {
  uart_begin(port_, (uint32_t)baud, frame_bits(config));
  charge(C_serial_begin);
}
void HardwareSerial::end() {
  uart_end(port_);
  charge(C_serial_misc);
}
size_t HardwareSerial::write(const uint8_t* buffer, size_t size) {
  // the AVR core writes byte by byte (Print::write)
  size_t n = 0;
  while (size--) n += write(*buffer++);
  return n;
}
#else
HardwareSerial Serial RTOD_CORE_OBJECT(0);
HardwareSerial Serial1 RTOD_CORE_OBJECT(1);
HardwareSerial Serial2 RTOD_CORE_OBJECT(2);

void HardwareSerial::begin(unsigned long baud, uint32_t config, int8_t, int8_t, bool, unsigned long,
                           uint8_t) {
  uart_begin(port_, (uint32_t)baud, frame_bits(config));
  serial_events_begun(port_, (uint32_t)baud);
  charge(C_serial_begin);
}
void HardwareSerial::end(bool) {
  uart_end(port_);
  charge(C_serial_misc);
}
void HardwareSerial::updateBaudRate(unsigned long baud) {
  Uart& u = g.uarts[port_];
  if (u.baud) uart_begin(port_, (uint32_t)baud, u.bits);
  charge(C_serial_misc);
}
uint32_t HardwareSerial::baudRate() {
  charge(C_serial_misc);
  return g.uarts[port_].baud;
}
size_t HardwareSerial::setRxBufferSize(size_t n) {
  charge(C_serial_misc);
  return uart_set_rx_size(port_, n);
}
size_t HardwareSerial::setTxBufferSize(size_t n) {
  charge(C_serial_misc);
  return uart_set_tx_size(port_, n);
}
size_t HardwareSerial::read(uint8_t* buffer, size_t size) {
  size_t n = 0;
  while (n < size) {
    int c = uart_read(port_);
    if (c < 0) break;
    buffer[n++] = (uint8_t)c;
  }
  charge(C_serial_read);
  return n;
}
size_t HardwareSerial::write(const uint8_t* buffer, size_t size) {
  size_t n = 0;
  while (size--) n += write(*buffer++);
  return n;
}
#endif

int HardwareSerial::available(void) {
  int n = uart_available(port_);
  charge(C_serial_available);
  return n;
}
int HardwareSerial::peek(void) {
  int c = uart_peek(port_);
  charge(C_serial_read);
  return c;
}
int HardwareSerial::read(void) {
  int c = uart_read(port_);
  charge(C_serial_read);
  return c;
}
int HardwareSerial::availableForWrite(void) {
  int n = uart_available_for_write(port_);
  charge(C_serial_misc);
  return n;
}
void HardwareSerial::flush(void) {
  charge(C_serial_misc);
  uart_flush(port_);
}
size_t HardwareSerial::write(uint8_t c) {
  size_t n = uart_write(port_, c);
  charge(C_serial_write);
  return n;
}
HardwareSerial::operator bool() const {
  charge(C_serial_misc);
  return true;
}
