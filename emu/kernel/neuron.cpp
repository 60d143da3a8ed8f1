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
#include "neuron.h"

namespace py = pybind11;

namespace rtod {
namespace kernel {

namespace {

// The native tick loop (neuron.h), called by the host's backends with
// their injectors' schedules (first_j, period_j; first_j < 0: none), so the
// scheduler runs the host across its injections in one call and can predict
// its next output spike (a run on a copy of the rings, its state dropped).
//
// states: [(t, V, I, rt, Vq or None)] (one t for all); rings: the Python lists
// (changed in place); schedules: [(first, period)]; record: neuron 0's V before
// each tick and I after its input. Returns ([state], hit offset or -1,
// [neurons that spiked in the hit tick], [V], [I]).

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

// a recording as a Python list, or (raw) as its bytes in machine order (an
// array.array('q' / 'd') takes them in one copy: reference.py records
// every tick of a run, and a list's int objects cost more than the ticks)
template <typename R>
py::object recorded(const std::vector<R>& v, bool raw) {
  if (raw) return py::bytes(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(R));
  return py::cast(v);
}

FixedConsts fixed_consts(const py::tuple& consts) {
  return FixedConsts{consts[0].cast<int64_t>(), consts[1].cast<int64_t>(), consts[2].cast<int64_t>(),
                     consts[3].cast<int64_t>(), consts[4].cast<int64_t>(), consts[5].cast<int64_t>(),
                     consts[6].cast<int64_t>(), consts[7].cast<int64_t>(), consts[8].cast<int64_t>(),
                     consts[9].cast<int>(),     consts[10].cast<int64_t>(), consts[11].cast<int64_t>(),
                     consts[12].cast<int64_t>(), consts[13].cast<int64_t>(), consts[14].cast<int64_t>()};
}

FloatConsts float_consts(const py::tuple& consts) {
  return FloatConsts{consts[0].cast<double>(), consts[1].cast<double>(), consts[2].cast<double>(),
                     consts[3].cast<double>(), consts[4].cast<double>(), consts[5].cast<double>(),
                     consts[6].cast<double>(), consts[7].cast<double>(), consts[8].cast<int64_t>(),
                     consts[9].cast<int64_t>(), consts[10].cast<double>(), consts[11].cast<int64_t>()};
}

std::vector<FixedNeuron> fixed_neurons(const py::list& states, const py::list& rings) {
  if (rings.size() != states.size()) throw py::value_error("neuron run: one ring per neuron");
  std::vector<FixedNeuron> ns;
  for (size_t j = 0; j < states.size(); j++) {
    auto s = states[j].cast<py::tuple>();
    const bool has_vq = !s[4].is_none();
    ns.push_back({s[1].cast<int64_t>(), s[2].cast<int64_t>(), s[3].cast<int64_t>(),
                  has_vq ? s[4].cast<int64_t>() : 0, has_vq, ring_of<int64_t>(rings[j])});
  }
  return ns;
}

std::vector<FloatNeuron> float_neurons(const py::list& states, const py::list& rings) {
  if (rings.size() != states.size()) throw py::value_error("neuron run: one ring per neuron");
  std::vector<FloatNeuron> ns;
  for (size_t j = 0; j < states.size(); j++) {
    auto s = states[j].cast<py::tuple>();
    ns.push_back({s[1].cast<double>(), s[2].cast<double>(), s[3].cast<int64_t>(), ring_of<double>(rings[j])});
  }
  return ns;
}

py::object vq_of(const FixedNeuron& u) { return u.has_vq ? py::object(py::int_(u.Vq)) : py::object(py::none()); }
py::object vq_of(const FloatNeuron&) { return py::none(); }

// one run of a bank of neurons for Python: its states and rings in and out,
// the tick of the first spike, the spikes, the recordings
template <typename Rec, typename Consts, typename Neuron>
py::tuple bank_run(Consts (*consts_of)(const py::tuple&),
                   std::vector<Neuron> (*neurons_of)(const py::list&, const py::list&), py::tuple consts,
                   py::list states, py::list rings, int64_t n, bool record, py::list schedules, bool raw) {
  const Consts c = consts_of(consts);
  int64_t t = common_t(states);
  auto sch = schedules_of(schedules, states.size(), n);
  std::vector<Neuron> ns = neurons_of(states, rings);
  std::vector<Rec> vs, gs;
  std::vector<int64_t> fired;
  const int64_t hit = run_ticks(c, ns, sch, t, n, record, vs, gs, fired);
  py::list out;
  for (size_t j = 0; j < ns.size(); j++) {
    const Neuron& u = ns[j];
    put_ring(rings[j], u.rg);
    out.append(py::make_tuple(t, u.V, u.I, u.rt, vq_of(u)));
  }
  return py::make_tuple(out, hit, fired, recorded(vs, raw), recorded(gs, raw));
}

py::tuple fixed_run(py::tuple consts, py::list states, py::list rings, int64_t n, bool record, py::list schedules,
                    bool raw) {
  return bank_run<int64_t>(fixed_consts, fixed_neurons, consts, states, rings, n, record, schedules, raw);
}

py::tuple float_run(py::tuple consts, py::list states, py::list rings, int64_t n, bool record, py::list schedules,
                    bool raw) {
  return bank_run<double>(float_consts, float_neurons, consts, states, rings, n, record, schedules, raw);
}

}  // namespace

NeuronBank neuron_bank(const std::string& mode, const py::tuple& consts, const py::list& states,
                       const py::list& rings) {
  NeuronBank b;
  b.t = common_t(states);
  if (mode == "fixed") {
    b.fc = fixed_consts(consts);
    b.fn = fixed_neurons(states, rings);
  } else if (mode == "float64") {
    b.fixed = false;
    b.dc = float_consts(consts);
    b.dn = float_neurons(states, rings);
  } else {
    throw py::value_error("neuron bank: mode fixed or float64, not " + mode);
  }
  return b;
}

int64_t NeuronBank::run(int64_t n, std::vector<Schedule>& sch, std::vector<int64_t>& fired) {
  if (fixed) {
    std::vector<int64_t> none;
    return run_ticks(fc, fn, sch, t, n, false, none, none, fired);
  }
  std::vector<double> none;
  return run_ticks(dc, dn, sch, t, n, false, none, none, fired);
}

int64_t NeuronBank::run_recorded(int64_t n, std::vector<Schedule>& sch, std::vector<int64_t>& fired,
                                 std::vector<int64_t>& vi, std::vector<int64_t>& gi, std::vector<double>& vd,
                                 std::vector<double>& gd) {
  if (fixed) return run_ticks(fc, fn, sch, t, n, true, vi, gi, fired);
  return run_ticks(dc, dn, sch, t, n, true, vd, gd, fired);
}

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
