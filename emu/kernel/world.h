// world.h - the 2-D world (emu/rtod_emu/models/world.py): an arena of boxes,
// the differential-drive robot driven by the Romeo's motor pins, and the
// sonar as an HC-SR04 distance source.
//
// An exact port: the same IEEE-double operations in the same order as the
// Python model (compiled with -ffp-contract=off), libm's cos/sin/acos (the
// ones CPython's math module calls), CPython 3.11's own math.hypot (it is NOT
// libm's hypot: py_hypot below), math.radians/degrees as x * (pi / 180) and
// x * (180 / pi), Python's min/max argument semantics, round-half-even, the
// same loop orders, tolerances, counters and ValueError messages
// (std::invalid_argument). emu/tests/test_kernel_world.py checks it bit for
// bit against the Python model.
//
// Units: metres, radians (degrees where a name says _deg), int64 ns.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include <array>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "kernel.h"
#include "motors.h"

namespace rtod {
namespace kernel {

// CPython 3.11 math.hypot(x, y) (Modules/mathmodule.c vector_norm, n = 2).
double py_hypot(double x, double y);
// math.radians / math.degrees
double py_radians(double deg);
double py_degrees(double rad);

// ---------------------------------------------------------------- geometry
// Rectangle centred at (cx, cy), w along its own x axis, h along its own y
// axis, rotated by angle_deg counter-clockwise. Immutable (Python: frozen).
class Box {
 public:
  // std::invalid_argument when cx/cy/angle_deg are not finite or w/h not > 0.
  Box(double cx, double cy, double w, double h, double angle_deg = 0.0, std::string name = "");

  double cx() const { return cx_; }
  double cy() const { return cy_; }
  double w() const { return w_; }
  double h() const { return h_; }
  double angle_deg() const { return angle_deg_; }
  const std::string& name() const { return name_; }
  double cos_a() const { return c_; }   // Python's _c, _s
  double sin_a() const { return s_; }

  std::pair<double, double> to_local(double x, double y) const;
  std::array<std::pair<double, double>, 4> corners() const;
  // distance from a point to the box (negative inside)
  double signed_distance(double x, double y) const;
  // (distance, incidence_deg) of the first hit from outside; nullopt on a
  // miss or with the origin inside the box
  std::optional<std::pair<double, double>> raycast(double ox, double oy, double angle_rad) const;
  // raycast's core for a ray whose direction (cos, sin) is already known:
  // true on a hit, with its distance and |cos| of the incidence (the
  // incidence in degrees is py_degrees(acos(min(1.0, cos_inc)))).
  bool ray_hit(double ox, double oy, double dxw, double dyw, double* distance, double* cos_inc) const;
  // The same from the origin in box coordinates (lox, loy) = to_local(ox,
  // oy); it may give up early (false) once the hit could not be at a
  // distance <= max_range and < *nearer (nearer may be null): the caller
  // still applies that condition (Arena::raycast's) to a hit it returns.
  bool ray_hit_local(double lox, double loy, double dxw, double dyw, double max_range, const double* nearer,
                     double* distance, double* cos_inc) const;

 private:
  double cx_, cy_, w_, h_, angle_deg_;
  std::string name_;
  double c_, s_;
  double hx_, hy_;   // w / 2, h / 2
};

struct RayHit {
  double distance;
  double incidence_deg;   // angle between the ray and the surface normal (0 = head on)
  int box_index;          // index into Arena::boxes()
  const Box* box;         // &arena.boxes()[box_index] (valid until the next add)
};

struct Clearance {
  double gap;             // smallest gap between the circle and any box (< 0 = overlap)
  const Box* box;         // that box, nullptr when the arena is empty (gap = inf)
};

class Arena {
 public:
  Arena() {}
  explicit Arena(std::vector<Box> boxes);
  // append (a DiffDrive on this arena sees it); the reference, like every
  // Box* and RayHit::box, is valid until the next add
  const Box& add(Box box);
  const std::vector<Box>& boxes() const { return boxes_; }
  int index_of(const Box* b) const { return b ? int(b - boxes_.data()) : -1; }

  // Free interior [ox, ox+width] x [oy, oy+height] closed by four walls of
  // `thickness` outside it (wall_south, wall_north, wall_west, wall_east,
  // in that order, then `boxes`).
  static Arena walled(double width, double height, double thickness = 0.05, double ox = 0.0,
                      double oy = 0.0, const std::vector<Box>& boxes = {});

  std::optional<RayHit> raycast(double ox, double oy, double angle_rad,
                                double max_range = std::numeric_limits<double>::infinity()) const;
  // raycast() with the origin in every box's coordinates: local_xy[2 i],
  // local_xy[2 i + 1] = boxes()[i].to_local(ox, oy), as local_origins fills
  // it, 2 * boxes().size() doubles (several rays from one origin share it:
  // the sonar's fan)
  std::optional<RayHit> raycast_local(const double* local_xy, double angle_rad,
                                      double max_range = std::numeric_limits<double>::infinity()) const;
  void local_origins(double ox, double oy, double* local_xy) const;
  Clearance clearance(double x, double y, double radius) const;
  // the first box (in order) the circle overlaps, nullptr if none
  const Box* overlapping(double x, double y, double radius) const;

 private:
  std::vector<Box> boxes_;
};

// ------------------------------------------------------------------- robot
// The robot's motor wiring: motors.h's MotorPins (one definition).
using WorldMotorPins = MotorPins;

struct Pose {
  double x, y, heading;
};

struct Collision {
  int64_t t_ns;
  double x, y;
  std::string box;        // the box's name (what Python records)
  int box_index;          // its index in the robot's arena (Python has no such field)
};

// One motor pin event as the Romeo's take_pin_events() gives it.
struct PinEvent {
  int64_t t;
  int pin;
  int kind;               // 0 digital, 1 analog (PWM duty), 2 pin mode (ignored)
  int64_t value;
};

// The integration state (Python's _State).
struct DriveState {
  int64_t t;
  double x, y, h;
  int ldir = 0, lpwm = 0, rdir = 0, rpwm = 0;
  bool contact = false;
  // distance each wheel's rim has rolled (m, unsigned; it turns on when the
  // robot is blocked: it slips): what a wheel encoder counts. Not part of
  // the Python model's state, and nothing in the pose reads it.
  double travel_l = 0.0, travel_r = 0.0;
};

struct DiffDriveParams {
  double wheel_base_m = 0.15;
  double max_wheel_speed_mps = 0.5;
  double radius_m = 0.09;
  double sensor_offset_m = 0.08;
  WorldMotorPins pins{};
  int64_t max_substep_ns = 5000000;
  double release_m = 0.001;
  int64_t history_ns = 1000000000;
  int64_t t0_ns = 0;
};

// Differential-drive robot driven by the Romeo's motor pins (see world.py).
// Holds a pointer to its arena (not owned; nullptr = an empty arena of its
// own); the arena may grow afterwards, as in Python. Not copyable.
class DiffDrive {
 public:
  struct Sample {                 // one history entry (t, x, y, h)
    int64_t t;
    double x, y, h;
  };

  DiffDrive(const Arena* arena, double x, double y, double heading, const DiffDriveParams& params = {});
  DiffDrive(const DiffDrive&) = delete;
  DiffDrive& operator=(const DiffDrive&) = delete;

  const Arena& arena() const { return *arena_; }
  const DiffDriveParams& params() const { return p_; }
  int64_t t_ns() const { return st_.t; }
  Pose pose() const { return Pose{st_.x, st_.y, st_.h}; }
  bool in_contact() const { return st_.contact; }
  const DriveState& state() const { return st_; }
  std::pair<double, double> wheel_travel() const { return {st_.travel_l, st_.travel_r}; }
  std::pair<double, double> wheel_speeds() const { return wheel_speeds(st_); }
  std::pair<double, double> wheel_speeds(const DriveState& st) const;

  // Queue motor pin events (any order; a stable insert by time). Events in
  // the robot's past apply at its present (counted in late_events).
  void on_pin_event(int64_t t, int pin, int kind, int64_t value);
  void on_pin_events(const PinEvent* events, size_t n);
  void on_pin_events(const std::vector<PinEvent>& events) { on_pin_events(events.data(), events.size()); }

  // Move the world to t_ns (events at or before t_ns applied); invalid_argument before t_ns().
  void advance(int64_t t_ns);
  // Past: interpolated over the kept history (invalid_argument when older);
  // future: predicted from the state and the queued events, nothing committed.
  Pose pose_at(int64_t t_ns) const;
  // (x, y, heading) of the sonar at t_ns
  Pose sensor_at(int64_t t_ns) const;

  // _integrate: exact straight line or arc for constant (v, w) over dt seconds
  static void integrate(double x, double y, double h, double v, double w, double dt,
                        double* nx, double* ny, double* nh);

  const std::vector<Collision>& collisions() const { return collisions_; }
  int64_t late_events() const { return late_events_; }
  size_t pending_events() const { return pending_.size(); }
  // the kept history, oldest first
  size_t history_size() const { return hist_.size() - hist_head_; }
  const Sample& history(size_t i) const { return hist_[hist_head_ + i]; }

 private:
  struct Queued {
    int64_t t;
    int64_t order;
    int pin;
    int kind;
    int64_t value;
  };

  void apply_(DriveState& st, int pin, int kind, int64_t value) const;
  // commit = record samples and collisions (advance) or not (pose_at)
  size_t run_(DriveState& st, int64_t t_target, bool commit) const;
  void move_(DriveState& st, int64_t t_end, bool commit) const;
  void record_sample_(int64_t t, double x, double y, double h) const;

  Arena own_arena_;
  const Arena* arena_;
  DiffDriveParams p_;
  DriveState st_;
  std::vector<Queued> pending_;
  int64_t order_ = 0;
  // history deque: live entries are hist_[hist_head_:] (compacted now and then)
  mutable std::vector<Sample> hist_;
  size_t hist_head_ = 0;
  mutable std::vector<Collision> collisions_;
  int64_t late_events_ = 0;
};

// ------------------------------------------------------------------- sonar
// HC-SR04 distance source for a robot in an arena: `rays` rays evenly over
// +-cone_half_deg around the heading from the sensor position; a hit at an
// incidence >= max_incidence_deg gives no echo; the nearest remaining hit.
// Holds references to the arena and the robot (not owned).
class SonarArenaSource : public DistanceSource {
 public:
  SonarArenaSource(const Arena& arena, const DiffDrive& robot, double cone_half_deg = 15.0, int rays = 7,
                   double max_incidence_deg = 60.0, double max_range_m = 10.0);

  std::optional<Echo> echo_from(double x, double y, double heading) const;
  std::optional<Echo> at(int64_t t_ns) override;

  // Where the sensor sits on the robot: x forward, y to the left (m) and its
  // heading relative to the robot's (rad). Without a mount, the robot's own
  // sensor_at (sensor_offset_m straight ahead). A mount on the axis facing
  // forward (y = 0, heading = 0) is computed with sensor_at's arithmetic,
  // so it gives the very same doubles.
  void set_mount(double x, double y, double heading);
  bool has_mount() const { return has_mount_; }
  Pose pose_at(int64_t t_ns) const;   // the sensor's (x, y, heading) in the arena at t_ns

  double cone_half_deg() const { return cone_half_deg_; }
  int rays() const { return rays_; }
  double max_incidence_deg() const { return max_incidence_deg_; }
  double max_range_m() const { return max_range_m_; }
  const std::vector<double>& offsets() const { return offsets_; }

 private:
  const Arena& arena_;
  const DiffDrive& robot_;
  double cone_half_deg_;
  int rays_;
  double max_incidence_deg_;
  double max_range_m_;
  std::vector<double> offsets_;
  bool has_mount_ = false;
  double mount_x_ = 0.0, mount_y_ = 0.0, mount_h_ = 0.0;
};

}  // namespace kernel
}  // namespace rtod
