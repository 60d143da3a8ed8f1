// hcsr04.h - the HC-SR04 ultrasonic module (port of models/hcsr04.py) and
// the synthetic distance sources of models/profiles.py.
//
// HcSr04: TRIG edges in, the two ECHO edges of every valid trigger out,
// decided at the trigger's fall (possibly beyond the current quantum). Same
// arithmetic as the model: width = 2.0 * d / c * 1e9 (c = 331.3 + 0.606 T),
// plus gauss(0.0, noise_std_us) * 1000.0 when noise_std_us > 0 (the only
// draw), then max(1, int(round(width))) (round half to even). The Python
// model's `tap` is not ported: read last_ping() after each call instead.
#pragma once

#include <stdint.h>

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "kernel.h"
#include "rng.h"

namespace pybind11 {
class object;
}

namespace rtod {
namespace kernel {

struct HcSr04Counters {
  int64_t pings = 0;                  // valid triggers (measurements started)
  int64_t echoes = 0;                 // measurements with an object in range
  int64_t no_echo = 0;                // measurements that timed out (38 ms)
  int64_t ignored_short_trigger = 0;  // TRIG HIGH shorter than min_trigger_us
  int64_t ignored_busy = 0;           // trigger while a measurement/echo was in progress
};

// One accepted measurement (the model's Ping): distance_m = nullopt for no echo.
struct Ping {
  int64_t trig_fall_ns;
  int64_t echo_rise_ns;
  int64_t echo_fall_ns;
  std::optional<double> distance_m;
};

class HcSr04 {
 public:
  // source: not owned (see set_source); nullptr -> std::invalid_argument.
  // Validation and messages as the model's constructor.
  explicit HcSr04(DistanceSource* source, double temperature_c = 20.0, double noise_std_us = 0.0,
                  double echo_delay_us = 460.0, int64_t no_echo_ns = 38000000, double min_range_m = 0.02,
                  double max_range_m = 4.0, double min_trigger_us = 10.0, uint64_t seed = 0,
                  std::string name = "hcsr04");

  // TRIG edges (any level != 0 is HIGH; no time-order check, as the model)
  // -> ECHO edges (rise, fall) of each valid trigger, appended to `out`.
  // The source is called at each echo rise; what it throws propagates (the
  // measurement's `pings` already counted, as in Python).
  void on_trig_edges(const Edge* edges, size_t n, std::vector<Edge>& out);
  const std::vector<Edge>& on_trig_edges(const std::vector<Edge>& edges);  // buffer valid until the next call

  double speed_mps() const { return 331.3 + 0.606 * temperature_c_; }
  // echo width for an object at distance_m, no noise: int(round(2 d / c * 1e9))
  // (std::invalid_argument for NaN, std::overflow_error beyond int64, as
  // Python's ValueError / OverflowError)
  int64_t round_trip_ns(double distance_m) const;
  bool busy(int64_t t_ns) const { return t_ns < busy_until_; }

  // The distance source; `owner` (optional) is kept alive with it.
  void set_source(DistanceSource* source, std::shared_ptr<void> owner = nullptr);
  DistanceSource* source() const { return source_; }

  const HcSr04Counters& counters() const { return counters_; }
  const std::optional<Ping>& last_ping() const { return last_ping_; }
  const std::string& name() const { return name_; }
  double temperature_c() const { return temperature_c_; }
  double noise_std_us() const { return noise_std_us_; }
  int64_t echo_delay_ns() const { return echo_delay_ns_; }
  int64_t no_echo_ns() const { return no_echo_ns_; }
  double min_range_m() const { return min_range_m_; }
  double max_range_m() const { return max_range_m_; }
  int64_t min_trigger_ns() const { return min_trigger_ns_; }
  int64_t busy_until_ns() const { return busy_until_; }

 private:
  void measure(int64_t t0, std::vector<Edge>& out);

  std::string name_;
  DistanceSource* source_;
  std::shared_ptr<void> source_owner_;
  double temperature_c_;
  double noise_std_us_;
  int64_t echo_delay_ns_;
  int64_t no_echo_ns_;
  double min_range_m_;
  double max_range_m_;
  int64_t min_trigger_ns_;
  PyRandom rng_;
  HcSr04Counters counters_;
  int trig_level_ = 0;
  bool has_trig_rise_ = false;
  int64_t trig_rise_ = 0;
  int64_t busy_until_ = -1;  // echo fall of the current measurement
  std::optional<Ping> last_ping_;
  std::vector<Edge> out_;
};

// ProfileSource(profiles.steps(points, before)): piecewise constant, from
// each t_s on the distance is cm (nullopt: nothing in range); before the
// first point: `before`. At t_ns: t_s = t_ns / 1e9, Echo(cm / 100.0, 0.0).
// std::invalid_argument as steps(): no point, a cm that is not a finite
// number >= 0; also (where Python would sort NaN keys its own way) a NaN t_s.
class StepsProfileSource final : public DistanceSource {
 public:
  using Point = std::pair<double, std::optional<double>>;  // (t_s, cm | nullopt)
  explicit StepsProfileSource(std::vector<Point> points, std::optional<double> before = std::nullopt);
  std::optional<Echo> at(int64_t t_ns) override;
  std::optional<double> cm_at(double t_s) const;  // the profile fn(t_s)

 private:
  std::vector<double> ts_;
  std::vector<std::optional<double>> cm_;
  std::optional<double> before_;
};

// ProfileSource(profiles.constant(None)): nothing in range, ever.
class NoSource final : public DistanceSource {
 public:
  std::optional<Echo> at(int64_t) override { return std::nullopt; }
};

// A Python callable (t_ns) -> Echo | float | None (a user's model): None =
// nothing in range, an int or float = metres (incidence 0), anything else
// must have .distance_m (and may have .incidence_deg), as HcSr04 reads it.
// at() takes the GIL; a Python exception propagates as
// pybind11::error_already_set. Holds a reference to the callable.
class PyCallableSource final : public DistanceSource {
 public:
  explicit PyCallableSource(const pybind11::object& fn);
  ~PyCallableSource() override;
  std::optional<Echo> at(int64_t t_ns) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kernel
}  // namespace rtod
