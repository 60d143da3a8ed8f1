// motors.h - the motor state seen on the Romeo's pins: MotorPins (wiring,
// models/world.py) and MotorTracker (cosim.py), an exact port.
//
// MotorTracker keeps the last digitalWrite level (kind 0) and analogWrite
// duty (kind 1) of the four motor pins, as the model's `levels` / `duty`
// dicts do for them (other pins never change the classification, but they
// do restart the settle window, as in Python). Pin writes closer than
// MOTOR_SETTLE_NS form one command: a pending (t, state) is committed when a
// later write or flush() comes more than MOTOR_SETTLE_NS after it, and a
// committed state that differs from the current one is a change (t, state).
#pragma once

#include <stdint.h>

#include <optional>
#include <vector>

namespace rtod {
namespace kernel {

constexpr int64_t MOTOR_SETTLE_NS = 200000;  // pin writes closer than this form one motor command

// Romeo BLE wiring (M1 = left wheel, M2 = right wheel); a wheel turns forward
// when its direction pin is at *_forward_level.
struct MotorPins {
  int left_dir = 4;
  int left_pwm = 5;
  int right_dir = 7;
  int right_pwm = 6;
  int left_forward_level = 1;
  int right_forward_level = 1;
};

// The motor states; the values are cosim.MOTOR_CODES (the trace's codes).
enum class MotorState : uint8_t {
  forward = 0,
  turn_right = 1,
  stopped = 2,
  turn_left = 3,
  backward = 4,
  other = 5,
};

// The model's state string ("forward", "turn_right", ...).
const char* motor_state_name(MotorState s);
// MOTOR_CODES[name]
inline int motor_code(MotorState s) { return static_cast<int>(s); }
// name -> state; std::invalid_argument for an unknown name
MotorState motor_state_from_name(const char* name);

struct MotorChange {
  int64_t t_ns;
  MotorState state;
};

struct SignedDuties {
  int64_t left;
  int64_t right;
};

class MotorTracker {
 public:
  explicit MotorTracker(const MotorPins& pins = MotorPins()) : pins_(pins) {}

  // One pin event of the Romeo (kind 0 = level, 1 = duty, others ignored).
  void feed(int64_t t_ns, int pin, int kind, int64_t value);
  // Commit the pending command if now is more than MOTOR_SETTLE_NS after it.
  void flush(int64_t now_ns);

  // duty x (+1 if the direction pin is at its forward level else -1)
  SignedDuties signed_duties() const;
  MotorState state() const { return state_; }
  const std::vector<MotorChange>& changes() const { return changes_; }
  int64_t turns() const { return turns_; }   // changes to turn_right
  const std::optional<MotorChange>& pending() const { return pending_; }
  const MotorPins& pins() const { return pins_; }

 private:
  MotorState classify() const;
  void commit();

  MotorPins pins_;
  int64_t left_dir_level_ = 0;   // levels.get(left_dir, 0)
  int64_t right_dir_level_ = 0;
  int64_t left_duty_ = 0;        // duty.get(left_pwm, 0)
  int64_t right_duty_ = 0;
  MotorState state_ = MotorState::stopped;
  std::vector<MotorChange> changes_;
  int64_t turns_ = 0;
  std::optional<MotorChange> pending_;
};

}  // namespace kernel
}  // namespace rtod
