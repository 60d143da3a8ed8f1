// The Romeo's end of the UART link to the bridge, as every Romeo sketch
// runs it (romeo_ble, romeo_multi): frames out without ever blocking (one
// that does not fit in the TX buffer is dropped and counted), the frames
// about the board itself (TLM_HELLO, TLM_IDENT, ROMEO_STATUS) and the
// status period, and the RX drain into the sketch's handleFrame().
//
// Included once, by the sketch: its state is that sketch's and its
// functions are static in the sketch's translation unit, as they were when
// each sketch had its own copy, so the AVR code (and the timing the
// conformance checks measure) is the same instruction for instruction.
#ifndef ROMEO_UART_H
#define ROMEO_UART_H

#include <Arduino.h>
#include <rtod_link.h>

#include "config.h"
#include "link_rx.h"

// what TLM_HELLO and TLM_IDENT say this image is
static const uint8_t ROMEO_BUILD = RTOD_TEST_BUILD ? rtod::BUILD_TEST : rtod::BUILD_PRODUCTION;

static LinkRx rx(UART_INTERBYTE_TIMEOUT_MS);
static uint8_t txSeq = 0;             // UART SEQ, advanced only when a frame is sent
static uint32_t txFrames = 0;
static uint32_t txDropped = 0;        // frames dropped: TX buffer full
static uint32_t lastStatusMs = 0;

// the sketch's: one frame from the bridge
static void handleFrame(const rtod::Message& m);
// the sketch's: what follows its TLM_HELLO (romeo_multi: TLM_SONARS)
static void afterHello();

static bool sendFrame(uint8_t type, const uint8_t* payload, uint8_t len) {
  uint8_t buf[rtod::FRAME_MAX];
  size_t n = rtod::encode_frame(type, txSeq, payload, len, buf, sizeof(buf));
  if (n == 0) return false;
  if (Serial.availableForWrite() < (int)n) {
    txDropped++;
    return false;
  }
  Serial.write(buf, n);
  txSeq++;
  txFrames++;
  return true;
}

// the boot (and reset) hello: the build and the protocol, then the sketch's own
static void sendHello() {
  uint8_t hello[rtod::LEN_TLM_HELLO];
  hello[0] = ROMEO_BUILD;
  hello[1] = rtod::PROTO_VERSION;
  sendFrame(rtod::MSG_TLM_HELLO, hello, rtod::LEN_TLM_HELLO);
  afterHello();
}

// who this board is (all builds, the answer to CMD_HELLO): the rig checks it before testing
static void sendIdent() {
  uint8_t p[rtod::LEN_TLM_IDENT];
  p[0] = ROMEO_BUILD;
  p[1] = rtod::PROTO_VERSION;
  rtod::put_u32(p + 2, rtod::FIRMWARE_ID);
  sendFrame(rtod::MSG_TLM_IDENT, p, rtod::LEN_TLM_IDENT);
}

// The Romeo's own drop counters, so that none of its losses is silent
// (running totals, u16, wrap); the sketch gives the ones that are its own
// and its drive (Drive or SideDrive: their fail-safe stops), by reference:
// each read where it is packed, as in the sketches' own copies before.
template <class D>
static void sendStatusFrame(const uint32_t& ignored, const uint32_t& lost, const D& drive) {
  uint8_t p[rtod::LEN_ROMEO_STATUS];
  rtod::put_u16(p, (uint16_t)txDropped);
  rtod::put_u16(p + 2, (uint16_t)rx.bad());
  rtod::put_u16(p + 4, (uint16_t)ignored);
  rtod::put_u16(p + 6, (uint16_t)lost);
  rtod::put_u16(p + 8, (uint16_t)rx.lost());
  rtod::put_u16(p + 10, (uint16_t)drive.failsafe_stops());
  sendFrame(rtod::MSG_ROMEO_STATUS, p, rtod::LEN_ROMEO_STATUS);
}

// true once every STATUS_PERIOD_MS: time for a ROMEO_STATUS
static bool statusDue() {
  uint32_t now = millis();
  if ((uint32_t)(now - lastStatusMs) < STATUS_PERIOD_MS) return false;
  lastStatusMs = now;
  return true;
}

static void serviceUart() {
  // Drain the RX buffer first, then judge the inter-byte timeout, so bytes
  // that arrived while the loop was blocked in pulseIn are not mistaken for
  // a stall.
  while (Serial.available() > 0) {
    int c = Serial.read();
    if (c < 0) break;
    rx.push((uint8_t)c, millis());
    rtod::Message m;
    while (rx.poll(&m)) handleFrame(m);
  }
  rx.check_timeout(millis());
}

// CMD_RESET: the link's state back to its boot value (the sketch resets its own)
static void restartUart() {
  rx.restart();
  txSeq = 0;
  txFrames = 0;
  txDropped = 0;
}

#endif  // ROMEO_UART_H
