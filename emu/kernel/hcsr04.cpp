// hcsr04.cpp - HcSr04 (port of models/hcsr04.py) and the distance sources
// of models/profiles.py.
// pybind11 before the kernel headers: their forward declarations of
// pybind11 classes must not come first (visibility warnings)
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "hcsr04.h"

#include <algorithm>
#include <chrono>
#include <initializer_list>
#include <cmath>
#include <stdexcept>

namespace rtod {
namespace kernel {

namespace {
double check_nonneg(const std::string& name, double v) {
  if (!std::isfinite(v) || v < 0) throw std::invalid_argument(name + " must be a finite number >= 0, got " + cpy::repr(v));
  return v;
}

// int(round(x)) with Python's errors for what does not fit
int64_t round_checked(double x) {
  if (std::isnan(x)) throw std::invalid_argument("cannot convert float NaN to integer");
  if (std::isinf(x)) throw std::overflow_error("cannot convert float infinity to integer");
  double r = std::nearbyint(x);
  if (!(r >= -9223372036854775808.0 && r < 9223372036854775808.0))
    throw std::overflow_error("int(round(" + cpy::repr(x) + ")) does not fit the kernel's int64_t");
  return static_cast<int64_t>(r);
}
}  // namespace

// ============================================================ HcSr04
HcSr04::HcSr04(DistanceSource* source, double temperature_c, double noise_std_us, double echo_delay_us,
               int64_t no_echo_ns, double min_range_m, double max_range_m, double min_trigger_us, uint64_t seed,
               std::string name)
    : name_(std::move(name)), source_(source), temperature_c_(temperature_c), rng_(seed) {
  if (source == nullptr)
    throw std::invalid_argument(name_ + ": distance_source must be callable (t_ns) -> Echo | None");
  if (!(-60.0 <= temperature_c_ && temperature_c_ <= 80.0))
    throw std::invalid_argument(name_ + ": temperature_c " + cpy::repr(temperature_c) + " outside -60..80 C");
  noise_std_us_ = check_nonneg(name_ + ": noise_std_us", noise_std_us);
  echo_delay_ns_ = round_checked(check_nonneg(name_ + ": echo_delay_us", echo_delay_us) * 1000);
  if (no_echo_ns < 0)
    throw std::invalid_argument(name_ + ": no_echo_ns must be >= 0, got " + std::to_string(no_echo_ns));
  no_echo_ns_ = no_echo_ns;
  min_range_m_ = check_nonneg(name_ + ": min_range_m", min_range_m);
  max_range_m_ = check_nonneg(name_ + ": max_range_m", max_range_m);
  if (max_range_m_ <= min_range_m_)
    throw std::invalid_argument(name_ + ": max_range_m (" + cpy::repr(max_range_m) + ") must exceed min_range_m (" +
                                cpy::repr(min_range_m) + ")");
  min_trigger_ns_ = round_checked(check_nonneg(name_ + ": min_trigger_us", min_trigger_us) * 1000);
}

void HcSr04::set_source(DistanceSource* source, std::shared_ptr<void> owner) {
  if (source == nullptr)
    throw std::invalid_argument(name_ + ": distance_source must be callable (t_ns) -> Echo | None");
  source_ = source;
  source_owner_ = std::move(owner);
}

int64_t HcSr04::round_trip_ns(double distance_m) const {
  return round_checked(2.0 * distance_m / speed_mps() * 1e9);
}

const std::vector<Edge>& HcSr04::on_trig_edges(const std::vector<Edge>& edges) {
  out_.clear();
  on_trig_edges(edges.data(), edges.size(), out_);
  return out_;
}

void HcSr04::on_trig_edges(const Edge* edges, size_t n, std::vector<Edge>& out) {
  HcSr04Counters& c = counters_;
  for (size_t i = 0; i < n; i++) {
    const int64_t t = edges[i].t;
    const int lvl = edges[i].level ? 1 : 0;
    if (lvl == trig_level_) continue;
    trig_level_ = lvl;
    if (lvl == 1) {
      has_trig_rise_ = true;
      trig_rise_ = t;
      continue;
    }
    bool had_rise = has_trig_rise_;
    has_trig_rise_ = false;
    if (!had_rise || t - trig_rise_ < min_trigger_ns_) {
      c.ignored_short_trigger++;
      continue;
    }
    if (t < busy_until_) {
      c.ignored_busy++;
      continue;
    }
    measure(t, out);
  }
}

void HcSr04::measure(int64_t t0, std::vector<Edge>& out) {
  HcSr04Counters& c = counters_;
  c.pings++;
  const int64_t t_rise = t0 + echo_delay_ns_;
  std::optional<Echo> e = source_->at(t_rise);
  std::optional<double> d;
  if (e) d = e->distance_m;
  int64_t width;
  if (!d || !(min_range_m_ <= *d && *d <= max_range_m_)) {
    c.no_echo++;
    width = no_echo_ns_;
    d.reset();
  } else {
    c.echoes++;
    double w = 2.0 * *d / speed_mps() * 1e9;
    if (noise_std_us_ > 0) w += rng_.gauss(0.0, noise_std_us_) * 1000.0;
    int64_t r = round_checked(w);
    width = r > 1 ? r : 1;
  }
  const int64_t t_fall = t_rise + width;
  busy_until_ = t_fall;
  last_ping_ = Ping{t0, t_rise, t_fall, d};
  out.push_back(Edge{t_rise, 1});
  out.push_back(Edge{t_fall, 0});
}

// ============================================================ sources
StepsProfileSource::StepsProfileSource(std::vector<Point> points, std::optional<double> before) {
  for (const Point& p : points) {
    if (p.second && !(std::isfinite(*p.second) && *p.second >= 0))
      throw std::invalid_argument("distance must be a finite number of cm >= 0 or None, got " + cpy::repr(*p.second));
  }
  if (points.empty()) throw std::invalid_argument("steps needs at least one (t_s, cm) point");
  if (before && !(std::isfinite(*before) && *before >= 0))
    throw std::invalid_argument("distance must be a finite number of cm >= 0 or None, got " + cpy::repr(*before));
  for (const Point& p : points)
    if (std::isnan(p.first)) throw std::invalid_argument("steps: a point's t_s is NaN");
  // sorted(..., key=t): stable
  std::stable_sort(points.begin(), points.end(), [](const Point& a, const Point& b) { return a.first < b.first; });
  ts_.reserve(points.size());
  cm_.reserve(points.size());
  for (const Point& p : points) {
    ts_.push_back(p.first);
    cm_.push_back(p.second);
  }
  before_ = before;
}

std::optional<double> StepsProfileSource::cm_at(double t_s) const {
  size_t i = cpy::bisect_right(ts_.data(), ts_.size(), t_s);
  return i == 0 ? before_ : cm_[i - 1];
}

std::optional<Echo> StepsProfileSource::at(int64_t t_ns) {
  std::optional<double> cm = cm_at(static_cast<double>(t_ns) / 1e9);
  if (!cm) return std::nullopt;
  return Echo{*cm / 100.0, 0.0};
}

namespace pyb = pybind11;

struct PyCallableSource::Impl {
  pyb::object fn;
};

PyCallableSource::PyCallableSource(const pyb::object& fn) : impl_(new Impl{fn}) {}

PyCallableSource::~PyCallableSource() {
  pyb::gil_scoped_acquire gil;
  impl_.reset();
}

namespace {
double py_float(pyb::handle v) {  // float(v)
  pyb::object f = pyb::reinterpret_steal<pyb::object>(PyNumber_Float(v.ptr()));
  if (!f) throw pyb::error_already_set();
  return PyFloat_AS_DOUBLE(f.ptr());
}
}  // namespace

std::optional<Echo> PyCallableSource::at(int64_t t_ns) {
  pyb::gil_scoped_acquire gil;
  pyb::object e = impl_->fn(t_ns);
  if (e.is_none()) return std::nullopt;
  PyObject* p = e.ptr();
  if (PyLong_Check(p) || PyFloat_Check(p)) return Echo{py_float(e), 0.0};  // bare metres
  double d = py_float(e.attr("distance_m"));
  double inc = 0.0;  // HcSr04 never reads it: no error from it either
  PyObject* a = PyObject_GetAttrString(p, "incidence_deg");
  if (a) {
    double v = PyFloat_AsDouble(a);
    Py_DECREF(a);
    if (!(v == -1.0 && PyErr_Occurred())) inc = v;
  }
  PyErr_Clear();
  return Echo{d, inc};
}

// ============================================================ bindings
namespace bindutil {  // defined in channels.cpp
std::vector<Edge> edges_from_py(pyb::handle seq);
pyb::list edges_to_py(const std::vector<Edge>& v);
double bench_ns(const std::chrono::steady_clock::time_point& t0, int64_t calls);
pyb::dict named_ints(std::initializer_list<std::pair<const char*, int64_t>> fields);
}  // namespace bindutil

namespace {
pyb::dict hcsr04_counters(const HcSr04Counters& c) {
  return bindutil::named_ints({{"pings", c.pings}, {"echoes", c.echoes}, {"no_echo", c.no_echo},
                               {"ignored_short_trigger", c.ignored_short_trigger},
                               {"ignored_busy", c.ignored_busy}});
}

pyb::object ping_to_py(const std::optional<Ping>& p) {
  if (!p) return pyb::none();
  pyb::object d = p->distance_m ? pyb::object(pyb::float_(*p->distance_m)) : pyb::object(pyb::none());
  return pyb::make_tuple(p->trig_fall_ns, p->echo_rise_ns, p->echo_fall_ns, d);
}

// the source of a Python-made HcSr04: a bound DistanceSource (kept alive) or
// any callable (wrapped in a PyCallableSource the sensor owns)
std::pair<DistanceSource*, std::shared_ptr<void>> source_from_py(pyb::object src, const std::string& name) {
  if (pyb::isinstance<DistanceSource>(src)) {
    DistanceSource* p = src.cast<DistanceSource*>();
    auto keep = std::shared_ptr<void>(new pyb::object(src), [](void* o) {
      pyb::gil_scoped_acquire gil;
      delete static_cast<pyb::object*>(o);
    });
    return {p, keep};
  }
  if (!PyCallable_Check(src.ptr()))
    throw std::invalid_argument(name + ": distance_source must be callable (t_ns) -> Echo | None");
  auto own = std::make_shared<PyCallableSource>(src);
  return {own.get(), own};
}

// ns per accepted ping (trigger rise + fall) with a steps profile and noise
double bench_hcsr04(int64_t calls) {
  StepsProfileSource src({{0.0, 50.0}, {1.0, std::nullopt}, {2.0, 120.0}});
  HcSr04 s(&src, 20.0, 17.0);
  std::vector<Edge> e(2), out;
  out.reserve(4);
  int64_t t = 0;
  auto t0 = std::chrono::steady_clock::now();
  for (int64_t c = 0; c < calls; c++) {
    e[0] = Edge{t += 60000000, 1};
    e[1] = Edge{t + 10000, 0};
    out.clear();
    s.on_trig_edges(e.data(), 2, out);
  }
  return bindutil::bench_ns(t0, calls);
}
}  // namespace

void bind_hcsr04(pybind11::module_& m) {
  pyb::class_<Echo>(m, "Echo", "What a distance source sees: the nearest reflecting surface.")
      .def(pyb::init([](double d, double inc) { return Echo{d, inc}; }), pyb::arg("distance_m"),
           pyb::arg("incidence_deg") = 0.0)
      .def_readonly("distance_m", &Echo::distance_m)
      .def_readonly("incidence_deg", &Echo::incidence_deg)
      .def("__eq__", [](const Echo& a, const Echo& b) {
        return a.distance_m == b.distance_m && a.incidence_deg == b.incidence_deg;
      })
      .def("__repr__", [](const Echo& e) {
        return "Echo(distance_m=" + cpy::repr(e.distance_m) + ", incidence_deg=" + cpy::repr(e.incidence_deg) + ")";
      });

  pyb::class_<DistanceSource>(m, "DistanceSource", "An HC-SR04 distance source: (t_ns) -> Echo | None.")
      .def("at", &DistanceSource::at, pyb::arg("t_ns"))
      .def("__call__", &DistanceSource::at, pyb::arg("t_ns"));

  pyb::class_<StepsProfileSource, DistanceSource>(m, "StepsProfileSource",
                                                  "ProfileSource(profiles.steps(points, before))")
      .def(pyb::init<std::vector<StepsProfileSource::Point>, std::optional<double>>(), pyb::arg("points"),
           pyb::arg("before") = pyb::none())
      .def("cm_at", &StepsProfileSource::cm_at, pyb::arg("t_s"));

  pyb::class_<NoSource, DistanceSource>(m, "NoSource", "ProfileSource(profiles.constant(None))").def(pyb::init<>());

  pyb::class_<PyCallableSource, DistanceSource>(m, "PyCallableSource",
                                                "A Python callable (t_ns) -> Echo | float | None")
      .def(pyb::init<const pyb::object&>(), pyb::arg("fn"));

  pyb::class_<HcSr04>(m, "HcSr04", "models/hcsr04.py HcSr04 (no tap: read last_ping)")
      .def(pyb::init([](pyb::object src, double temperature_c, double noise_std_us, double echo_delay_us,
                        int64_t no_echo_ns, double min_range_m, double max_range_m, double min_trigger_us,
                        uint64_t seed, std::string name) {
             auto s = source_from_py(src, name);
             auto* dev = new HcSr04(s.first, temperature_c, noise_std_us, echo_delay_us, no_echo_ns, min_range_m,
                                    max_range_m, min_trigger_us, seed, name);
             dev->set_source(s.first, s.second);
             return dev;
           }),
           pyb::arg("distance_source"), pyb::arg("temperature_c") = 20.0, pyb::arg("noise_std_us") = 0.0,
           pyb::arg("echo_delay_us") = 460.0, pyb::arg("no_echo_ns") = 38000000, pyb::arg("min_range_m") = 0.02,
           pyb::arg("max_range_m") = 4.0, pyb::arg("min_trigger_us") = 10.0, pyb::arg("seed") = 0,
           pyb::arg("name") = "hcsr04")
      .def(
          "on_trig_edges",
          [](HcSr04& s, pyb::handle edges) {
            return bindutil::edges_to_py(s.on_trig_edges(bindutil::edges_from_py(edges)));
          },
          pyb::arg("edges"))
      .def("round_trip_ns", &HcSr04::round_trip_ns, pyb::arg("distance_m"))
      .def("busy", &HcSr04::busy, pyb::arg("t_ns"))
      .def_property_readonly("speed_mps", &HcSr04::speed_mps)
      .def_property_readonly("counters", [](const HcSr04& s) { return hcsr04_counters(s.counters()); })
      .def_property_readonly("last_ping", [](const HcSr04& s) { return ping_to_py(s.last_ping()); })
      .def_property_readonly("name", &HcSr04::name)
      .def_property_readonly("temperature_c", &HcSr04::temperature_c)
      .def_property_readonly("noise_std_us", &HcSr04::noise_std_us)
      .def_property_readonly("echo_delay_ns", &HcSr04::echo_delay_ns)
      .def_property_readonly("no_echo_ns", &HcSr04::no_echo_ns)
      .def_property_readonly("min_range_m", &HcSr04::min_range_m)
      .def_property_readonly("max_range_m", &HcSr04::max_range_m)
      .def_property_readonly("min_trigger_ns", &HcSr04::min_trigger_ns)
      .def_property_readonly("busy_until_ns", &HcSr04::busy_until_ns);

  m.def("_bench_hcsr04", &bench_hcsr04, pyb::arg("calls"));
}

}  // namespace kernel
}  // namespace rtod
