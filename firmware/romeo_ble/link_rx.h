// The Romeo's receiver of frames from the HUZZAH32 (its UART RX): the frame
// decoder, the inter-byte timeout and the bridge's frame sequence, so that
// every loss on the link down is counted (ROMEO_STATUS rx_bad, rx_lost).
// Plain C++; the sketch feeds it the bytes Serial.read() returns.
//
//   rx.push(b, millis());
//   while (rx.poll(&m)) handle(m);      // after every byte
//   rx.check_timeout(millis());         // once the RX buffer is empty
//
// A frame that stalls for timeout_ms is abandoned (truncated). A gap in the
// bridge's u8 SEQ counts the frames lost in it; BRIDGE_HELLO (the bridge
// booted) restarts the sequence.
#ifndef ROMEO_LINK_RX_H
#define ROMEO_LINK_RX_H

#include <stdint.h>

#include <rtod_link.h>

class LinkRx {
 public:
  explicit LinkRx(uint16_t timeout_ms) : truncated(0), timeout_ms_(timeout_ms), last_rx_ms_(0) {}
  void push(uint8_t b, uint32_t now_ms) {
    last_rx_ms_ = now_ms;
    dec_.push(b);
  }
  bool poll(rtod::Message* m) {
    if (!dec_.poll(m)) return false;
    seq_.check((uint8_t)m->seq, m->type == rtod::MSG_BRIDGE_HELLO);
    return true;
  }
  void check_timeout(uint32_t now_ms) {
    if (dec_.pending() && (uint32_t)(now_ms - last_rx_ms_) >= timeout_ms_) {
      dec_.reset();
      truncated++;
    }
  }
  // CMD_RESET: counters from zero, the bridge's sequence restarts (the
  // decoder is between frames: the reset command was the last one).
  void restart() {
    dec_ = rtod::FrameDecoder();
    seq_ = rtod::FrameSeq();
    truncated = 0;
  }
  uint32_t frames() const { return dec_.frames; }
  // bad header + bad CRC + truncated (decoder events)
  uint32_t bad() const { return dec_.bad_header + dec_.bad_crc + truncated; }
  uint32_t lost() const { return seq_.lost; }
  const rtod::FrameDecoder& decoder() const { return dec_; }
  uint32_t truncated;

 private:
  rtod::FrameDecoder dec_;
  rtod::FrameSeq seq_;
  uint16_t timeout_ms_;
  uint32_t last_rx_ms_;
};

#endif
