#include "drive.h"

Drive::Drive(uint32_t turn_timeout_ms, uint32_t silence_ms)
    : timeout_ms_(turn_timeout_ms),
      silence_ms_(silence_ms),
      state_(DRIVE_FORWARD),
      last_spike_ms_(0),
      last_heard_ms_(0),
      spikes_(0),
      stops_(0) {}

bool Drive::spike(uint32_t t_ms) {
  spikes_++;
  if (state_ == DRIVE_STOPPED) return false;
  if (state_ == DRIVE_FORWARD) {
    last_spike_ms_ = t_ms;
    state_ = DRIVE_TURN_RIGHT;
    return true;
  }
  // Turning: restart the timeout, but never move it back in time (a stamp
  // handled late, e.g. after a ring overflow was already accounted for).
  if ((int32_t)(t_ms - last_spike_ms_) < 0) return false;
  last_spike_ms_ = t_ms;
  return false;
}

bool Drive::update(uint32_t now_ms, bool uplink_late) {
  if (state_ != DRIVE_STOPPED && ((uint32_t)(now_ms - last_heard_ms_) >= silence_ms_ || uplink_late)) {
    state_ = DRIVE_STOPPED;
    stops_++;
    return true;
  }
  if (state_ == DRIVE_TURN_RIGHT && (uint32_t)(now_ms - last_spike_ms_) >= timeout_ms_) {
    state_ = DRIVE_FORWARD;
    return true;
  }
  return false;
}

bool Drive::host_heard(uint32_t now_ms, bool uplink_late) {
  last_heard_ms_ = now_ms;
  if (state_ != DRIVE_STOPPED || uplink_late) return false;
  state_ = DRIVE_FORWARD;
  return true;
}

MotorOutputs drive_outputs(DriveState s, uint8_t forward_pwm, uint8_t turn_pwm) {
  MotorOutputs o = {0, 0, 0, 0};   // every field set below; zero, not stack garbage, if a case forgot one
  switch (s) {
    case DRIVE_FORWARD:
      o.m1_dir = 1; o.m2_dir = 1; o.m1_pwm = forward_pwm; o.m2_pwm = forward_pwm;
      break;
    case DRIVE_TURN_RIGHT:
      o.m1_dir = 1; o.m2_dir = 0; o.m1_pwm = turn_pwm; o.m2_pwm = turn_pwm;
      break;
    default:
      o.m1_dir = 1; o.m2_dir = 1; o.m1_pwm = 0; o.m2_pwm = 0;
      break;
  }
  return o;
}
