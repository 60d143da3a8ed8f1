// The three-sonar robot's drive: romeo_ble's Drive (forward, turn, the 500 ms
// timeout from the last spike, the fail-safe stops) with the turn's
// direction chosen by the spike that starts it: a spike of the right sonar
// turns left (M1 backward, M2 forward), of the left or centre sonar right.
// Later spikes of any sonar only restart the timeout, so two walls seen in
// turn never make the robot dither. Header-only plain C++; Drive itself is
// unchanged (the one-sonar firmware's code and timing stay as they are).
#ifndef ROMEO_MULTI_SIDE_DRIVE_H
#define ROMEO_MULTI_SIDE_DRIVE_H

#include <stdint.h>

#include "drive.h"

static const uint8_t DRIVE_TURN_LEFT = 3;   // = TLM_MOTOR state 3 (rtod::MOTOR_TURN_LEFT)

class SideDrive {
 public:
  SideDrive(uint32_t turn_timeout_ms, uint32_t silence_ms) : drive_(turn_timeout_ms, silence_ms), left_(false) {}
  // A spike at t_ms; turn_left: it came from the right sonar. True if the state changed.
  bool spike(uint32_t t_ms, bool turn_left) {
    if (drive_.state() == DRIVE_FORWARD) left_ = turn_left;
    return drive_.spike(t_ms);
  }
  bool update(uint32_t now_ms, bool uplink_late) { return drive_.update(now_ms, uplink_late); }
  bool host_heard(uint32_t now_ms, bool uplink_late) { return drive_.host_heard(now_ms, uplink_late); }
  // DRIVE_FORWARD, DRIVE_TURN_RIGHT, DRIVE_STOPPED or DRIVE_TURN_LEFT
  uint8_t state() const {
    DriveState s = drive_.state();
    return (s == DRIVE_TURN_RIGHT && left_) ? DRIVE_TURN_LEFT : (uint8_t)s;
  }
  uint32_t failsafe_stops() const { return drive_.failsafe_stops(); }

 private:
  Drive drive_;
  bool left_;
};

// Pin levels of a state: the left turn mirrors drive_outputs' right turn.
inline MotorOutputs side_drive_outputs(uint8_t s, uint8_t forward_pwm, uint8_t turn_pwm) {
  if (s == DRIVE_TURN_LEFT) {
    MotorOutputs o = {0, 1, turn_pwm, turn_pwm};
    return o;
  }
  return drive_outputs((DriveState)s, forward_pwm, turn_pwm);
}

#endif
