// Drive state machine: forward while no spikes arrive; a spike turns the
// robot right (M1 forward, M2 backward); forward again once TURN_TIMEOUT_MS
// have passed since the LAST spike (every spike restarts the timeout).
//
// Fail-safe, both directions of the link: the host sends a heartbeat every
// 100 ms (the bridge forwards each as a CMD_HEARTBEAT frame) that
// acknowledges the newest ToF it received (uplink_ack.h says when the
// uplink is late). When no heartbeat has been heard for `silence_ms`
// (HOST_SILENCE_STOP_MS), or the uplink is late (the host is alive but does
// not hear the robot: one-way WiFi loss, a cut Romeo -> HUZZAH32 wire), the
// motors stop, whatever the state; the next heartbeat that finds the uplink
// on time starts the robot forward again. The
// silence clock starts at power-on, so a Romeo that never hears a host
// stops after silence_ms too. Stops are counted (failsafe_stops, in
// ROMEO_STATUS).
//
// Times are millis() values (the spike ISR's stamps); all comparisons use
// uint32_t wrap-safe subtraction. Plain C++, no Arduino dependency.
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
  Drive(uint32_t turn_timeout_ms, uint32_t silence_ms);
  // A spike whose edge happened at t_ms. Returns true if the state changed.
  // While stopped by the fail-safe a spike changes nothing.
  bool spike(uint32_t t_ms);
  // Time passes; returns true if the state changed (turn timed out, the
  // host fell silent, or the uplink is late).
  bool update(uint32_t now_ms, bool uplink_late = false);
  // A heartbeat from the host at now_ms (its acknowledgement already given
  // to the uplink); returns true if it restarted the motors (they were
  // stopped by the fail-safe and the uplink is not late).
  bool host_heard(uint32_t now_ms, bool uplink_late = false);
  DriveState state() const { return state_; }
  uint32_t last_spike_ms() const { return last_spike_ms_; }
  uint32_t spikes() const { return spikes_; }
  uint32_t failsafe_stops() const { return stops_; }

 private:
  uint32_t timeout_ms_;
  uint32_t silence_ms_;
  DriveState state_;
  uint32_t last_spike_ms_;
  uint32_t last_heard_ms_;
  uint32_t spikes_;
  uint32_t stops_;
};

// Pin levels for a state: forward = both directions HIGH at forward_pwm;
// right turn = M1 forward, M2 backward at turn_pwm; stopped = PWM 0.
MotorOutputs drive_outputs(DriveState s, uint8_t forward_pwm, uint8_t turn_pwm);

#endif
