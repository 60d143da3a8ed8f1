// motors.cpp - MotorTracker (port of cosim.MotorTracker).
#include "motors.h"

#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <cstring>
#include <stdexcept>
#include <string>

#include "kernel.h"

namespace rtod {
namespace kernel {

namespace {
const char* const STATE_NAMES[] = {"forward", "turn_right", "stopped", "turn_left", "backward", "other"};
}

const char* motor_state_name(MotorState s) { return STATE_NAMES[static_cast<int>(s)]; }

MotorState motor_state_from_name(const char* name) {
  for (int i = 0; i < 6; i++)
    if (std::strcmp(name, STATE_NAMES[i]) == 0) return static_cast<MotorState>(i);
  throw std::invalid_argument(std::string("unknown motor state '") + name + "'");
}

void MotorTracker::feed(int64_t t_ns, int pin, int kind, int64_t value) {
  if (pending_ && t_ns - pending_->t_ns > MOTOR_SETTLE_NS) commit();
  if (kind == 0) {
    if (pin == pins_.left_dir) left_dir_level_ = value;
    if (pin == pins_.right_dir) right_dir_level_ = value;
  } else if (kind == 1) {
    if (pin == pins_.left_pwm) left_duty_ = value;
    if (pin == pins_.right_pwm) right_duty_ = value;
  } else {
    return;
  }
  pending_ = MotorChange{t_ns, classify()};
}

void MotorTracker::flush(int64_t now_ns) {
  if (pending_ && now_ns - pending_->t_ns > MOTOR_SETTLE_NS) commit();
}

void MotorTracker::commit() {
  MotorChange p = *pending_;
  pending_.reset();
  if (p.state != state_) {
    state_ = p.state;
    changes_.push_back(p);
    if (p.state == MotorState::turn_right) turns_++;
  }
}

SignedDuties MotorTracker::signed_duties() const {
  int64_t l = left_duty_ * (left_dir_level_ == pins_.left_forward_level ? 1 : -1);
  int64_t r = right_duty_ * (right_dir_level_ == pins_.right_forward_level ? 1 : -1);
  return SignedDuties{l, r};
}

MotorState MotorTracker::classify() const {
  SignedDuties d = signed_duties();
  const int64_t l = d.left, r = d.right;
  if (l == 0 && r == 0) return MotorState::stopped;
  if (l > 0 && r > 0) return MotorState::forward;
  if (l > 0 && r < 0) return MotorState::turn_right;
  if (l < 0 && r > 0) return MotorState::turn_left;
  return (l < 0 && r < 0) ? MotorState::backward : MotorState::other;
}

// ============================================================ bindings
namespace bindutil {  // defined in channels.cpp
double bench_ns(const std::chrono::steady_clock::time_point& t0, int64_t calls);
}

namespace {
// ns per feed() (a forward / turn_right sequence, flushed)
double bench_motors(int64_t calls) {
  MotorTracker m;
  int64_t t = 0;
  auto t0 = std::chrono::steady_clock::now();
  for (int64_t c = 0; c < calls; c++) {
    t += 300000;
    m.feed(t, (c & 1) ? 7 : 4, 0, (c >> 1) & 1);
    m.feed(t, (c & 1) ? 6 : 5, 1, 255);
    m.flush(t + 1);
  }
  return bindutil::bench_ns(t0, 2 * calls);
}
}  // namespace

void bind_motors(pybind11::module_& m) {
  namespace pyb = pybind11;
  pyb::class_<MotorPins>(m, "MotorPins", "models/world.py MotorPins")
      .def(pyb::init([](int ld, int lp, int rd, int rp, int lf, int rf) { return MotorPins{ld, lp, rd, rp, lf, rf}; }),
           pyb::arg("left_dir") = 4, pyb::arg("left_pwm") = 5, pyb::arg("right_dir") = 7, pyb::arg("right_pwm") = 6,
           pyb::arg("left_forward_level") = 1, pyb::arg("right_forward_level") = 1)
      .def_readonly("left_dir", &MotorPins::left_dir)
      .def_readonly("left_pwm", &MotorPins::left_pwm)
      .def_readonly("right_dir", &MotorPins::right_dir)
      .def_readonly("right_pwm", &MotorPins::right_pwm)
      .def_readonly("left_forward_level", &MotorPins::left_forward_level)
      .def_readonly("right_forward_level", &MotorPins::right_forward_level);

  auto change_to_py = [](const MotorChange& c) { return pyb::make_tuple(c.t_ns, motor_state_name(c.state)); };
  pyb::class_<MotorTracker>(m, "MotorTracker", "cosim.py MotorTracker (states as the model's strings)")
      .def(pyb::init<const MotorPins&>(), pyb::arg("pins") = MotorPins())
      .def("feed", &MotorTracker::feed, pyb::arg("t"), pyb::arg("pin"), pyb::arg("kind"), pyb::arg("value"))
      .def("flush", &MotorTracker::flush, pyb::arg("now"))
      .def("signed_duties",
           [](const MotorTracker& t) {
             SignedDuties d = t.signed_duties();
             return pyb::make_tuple(d.left, d.right);
           })
      .def_property_readonly("state", [](const MotorTracker& t) { return motor_state_name(t.state()); })
      .def_property_readonly("changes",
                             [change_to_py](const MotorTracker& t) {
                               pyb::list out;
                               for (const MotorChange& c : t.changes()) out.append(change_to_py(c));
                               return out;
                             })
      .def_property_readonly("turns", &MotorTracker::turns)
      .def_property_readonly("pending",
                             [change_to_py](const MotorTracker& t) -> pyb::object {
                               if (!t.pending()) return pyb::none();
                               return change_to_py(*t.pending());
                             })
      .def_property_readonly("pins", &MotorTracker::pins);

  pyb::dict codes;
  for (int i = 0; i < 6; i++) codes[motor_state_name(static_cast<MotorState>(i))] = i;
  m.attr("MOTOR_CODES") = codes;
  m.attr("MOTOR_SETTLE_NS") = MOTOR_SETTLE_NS;
  m.def("_bench_motors", &bench_motors, pyb::arg("calls"));
}

}  // namespace kernel
}  // namespace rtod
