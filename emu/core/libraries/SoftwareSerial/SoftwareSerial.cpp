// SoftwareSerial.cpp - the SoftwareSerial API on the rig (contract in
// SoftwareSerial.h).
#include "SoftwareSerial.h"

#include "library_state.h"
#include "rtod_core.h"

using namespace rtod;

SoftwareSerial* SoftwareSerial::active_ = nullptr;

SoftwareSerial::SoftwareSerial(uint8_t receivePin, uint8_t transmitPin, bool inverse_logic)
    : rx_pin_(receivePin), tx_pin_(transmitPin), inverse_(inverse_logic) {}

SoftwareSerial::~SoftwareSerial() { end(); }

void SoftwareSerial::begin(long speed) {
  bit_ns_ = speed > 0 ? (1'000'000'000ull + (uint64_t)speed / 2) / (uint64_t)speed : 0;
  // as the AVR library: TX idle level first, then output; RX input with the
  // pull-up unless inverted
  if (tx_pin_ < kNumPins) {
    digitalWrite(tx_pin_, inverse_ ? LOW : HIGH);
    pinMode(tx_pin_, OUTPUT);
  }
  if (rx_pin_ < kNumPins) pinMode(rx_pin_, inverse_ ? INPUT : INPUT_PULLUP);
  if (bit_ns_ > 0) listen();
}

void SoftwareSerial::end() { stopListening(); }

bool SoftwareSerial::listen() {
  charge(C_serial_misc);
  if (bit_ns_ == 0 || rx_pin_ >= kNumPins || active_ == this) return false;
  mutate();
  if (active_) active_->stopListening();
  active_ = this;
  head_ = tail_ = 0;
  overflow_ = false;
  receiving_ = false;
  line_ = pin_level(rx_pin_) ^ (inverse_ ? 1 : 0);
  lib.edge_hook = &SoftwareSerial::on_edge;
  return true;
}

bool SoftwareSerial::stopListening() {
  if (active_ != this) return false;
  mutate();
  active_ = nullptr;
  receiving_ = false;
  lib.edge_hook = nullptr;
  return true;
}

// Take the bit samples whose instant lies before t: the line held `level`
// since the previous edge.
void SoftwareSerial::sample_until(uint64_t t, int level) {
  while (sampled_ < 9) {
    uint64_t at = start_t_ + (uint64_t)(3 + 2 * sampled_) * bit_ns_ / 2;
    if (at >= t) break;
    if (sampled_ < 8 && level) byte_ |= (uint8_t)(1u << sampled_);
    sampled_++;
  }
}

void SoftwareSerial::on_edge(int pin, int level) {
  SoftwareSerial* s = active_;
  if (!s || pin != s->rx_pin_) return;
  int logical = level ^ (s->inverse_ ? 1 : 0);
  if (s->receiving_) {
    s->sample_until(g.now, s->line_);
  } else if (logical == 0 && s->line_ == 1) {   // a start bit
    s->receiving_ = true;
    s->start_t_ = g.now;
    s->sampled_ = 0;
    s->byte_ = 0;
    s->gen_++;
    schedule_call(g.now + 19 * s->bit_ns_ / 2, &SoftwareSerial::on_frame_end, pin, s->gen_);
  }
  s->line_ = logical;
}

void SoftwareSerial::on_frame_end(int pin, int gen) {
  SoftwareSerial* s = active_;
  if (!s || pin != s->rx_pin_ || !s->receiving_ || gen != s->gen_) return;
  s->sample_until(g.now + 1, s->line_);
  s->receiving_ = false;
  uint8_t next = (uint8_t)((s->tail_ + 1) % _SS_MAX_RX_BUFF);
  if (next == s->head_) {
    s->overflow_ = true;
    return;
  }
  s->buf_[s->tail_] = s->byte_;
  s->tail_ = next;
}

size_t SoftwareSerial::write(uint8_t byte) {
  if (tx_pin_ >= kNumPins || bit_ns_ == 0) {
    setWriteError();
    return 0;
  }
  uint64_t dw = g.costs[C_digital_write];
  uint64_t rest = bit_ns_ > dw ? bit_ns_ - dw : 0;
  uint8_t inv = inverse_ ? 1 : 0;
  bool irq = g.irq_enabled && !g.in_isr;
  if (irq) g.irq_enabled = false;   // the AVR library sends with interrupts off
  digitalWrite(tx_pin_, 0 ^ inv);   // start bit
  charge_ns(rest);
  for (int i = 0; i < 8; i++) {
    digitalWrite(tx_pin_, ((byte >> i) & 1) ^ inv);
    charge_ns(rest);
  }
  digitalWrite(tx_pin_, 1 ^ inv);   // stop bit
  charge_ns(rest);
  if (irq) {
    g.irq_enabled = true;
    service_irqs();
  }
  return 1;
}

int SoftwareSerial::available() {
  charge(C_serial_available);
  if (!isListening()) return 0;
  return (tail_ + _SS_MAX_RX_BUFF - head_) % _SS_MAX_RX_BUFF;
}

int SoftwareSerial::read() {
  charge(C_serial_read);
  if (!isListening() || head_ == tail_) return -1;
  mutate();
  uint8_t c = buf_[head_];
  head_ = (uint8_t)((head_ + 1) % _SS_MAX_RX_BUFF);
  return c;
}

int SoftwareSerial::peek() {
  charge(C_serial_read);
  if (!isListening() || head_ == tail_) return -1;
  return buf_[head_];
}

void SoftwareSerial::flush() { charge(C_serial_misc); }   // no TX buffer (AVR 1.8: flush does nothing)
