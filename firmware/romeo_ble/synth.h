// Synthetic ToF source for the test build (docs/protocol.md, CMD_SYNTH):
// mode 0 sensor, 1 fixed `a`, 2 triangle a -> b -> a ... in steps of `step`
// per ping (repeating), 3 one-shot ramp a -> b then hold b. Each ping takes
// one value with next(); it then goes through the normal maxHits filter.
// Plain C++, no Arduino dependency. Only the test image uses it (the
// production image's linker drops it).
#ifndef ROMEO_SYNTH_H
#define ROMEO_SYNTH_H

#include <stdint.h>

class Synth {
 public:
  Synth();
  void set(uint8_t mode, uint16_t a, uint16_t b, uint16_t step);
  // CMD_SYNTH payload (u8 mode, u16 a, u16 b, u16 step). False (ignored)
  // for a wrong length or an unknown mode.
  bool apply_command(const uint8_t* payload, uint8_t len);
  bool active() const { return mode_ != 0; }
  uint8_t mode() const { return mode_; }
  uint16_t next();

 private:
  uint8_t mode_;
  uint16_t a_, b_, step_;
  uint16_t v_;
  bool toward_b_;
};

#endif
