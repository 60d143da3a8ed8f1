#include "synth.h"

#include <rtod_link.h>

Synth::Synth() : mode_(0), a_(0), b_(0), step_(0), v_(0), toward_b_(true) {}

void Synth::set(uint8_t mode, uint16_t a, uint16_t b, uint16_t step) {
  mode_ = mode;
  a_ = a;
  b_ = b;
  step_ = step;
  v_ = a;
  toward_b_ = true;
}

bool Synth::apply_command(const uint8_t* payload, uint8_t len) {
  if (len != rtod::LEN_CMD_SYNTH || payload[0] > rtod::SYNTH_RAMP) return false;
  set(payload[0], rtod::get_u16(payload + 1), rtod::get_u16(payload + 3), rtod::get_u16(payload + 5));
  return true;
}

// Move v one step from `from` toward `to`; true when `to` was reached.
static bool step_toward(uint16_t* v, uint16_t to, uint16_t step) {
  if (*v == to) return true;
  if (*v < to) {
    uint32_t n = (uint32_t)*v + step;
    *v = (n >= to) ? to : (uint16_t)n;
  } else {
    *v = (*v - to <= step) ? to : (uint16_t)(*v - step);
  }
  return *v == to;
}

uint16_t Synth::next() {
  uint16_t out = v_;
  switch (mode_) {
    case 1:
      out = a_;
      break;
    case 2:
      // a, a+s, ..., b, b-s, ..., a, a+s, ... (each end value once per turn)
      if (step_ == 0 || a_ == b_) return a_;
      if (toward_b_) {
        if (step_toward(&v_, b_, step_)) toward_b_ = false;
      } else {
        if (step_toward(&v_, a_, step_)) toward_b_ = true;
      }
      break;
    case 3:
      if (step_ == 0) {
        v_ = b_;   // no step: jump to the hold value after the first reading
      } else {
        step_toward(&v_, b_, step_);
      }
      break;
    default:
      break;
  }
  return out;
}
