#include "maxhits.h"

uint16_t clamp_echo(uint32_t pulse_us, uint16_t tof_max) {
  if (pulse_us == 0 || pulse_us > tof_max) return tof_max;
  return (uint16_t)pulse_us;
}

MaxHits::MaxHits(uint8_t max_hits, uint16_t max_error)
    : max_hits_(max_hits ? max_hits : 1), max_error_(max_error), hits_(0), first_(0) {}

bool MaxHits::push(uint16_t m, uint16_t* out) {
  if (hits_ == 0) {
    first_ = m;
    hits_ = 1;
  } else {
    uint16_t diff = (m >= first_) ? (uint16_t)(m - first_) : (uint16_t)(first_ - m);
    if (diff <= max_error_) {
      hits_++;
    } else {
      first_ = m;
      hits_ = 1;
    }
  }
  if (hits_ >= max_hits_) {
    hits_ = 0;
    if (out) *out = first_;
    return true;
  }
  return false;
}
