// HardwareSerial.h - UARTs of the native core.
//
// ROMEO (AVR core): `Serial` = port 0; 64-byte RX ring (holds 63, as the AVR
// ring buffer does) and 64-byte TX ring.
// HUZZAH32 (arduino-esp32): `Serial` = port 0 (USB console), `Serial1` = 1,
// `Serial2` = 2; 256-byte RX buffer, 128-byte TX (the hardware FIFO).
// Each byte takes (start + data + parity + stop) bit-times at the baud on
// the line; write() blocks in virtual time while the TX buffer is full.
#ifndef HardwareSerial_h
#define HardwareSerial_h

#include <stddef.h>
#include <stdint.h>

#include "PrintCost.h"

#if defined(RTOD_BOARD_ROMEO)
// AVR UCSRnC layouts
#define SERIAL_5N1 0x00
#define SERIAL_6N1 0x02
#define SERIAL_7N1 0x04
#define SERIAL_8N1 0x06
#define SERIAL_5N2 0x08
#define SERIAL_6N2 0x0A
#define SERIAL_7N2 0x0C
#define SERIAL_8N2 0x0E
#define SERIAL_7E1 0x24
#define SERIAL_8E1 0x26
#define SERIAL_7E2 0x2C
#define SERIAL_8E2 0x2E
#define SERIAL_7O1 0x34
#define SERIAL_8O1 0x36
#define SERIAL_7O2 0x3C
#define SERIAL_8O2 0x3E
#define SERIAL_RX_BUFFER_SIZE 64
#define SERIAL_TX_BUFFER_SIZE 64
#else
// arduino-esp32 layouts
#define SERIAL_5N1 0x8000010
#define SERIAL_6N1 0x8000014
#define SERIAL_7N1 0x8000018
#define SERIAL_8N1 0x800001c
#define SERIAL_5N2 0x8000030
#define SERIAL_6N2 0x8000034
#define SERIAL_7N2 0x8000038
#define SERIAL_8N2 0x800003c
#define SERIAL_7E1 0x800001a
#define SERIAL_8E1 0x800001e
#define SERIAL_7E2 0x800003a
#define SERIAL_8E2 0x800003e
#define SERIAL_7O1 0x800001b
#define SERIAL_8O1 0x800001f
#define SERIAL_7O2 0x800003b
#define SERIAL_8O2 0x800003f
#endif

#if defined(RTOD_BOARD_HUZZAH32)
#include <functional>
typedef enum {
  UART_NO_ERROR,
  UART_BREAK_ERROR,
  UART_BUFFER_FULL_ERROR,
  UART_FIFO_OVF_ERROR,
  UART_FRAME_ERROR,
  UART_PARITY_ERROR
} hardwareSerial_error_t;
#define UART_HW_FLOWCTRL_DISABLE 0
#define UART_HW_FLOWCTRL_RTS 1
#define UART_HW_FLOWCTRL_CTS 2
#define UART_HW_FLOWCTRL_CTS_RTS 3
#define UART_MODE_UART 0
#define UART_MODE_RS485_HALF_DUPLEX 1
#define UART_MODE_IRDA 2
#define UART_CLK_SRC_DEFAULT 0
#define UART_CLK_SRC_APB 1
#define UART_CLK_SRC_RTC 2
#define UART_CLK_SRC_REF_TICK 3
#endif

class HardwareSerial : public rtod::PrintCost<Stream> {
 public:
  explicit HardwareSerial(int uart_nr);

#if defined(RTOD_BOARD_ROMEO)
  void begin(unsigned long baud) { begin(baud, SERIAL_8N1); }
  void begin(unsigned long baud, uint8_t config);
  void end();
#else
  void begin(unsigned long baud, uint32_t config = SERIAL_8N1, int8_t rxPin = -1, int8_t txPin = -1,
             bool invert = false, unsigned long timeout_ms = 20000UL, uint8_t rxfifo_full_thrhd = 112);
  void end(bool fullyTerminate = true);
  void updateBaudRate(unsigned long baud);
  uint32_t baudRate();
  size_t setRxBufferSize(size_t new_size);
  size_t setTxBufferSize(size_t new_size);
  size_t read(uint8_t* buffer, size_t size);
  size_t read(char* buffer, size_t size) { return read((uint8_t*)buffer, size); }
  void flush(bool txOnly) { (void)txOnly; flush(); }
  // esp32/serial_events.cpp: pins of the GPIO matrix (recorded: the rig's
  // UART is a line, not pins) and the receive callbacks of the UART event task
  bool setPins(int8_t rxPin, int8_t txPin, int8_t ctsPin = -1, int8_t rtsPin = -1);
  bool setHwFlowCtrlMode(uint8_t mode = 3, uint8_t threshold = 64);
  bool setMode(uint8_t mode);
  void onReceive(std::function<void(void)> function, bool onlyOnTimeout = false);
  void onReceiveError(std::function<void(hardwareSerial_error_t)> function);
  bool setRxTimeout(uint8_t symbols_timeout);
  bool setRxFIFOFull(uint8_t fifoBytes);
  int8_t rxPin() const;
  int8_t txPin() const;
  bool setClockSource(int clkSrc);   // UART_CLK_SRC_*: the rig's baud is exact whatever the source
#endif
  int available(void) override;
  int peek(void) override;
  int read(void) override;
  int availableForWrite(void) override;
  void flush(void) override;
  size_t write(uint8_t) override;
  size_t write(const uint8_t* buffer, size_t size) override;
  inline size_t write(unsigned long n) { return write((uint8_t)n); }
  inline size_t write(long n) { return write((uint8_t)n); }
  inline size_t write(unsigned int n) { return write((uint8_t)n); }
  inline size_t write(int n) { return write((uint8_t)n); }
  size_t write(const char* s) { return Print::write(s); }
  size_t write(const char* buffer, size_t size) { return write((const uint8_t*)buffer, size); }
  operator bool() const;

 private:
  int port_;
};

extern HardwareSerial Serial;
#if defined(RTOD_BOARD_HUZZAH32)
extern HardwareSerial Serial1;
extern HardwareSerial Serial2;
#endif

#endif
