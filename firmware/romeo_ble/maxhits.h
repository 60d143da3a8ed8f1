// maxHits measurement redundancy filter (shared/spec/system.md).
// Plain C++, no Arduino dependency.
#ifndef ROMEO_MAXHITS_H
#define ROMEO_MAXHITS_H

#include <stdint.h>

// A raw pulseIn result (us) -> ToF reading: 0 (no echo / timeout) and
// anything above tof_max read as tof_max ("far"), never as 0.
uint16_t clamp_echo(uint32_t pulse_us, uint16_t tof_max);

class MaxHits {
 public:
  MaxHits(uint8_t max_hits, uint16_t max_error);
  // One measurement m. Returns true with *out = `first` when max_hits
  // mutually consistent readings (each within max_error of `first`) were
  // seen; the count then starts again from zero. An outlier restarts the
  // count from the outlier (first = m, hits = 1) without sending.
  // Kept out of line on the AVR (noinline, noclone: the plain call ABI,
  // this in r24:r25, m in r22:r23) so that the rig's simavr tier can read
  // each push's inputs at its entry (docs/fidelity.md "Decision margins");
  // the call and return cost about 8 cycles a ping.
#if defined(__AVR__)
  __attribute__((noinline, noclone))
#endif
  bool push(uint16_t m, uint16_t* out);
  void reset() { hits_ = 0; }
  uint8_t hits() const { return hits_; }
  uint16_t first() const { return first_; }

 private:
  uint8_t max_hits_;
  uint16_t max_error_;
  uint8_t hits_;
  uint16_t first_;
};

#endif
