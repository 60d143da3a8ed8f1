// Ring buffer of spike-edge timestamps, written by the INT0 ISR and read by
// loop() with interrupts disabled (the caller brackets pop()/counters with
// noInterrupts()/interrupts()). Header-only plain C++.
#ifndef ROMEO_SPIKE_RING_H
#define ROMEO_SPIKE_RING_H

#include <stdint.h>

struct SpikeStamp {
  uint32_t ms;
  uint32_t us;
  uint16_t n;   // the ISR's running count at this edge (low 16 bits)
};

template <uint8_t N>   // N: a power of two <= 128; holds N pending stamps
class SpikeRing {
 public:
  SpikeRing() : head_(0), fill_(0), count_(0), last_ms_(0), overflow_(0) {}
  // ISR side. A full ring drops the new edge's stamp and counts it (the
  // spike itself is still counted in count()).
  void push(uint32_t ms, uint32_t us) {
    count_++;
    last_ms_ = ms;
    if (fill_ >= N) {
      overflow_++;
      return;
    }
    uint8_t i = (uint8_t)((head_ + fill_) & (N - 1));
    ms_[i] = ms;
    us_[i] = us;
    n_[i] = (uint16_t)count_;
    fill_++;
  }
  // Main-loop side (interrupts disabled by the caller).
  bool pop(SpikeStamp* out) {
    if (fill_ == 0) return false;
    out->ms = ms_[head_];
    out->us = us_[head_];
    out->n = n_[head_];
    head_ = (uint8_t)((head_ + 1) & (N - 1));
    fill_--;
    return true;
  }
  // Back to the boot state (CMD_RESET; interrupts disabled by the caller).
  void clear() {
    head_ = 0;
    fill_ = 0;
    count_ = 0;
    last_ms_ = 0;
    overflow_ = 0;
  }
  uint8_t pending() const { return fill_; }
  uint32_t count() const { return count_; }
  uint32_t last_ms() const { return last_ms_; }   // newest edge, even if its stamp overflowed
  uint32_t overflow() const { return overflow_; }

 private:
  volatile uint32_t ms_[N];
  volatile uint32_t us_[N];
  volatile uint16_t n_[N];
  volatile uint8_t head_;
  volatile uint8_t fill_;
  volatile uint32_t count_;
  volatile uint32_t last_ms_;
  volatile uint32_t overflow_;
};

#endif
