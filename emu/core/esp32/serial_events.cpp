// serial_events.cpp - HardwareSerial's arduino-esp32 extras: setPins and
// the receive callbacks. arduino-esp32 calls onReceive's function from its
// UART event task when the RX FIFO reaches its threshold (setRxFIFOFull) or
// the line has been idle for the RX timeout after a byte (setRxTimeout, 2
// symbols of 10 bits at the baud rate); with onlyOnTimeout only the latter.
// The threshold, unless the sketch set one: begin picks 1 byte at 57 600
// baud and below ("to emulate byte-by-byte reading", arduino-esp32 2.0.x
// and 3.x HardwareSerial::begin), 120 above or with a timeout-only
// callback; onReceive(f, true) on a begun port sets 120. Here each port with a callback has such a task
// (tasks.cpp) that waits in virtual time for the bytes the rig sends and the
// gap after them, so the callback runs at the instant it would on the chip.
// onReceiveError: the rig's line has no framing errors or breaks; a byte
// lost to a full RX buffer reports UART_BUFFER_FULL_ERROR.
#include "rtod_core.h"

#if defined(RTOD_BOARD_HUZZAH32)

#include "Arduino.h"
#include "freertos/task.h"

namespace rtod {
namespace {
struct PortEvents {
  int8_t rx_pin = -1, tx_pin = -1;
  std::function<void(void)> on_rx;
  std::function<void(hardwareSerial_error_t)> on_err;
  bool only_timeout = false;
  uint8_t timeout_symbols = 2;
  uint8_t fifo_full = 0;          // 0: not set yet (begin picks it)
  bool task_made = false;
  uint64_t seen_bytes = 0, seen_overflows = 0;
};
// core state changed only after a mutate() (RTOD_CORE_STATE: not compared by
// the fast-forward): the setters, begin() after uart_begin's, the event task
// (with a task the board is not fast-forwarded)
PortEvents ports[kNumUarts] RTOD_CORE_STATE;

// default pins of the ESP32's UARTs (arduino-esp32 HardwareSerial.h)
const int8_t kRx[3] = {3, 9, 16}, kTx[3] = {1, 10, 17};

void uart_event_task(void* arg) {
  int port = (int)(intptr_t)arg;
  PortEvents& p = ports[port];
  Uart& u = g.uarts[port];
  for (;;) {
    wait_until(kNever, [&] { return u.rx_bytes != p.seen_bytes || u.rx_overflows != p.seen_overflows; });
    if (u.rx_overflows != p.seen_overflows) {
      p.seen_overflows = u.rx_overflows;
      if (p.on_err) p.on_err(UART_BUFFER_FULL_ERROR);
    }
    // bytes are arriving: wait for the FIFO threshold or the idle gap
    for (;;) {
      p.seen_bytes = u.rx_bytes;
      uint64_t sym = u.byte_ns ? u.byte_ns : 1;
      uint64_t gap = (uint64_t)p.timeout_symbols * sym;
      uint64_t since = p.seen_bytes;
      size_t full = p.fifo_full ? p.fifo_full : 120;
      bool more = wait_until(g.now + gap, [&] {
        return u.rx_bytes != since || (!p.only_timeout && u.rx.size() >= full);
      });
      if (!more) break;                                     // idle: the timeout
      if (!p.only_timeout && u.rx.size() >= full) break;    // the FIFO threshold
    }
    p.seen_bytes = u.rx_bytes;
    if (p.on_rx && !u.rx.empty()) p.on_rx();
  }
}

void ensure_task(int port) {
  PortEvents& p = ports[port];
  if (p.task_made) return;
  p.task_made = true;
  p.seen_bytes = g.uarts[port].rx_bytes;
  p.seen_overflows = g.uarts[port].rx_overflows;
  xTaskCreatePinnedToCore(uart_event_task, "uart_event_task", 2048, (void*)(intptr_t)port, 20, nullptr, 1);
}

bool valid_gpio(int8_t pin, bool output) {
  if (pin < 0) return true;   // -1: keep
  if (pin > 39) return false;
  return !output || pin < 34;   // GPIO34..39 are input only
}
}  // namespace
}  // namespace rtod

using namespace rtod;

namespace rtod {
// HardwareSerial::begin: the FIFO threshold's default, as arduino-esp32 sets it
void serial_events_begun(int port, uint32_t baud) {
  PortEvents& p = ports[port];
  if (!p.fifo_full) p.fifo_full = (baud > 57600 || (p.on_rx && p.only_timeout)) ? 120 : 1;
}
}  // namespace rtod

bool HardwareSerial::setPins(int8_t rxPin, int8_t txPin, int8_t ctsPin, int8_t rtsPin) {
  charge(C_attach_interrupt);
  if (!valid_gpio(rxPin, false) || !valid_gpio(txPin, true) || !valid_gpio(ctsPin, false) ||
      !valid_gpio(rtsPin, true))
    return false;
  mutate();
  PortEvents& p = ports[port_];
  if (rxPin >= 0) p.rx_pin = rxPin;
  if (txPin >= 0) p.tx_pin = txPin;
  return true;
}
int8_t HardwareSerial::rxPin() const { return ports[port_].rx_pin >= 0 ? ports[port_].rx_pin : kRx[port_]; }
int8_t HardwareSerial::txPin() const { return ports[port_].tx_pin >= 0 ? ports[port_].tx_pin : kTx[port_]; }
// the rig's line has no RTS/CTS or RS485 driver: accepted, nothing changes
bool HardwareSerial::setHwFlowCtrlMode(uint8_t mode, uint8_t) { return mode <= UART_HW_FLOWCTRL_CTS_RTS; }
bool HardwareSerial::setMode(uint8_t mode) { return mode <= UART_MODE_IRDA; }
bool HardwareSerial::setClockSource(int src) { return src >= UART_CLK_SRC_DEFAULT && src <= UART_CLK_SRC_REF_TICK; }

void HardwareSerial::onReceive(std::function<void(void)> function, bool onlyOnTimeout) {
  charge(C_attach_interrupt);
  mutate();
  PortEvents& p = ports[port_];
  p.on_rx = function;
  p.only_timeout = onlyOnTimeout;
  // timeout only: arduino-esp32 raises a begun port's threshold to 120
  if (function && onlyOnTimeout && g.uarts[port_].baud) p.fifo_full = 120;
  if (function) ensure_task(port_);
}
void HardwareSerial::onReceiveError(std::function<void(hardwareSerial_error_t)> function) {
  charge(C_attach_interrupt);
  mutate();
  ports[port_].on_err = function;
  if (function) ensure_task(port_);
}
bool HardwareSerial::setRxTimeout(uint8_t symbols) {
  if (symbols > 92) return false;   // the ESP32's limit (UART_RX_TOUT_THRHD)
  mutate();
  ports[port_].timeout_symbols = symbols ? symbols : 1;
  return true;
}
bool HardwareSerial::setRxFIFOFull(uint8_t n) {
  mutate();
  ports[port_].fifo_full = n == 0 ? 1 : (n > 127 ? 127 : n);
  return true;
}

#endif
