// echo_replay.cpp - EchoReplay (echo_replay.h) and its Python binding.
// pybind11 before the kernel headers (their forward declarations of
// pybind11 classes must not come first: visibility warnings)
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "echo_replay.h"

#include <algorithm>
#include <stdexcept>

namespace rtod {
namespace kernel {

EchoReplay::EchoReplay(std::vector<RecordedPing> pings, int64_t trig_tolerance_ns, std::string name)
    : name_(std::move(name)), tol_(trig_tolerance_ns) {
  if (tol_ < 0) throw std::invalid_argument(name_ + ": trig_tolerance_ns must be >= 0");
  int64_t top = -1;
  for (const auto& p : pings) {
    if (p.index < 0) throw std::invalid_argument(name_ + ": a ping index must be >= 0");
    if (p.delay_ns < 0 || p.width_ns <= 0)
      throw std::invalid_argument(name_ + ": ping " + std::to_string(p.index) + " needs delay >= 0 and width > 0");
    top = std::max(top, p.index);
  }
  by_index_.assign((size_t)(top + 1), RecordedPing{-1, 0, 0, 0});
  for (const auto& p : pings) {
    if (by_index_[(size_t)p.index].index >= 0)
      throw std::invalid_argument(name_ + ": ping " + std::to_string(p.index) + " recorded twice");
    by_index_[(size_t)p.index] = p;
  }
}

std::vector<RecordedPing> recorded_pings(const std::vector<PingTuple>& pings) {
  std::vector<RecordedPing> v;
  v.reserve(pings.size());
  for (const auto& [i, t, d, w] : pings) v.push_back(RecordedPing{i, t, d, w});
  return v;
}

void EchoReplay::on_trig_edges(const Edge* edges, size_t n, std::vector<Edge>& out) {
  EchoReplayCounters& c = counters_;
  for (size_t i = 0; i < n; i++) {
    const int64_t t = edges[i].t;
    const int lvl = edges[i].level ? 1 : 0;
    if (lvl == trig_level_) continue;
    trig_level_ = lvl;
    if (lvl) {
      has_rise_ = true;
      rise_ = t;
      continue;
    }
    const bool had = has_rise_;
    has_rise_ = false;
    if (!had || t - rise_ < kMinTriggerNs) {
      c.ignored_short_trigger++;
      continue;
    }
    if (t < busy_until_) {
      c.ignored_busy++;
      continue;
    }
    const int64_t k = n_++;
    c.pings++;
    int64_t rise_t, width;
    if (k >= (int64_t)by_index_.size() || by_index_[(size_t)k].index < 0) {
      c.unrecorded++;
      rise_t = t + kEchoDelayNs;
      width = kNoEchoNs;
    } else {
      const RecordedPing& p = by_index_[(size_t)k];
      c.replayed++;
      width = p.width_ns;
      const int64_t off = t > p.trig_fall_ns ? t - p.trig_fall_ns : p.trig_fall_ns - t;
      c.max_trig_offset_ns = std::max(c.max_trig_offset_ns, off);
      if (off > tol_) {
        c.trig_moved++;
        rise_t = t + p.delay_ns;
      } else {
        rise_t = std::max(t + 1, p.trig_fall_ns + p.delay_ns);
      }
    }
    busy_until_ = rise_t + width;
    out.push_back(Edge{rise_t, 1});
    out.push_back(Edge{rise_t + width, 0});
  }
}

namespace pyb = pybind11;

void bind_echo_replay(pyb::module_& m) {
  auto cls = pyb::class_<EchoReplay>(m, "EchoReplay", "tools/rtod_tools/replay/parts.py EchoReplay, in C++");
  cls.attr("NO_ECHO_NS") = EchoReplay::kNoEchoNs;
  cls.attr("ECHO_DELAY_NS") = EchoReplay::kEchoDelayNs;
  cls.attr("MIN_TRIGGER_NS") = EchoReplay::kMinTriggerNs;
  cls
      .def(pyb::init([](const std::vector<PingTuple>& pings, int64_t tol, const std::string& name) {
             return std::make_unique<EchoReplay>(recorded_pings(pings), tol, name);
           }),
           pyb::arg("pings"), pyb::arg("trig_tolerance_ns") = 0, pyb::arg("name") = "echo_replay")
      .def(
          "on_trig_edges",
          [](EchoReplay& e, const std::vector<std::pair<int64_t, int>>& edges) {
            std::vector<Edge> in, out;
            for (const auto& [t, v] : edges) in.push_back(Edge{t, v});
            e.on_trig_edges(in.data(), in.size(), out);
            std::vector<std::pair<int64_t, int>> res;
            for (const Edge& x : out) res.push_back({x.t, x.level});
            return res;
          },
          pyb::arg("edges"))
      .def_property_readonly("counters", [](const EchoReplay& e) {
        const EchoReplayCounters& c = e.counters();
        pyb::dict d;
        d["pings"] = c.pings;
        d["replayed"] = c.replayed;
        d["unrecorded"] = c.unrecorded;
        d["trig_moved"] = c.trig_moved;
        d["max_trig_offset_ns"] = c.max_trig_offset_ns;
        d["ignored_short_trigger"] = c.ignored_short_trigger;
        d["ignored_busy"] = c.ignored_busy;
        return d;
      })
      .def_property_readonly("name", &EchoReplay::name);
}

}  // namespace kernel
}  // namespace rtod
