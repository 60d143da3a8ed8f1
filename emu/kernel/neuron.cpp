// neuron.cpp - the host's reference neurons, N ticks in one call (their
// injectors' schedules included).
//
// An exact port of the tick of host/rtod_host/snn/reference.py (the fixed
// s16.15 closure and the float64 one): the lockstep scheduler runs the
// host's idle ticks in bulk (cosim.py), and in Python they cost ~1 us each.
// The host package does not import the emulator: the scheduler hands this
// function to the backend (ReferenceBackend / ReferenceBank.set_accelerator). Python's ints
// are exact; the products here are taken in 128 bits, then the same floor
// shifts and 32-bit wraps as the Python code.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <vector>

#include "kernel.h"

namespace py = pybind11;

namespace rtod {
namespace kernel {

namespace {

inline int64_t shr(__int128 x, int s) { return (int64_t)(x >> s); }   // floor, as Python's >>

inline int64_t wrap32(int64_t x) {   // ((x + W) & M) - W
  const int64_t W = 0x80000000LL, M = 0xFFFFFFFFLL;
  return ((x + W) & M) - W;
}

// The host's live injectors fire on fixed schedules while no ToF arrives
// (encoder.py): each neuron j has its own (first_j, period_j) (first_j < 0:
// none); tick offsets first_j, first_j + period_j, ... of the run inject one
// spike into neuron j before its update, as HostStack.tick does (injector.tick,
// backend.inject, backend.step), so the scheduler runs the host across its
// injections in one call and can predict its next output spike (a run on a
// copy of the rings, its state dropped). The neurons are independent (one per
// sonar: the network replicated per sensor, rtod_host/snn/bank.py; the
// reference backend is the case of one): each tick updates them all in index
// order, and the run stops after the first tick in which any of them spikes.
//
// states: [(t, V, I, rt, Vq or None)] (one t for all); rings: the Python lists
// (changed in place); schedules: [(first, period)]; record: neuron 0's V before
// each tick and I after its input. Returns ([state], hit offset or -1,
// [neurons that spiked in the hit tick], [V], [I]).

struct Schedule {
  int64_t next, period;
};

std::vector<Schedule> schedules_of(const py::list& schedules, size_t n_neurons, int64_t n) {
  if (schedules.size() != n_neurons)
    throw py::value_error("neuron run: " + std::to_string(schedules.size()) + " schedules for " +
                          std::to_string(n_neurons) + " neurons");
  std::vector<Schedule> out;
  for (auto s : schedules) {
    auto t = s.cast<py::tuple>();
    const int64_t first = t[0].cast<int64_t>(), period = t[1].cast<int64_t>();
    if (first >= 0 && period < 1) throw py::value_error("neuron run: an injector period must be >= 1");
    out.push_back({first >= 0 ? first : n, period});
  }
  return out;
}

int64_t common_t(const py::list& states) {
  if (states.size() == 0) throw py::value_error("neuron run: no neurons");
  const int64_t t = states[0].cast<py::tuple>()[0].cast<int64_t>();
  for (auto s : states)
    if (s.cast<py::tuple>()[0].cast<int64_t>() != t) throw py::value_error("neuron run: neurons at different ticks");
  return t;
}

template <typename V>
std::vector<V> ring_of(const py::handle& ring) {
  auto l = ring.cast<py::list>();
  std::vector<V> r(l.size());
  for (size_t i = 0; i < r.size(); i++) r[i] = l[i].cast<V>();
  return r;
}

template <typename V>
void put_ring(const py::handle& ring, const std::vector<V>& r) {
  auto l = ring.cast<py::list>();
  for (size_t i = 0; i < r.size(); i++) l[i] = r[i];
}

struct FixedConsts {
  int64_t R, eTC, dec, init, v_rest, v_reset, v_th, i_off, T_ref;
  int shift;
  int64_t LV, LI, mask, w_units, delay;
};

// reference.py's fixed step, one neuron, one tick (the input already taken)
struct FixedNeuron {
  int64_t V, I, rt, Vq;
  bool has_vq;
  std::vector<int64_t> rg;

  void inject(const FixedConsts& c, int64_t t) {   // reference.py inject(): slot t + delay, saturating
    const size_t s = (size_t)((t + c.delay) & c.mask);
    const int64_t y = rg[s] + c.w_units;
    rg[s] = y < 0xFFFF ? y : 0xFFFF;
  }
  void input(const FixedConsts& c, int64_t t) {
    const int64_t W = 0x80000000LL, M = 0xFFFFFFFFLL;
    const size_t k = (size_t)(t & c.mask);
    const int64_t x = rg[k];
    if (x) {
      rg[k] = 0;
      I += shr((__int128)(x << c.shift) * c.init, 32);
      if (I >= W) I = ((I + W) & M) - W;
    }
  }
  // a spike: reset, refractory, the current's decay of the tick
  bool fire(const FixedConsts& c) {
    V = c.v_reset;
    rt = c.T_ref;
    I = shr((__int128)I * c.dec, 32);
    return true;
  }
  bool update(const FixedConsts& c) {   // true: it spiked
    if (rt <= 0) {
      if (I == 0 && has_vq && V == Vq) return false;   // quiescent
      const int64_t V0 = V;
      if (-c.LI < I && I < c.LI && -c.LV < V && V < c.LV) {
        const int64_t alpha = shr((__int128)(I + c.i_off) * c.R, 15) + c.v_rest;
        V = alpha - shr((__int128)c.eTC * (alpha - V), 15);
      } else {
        const int64_t inp = wrap32(I + c.i_off);
        const int64_t alpha = wrap32(shr((__int128)inp * c.R, 15) + c.v_rest);
        V = wrap32(alpha - shr((__int128)c.eTC * wrap32(alpha - V), 15));
      }
      if (V >= c.v_th) return fire(c);
      if (I == 0) {
        if (V == V0) {
          Vq = V;
          has_vq = true;
        }
      } else {
        I = shr((__int128)I * c.dec, 32);
      }
      return false;
    }
    rt -= 1;
    if (V >= c.v_th) return fire(c);
    I = shr((__int128)I * c.dec, 32);
    return false;
  }
};

struct FloatConsts {
  double R, eTC, dec, init, v_rest, v_reset, v_th, i_off;
  int64_t T_ref, mask;
  double w;
  int64_t delay;
};

// reference.py's float64 step, one neuron, one tick (the input already taken)
struct FloatNeuron {
  double V, I;
  int64_t rt;
  std::vector<double> rg;

  void inject(const FloatConsts& c, int64_t t) { rg[(size_t)((t + c.delay) & c.mask)] += c.w; }
  void input(const FloatConsts& c, int64_t t) {
    const size_t k = (size_t)(t & c.mask);
    const double x = rg[k];
    if (x != 0.0) {
      rg[k] = 0.0;
      I += x * c.init;
    }
  }
  bool update(const FloatConsts& c) {
    if (rt <= 0) {
      const double alpha = (I + c.i_off) * c.R + c.v_rest;
      V = alpha - c.eTC * (alpha - V);
    } else {
      rt -= 1;
    }
    I *= c.dec;
    if (V >= c.v_th) {
      V = c.v_reset;
      rt = c.T_ref;
      return true;
    }
    return false;
  }
};

// n ticks of the neurons: (hit offset or -1, the neurons that spiked then)
template <typename C, typename N, typename R>
std::pair<int64_t, std::vector<int64_t>> run_ticks(const C& c, std::vector<N>& ns, std::vector<Schedule>& sch,
                                                   int64_t& t, int64_t n, bool record, std::vector<R>& vs,
                                                   std::vector<R>& gs) {
  std::vector<int64_t> fired;
  if (record) {
    vs.reserve((size_t)n);
    gs.reserve((size_t)n);
  }
  for (int64_t i = 0; i < n; i++) {
    for (size_t j = 0; j < ns.size(); j++) {
      N& u = ns[j];
      if (i == sch[j].next) {
        u.inject(c, t);
        sch[j].next += sch[j].period;
      }
      u.input(c, t);
      if (record && j == 0) {
        vs.push_back((R)u.V);
        gs.push_back((R)u.I);
      }
      if (u.update(c)) fired.push_back((int64_t)j);
    }
    t += 1;
    if (!fired.empty()) return {i, fired};
  }
  return {-1, fired};
}

// a recording as a Python list, or (raw) as its bytes in machine order (an
// array.array('q' / 'd') takes them in one copy: reference.py records
// every tick of a run, and a list's int objects cost more than the ticks)
template <typename R>
py::object recorded(const std::vector<R>& v, bool raw) {
  if (raw) return py::bytes(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(R));
  return py::cast(v);
}

py::tuple fixed_run(py::tuple consts, py::list states, py::list rings, int64_t n, bool record, py::list schedules,
                    bool raw) {
  FixedConsts c{consts[0].cast<int64_t>(), consts[1].cast<int64_t>(), consts[2].cast<int64_t>(),
                consts[3].cast<int64_t>(), consts[4].cast<int64_t>(), consts[5].cast<int64_t>(),
                consts[6].cast<int64_t>(), consts[7].cast<int64_t>(), consts[8].cast<int64_t>(),
                consts[9].cast<int>(),     consts[10].cast<int64_t>(), consts[11].cast<int64_t>(),
                consts[12].cast<int64_t>(), consts[13].cast<int64_t>(), consts[14].cast<int64_t>()};
  if (rings.size() != states.size()) throw py::value_error("neuron run: one ring per neuron");
  int64_t t = common_t(states);
  auto sch = schedules_of(schedules, states.size(), n);
  std::vector<FixedNeuron> ns;
  for (size_t j = 0; j < states.size(); j++) {
    auto s = states[j].cast<py::tuple>();
    const bool has_vq = !s[4].is_none();
    ns.push_back({s[1].cast<int64_t>(), s[2].cast<int64_t>(), s[3].cast<int64_t>(),
                  has_vq ? s[4].cast<int64_t>() : 0, has_vq, ring_of<int64_t>(rings[j])});
  }
  std::vector<int64_t> vs, gs;
  auto hit = run_ticks(c, ns, sch, t, n, record, vs, gs);
  py::list out;
  for (size_t j = 0; j < ns.size(); j++) {
    const FixedNeuron& u = ns[j];
    put_ring(rings[j], u.rg);
    out.append(py::make_tuple(t, u.V, u.I, u.rt, u.has_vq ? py::object(py::int_(u.Vq)) : py::object(py::none())));
  }
  return py::make_tuple(out, hit.first, hit.second, recorded(vs, raw), recorded(gs, raw));
}

py::tuple float_run(py::tuple consts, py::list states, py::list rings, int64_t n, bool record, py::list schedules,
                    bool raw) {
  FloatConsts c{consts[0].cast<double>(), consts[1].cast<double>(), consts[2].cast<double>(),
                consts[3].cast<double>(), consts[4].cast<double>(), consts[5].cast<double>(),
                consts[6].cast<double>(), consts[7].cast<double>(), consts[8].cast<int64_t>(),
                consts[9].cast<int64_t>(), consts[10].cast<double>(), consts[11].cast<int64_t>()};
  if (rings.size() != states.size()) throw py::value_error("neuron run: one ring per neuron");
  int64_t t = common_t(states);
  auto sch = schedules_of(schedules, states.size(), n);
  std::vector<FloatNeuron> ns;
  for (size_t j = 0; j < states.size(); j++) {
    auto s = states[j].cast<py::tuple>();
    ns.push_back({s[1].cast<double>(), s[2].cast<double>(), s[3].cast<int64_t>(), ring_of<double>(rings[j])});
  }
  std::vector<double> vs, gs;
  auto hit = run_ticks(c, ns, sch, t, n, record, vs, gs);
  py::list out;
  for (size_t j = 0; j < ns.size(); j++) {
    const FloatNeuron& u = ns[j];
    put_ring(rings[j], u.rg);
    out.append(py::make_tuple(t, u.V, u.I, u.rt, py::none()));
  }
  return py::make_tuple(out, hit.first, hit.second, recorded(vs, raw), recorded(gs, raw));
}

}  // namespace

void bind_neuron(py::module_& m) {
  m.def("fixed_neuron_run", &fixed_run, py::arg("consts"), py::arg("states"), py::arg("rings"), py::arg("n"),
        py::arg("record"), py::arg("schedules"), py::arg("raw") = false,
        "n ticks of independent reference fixed-point neurons (reference.py), neuron j injecting at tick offsets "
        "first_j + k period_j (none: first_j = -1), stopping after the first tick in which any spikes: "
        "([(t, V, I, rt, Vq)], hit or -1, [spiked], vs, gs) (vs, gs: neuron 0's recording; raw: as the bytes of int64 values).");
  m.def("float_neuron_run", &float_run, py::arg("consts"), py::arg("states"), py::arg("rings"), py::arg("n"),
        py::arg("record"), py::arg("schedules"), py::arg("raw") = false,
        "The same for the float64 mode (raw: float64 values).");
}

}  // namespace kernel
}  // namespace rtod
