// Drive state machine: forward while no spikes arrive; a spike turns the
// robot right (M1 forward, M2 backward); forward again once TURN_TIMEOUT_MS
// have passed since the LAST spike (every spike restarts the timeout).
// Times are the spike ISR's millis() stamps; all comparisons use uint32_t
// wrap-safe subtraction. Plain C++, no Arduino dependency.
#ifndef ROMEO_DRIVE_H
#define ROMEO_DRIVE_H

#include <stdint.h>

enum DriveState { DRIVE_FORWARD = 0, DRIVE_TURN_RIGHT = 1, DRIVE_STOPPED = 2 };  // = TLM_MOTOR states

struct MotorOutputs {
  uint8_t m1_dir;   // HIGH (1) = forward
  uint8_t m2_dir;
  uint8_t m1_pwm;
  uint8_t m2_pwm;
};

class Drive {
 public:
  explicit Drive(uint32_t turn_timeout_ms);
  // A spike whose edge happened at t_ms. Returns true if the state changed.
  bool spike(uint32_t t_ms);
  // Time passes; returns true if the state changed (turn timed out).
  bool update(uint32_t now_ms);
  void stop();                       // motors off until start()
  void start();                      // forward (from stopped)
  DriveState state() const { return state_; }
  uint32_t last_spike_ms() const { return last_spike_ms_; }
  uint32_t spikes() const { return spikes_; }

 private:
  uint32_t timeout_ms_;
  DriveState state_;
  uint32_t last_spike_ms_;
  uint32_t spikes_;
};

// Pin levels for a state: forward = both directions HIGH at forward_pwm;
// right turn = M1 forward, M2 backward at turn_pwm; stopped = PWM 0.
MotorOutputs drive_outputs(DriveState s, uint8_t forward_pwm, uint8_t turn_pwm);

#endif
