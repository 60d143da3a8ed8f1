// A debouncer shipped in the sketch's src/ folder (the IDE compiles it, recursively).
#pragma once
#include <Arduino.h>

class Debounce {
 public:
  void attach(uint8_t pin, uint8_t mode);
  void interval(uint16_t ms) { interval_ms_ = ms; }
  bool update();   // true when the debounced level changed
  bool read() const { return stable_; }
  bool fell() const { return changed_ && !stable_; }
  uint16_t changes() const { return changes_; }

 private:
  uint8_t pin_ = 0;
  bool stable_ = false, last_raw_ = false, changed_ = false;
  uint16_t interval_ms_ = 10, changes_ = 0;
  uint32_t since_ = 0;
};
