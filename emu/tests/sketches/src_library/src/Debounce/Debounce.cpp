#include "Debounce.h"

void Debounce::attach(uint8_t pin, uint8_t mode) {
  pin_ = pin;
  pinMode(pin, mode);
  stable_ = last_raw_ = digitalRead(pin);
  since_ = millis();
}

bool Debounce::update() {
  changed_ = false;
  bool raw = digitalRead(pin_);
  uint32_t now = millis();
  if (raw != last_raw_) {
    last_raw_ = raw;
    since_ = now;
  } else if (raw != stable_ && (uint32_t)(now - since_) >= interval_ms_) {
    stable_ = raw;
    changed_ = true;
    changes_++;
  }
  return changed_;
}
