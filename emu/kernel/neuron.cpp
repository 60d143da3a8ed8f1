// neuron.cpp - the host's reference neuron, N ticks in one call (its injector's
// schedule included).
//
// An exact port of the tick of host/rtod_host/snn/reference.py (the fixed
// s16.15 closure and the float64 one): the lockstep scheduler runs the
// host's idle ticks in bulk (cosim.py), and in Python they cost ~1 us each.
// The host package does not import the emulator: the scheduler hands this
// function to the backend (ReferenceBackend.set_accelerator). Python's ints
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

// The host's live injector fires on a fixed schedule while no ToF arrives
// (encoder.py): with inj_first >= 0, tick offsets inj_first, inj_first +
// inj_period, ... of the run inject one spike each before their update, as
// HostStack.tick does (injector.tick, backend.inject, backend.step), so the
// scheduler runs the host across its injections in one call and can predict
// its next output spike (a run on a copy of the ring, its state dropped).
//
// state: (t, V, I, rt, Vq or None); ring: the Python list (changed in place);
// returns (t, V, I, rt, Vq, hit offset or -1, [V before each tick], [I after its input])
py::tuple fixed_run(py::tuple consts, py::tuple state, py::list ring, int64_t n, bool record, int64_t inj_first,
                    int64_t inj_period) {
  const int64_t R = consts[0].cast<int64_t>(), eTC = consts[1].cast<int64_t>(), dec = consts[2].cast<int64_t>(),
                init = consts[3].cast<int64_t>(), v_rest = consts[4].cast<int64_t>(),
                v_reset = consts[5].cast<int64_t>(), v_th = consts[6].cast<int64_t>(),
                i_off = consts[7].cast<int64_t>(), T_ref = consts[8].cast<int64_t>();
  const int shift = consts[9].cast<int>();
  const int64_t LV = consts[10].cast<int64_t>(), LI = consts[11].cast<int64_t>(), mask = consts[12].cast<int64_t>();
  const int64_t w_units = consts[13].cast<int64_t>(), delay = consts[14].cast<int64_t>();
  const int64_t W = 0x80000000LL, M = 0xFFFFFFFFLL;
  int64_t t = state[0].cast<int64_t>(), V = state[1].cast<int64_t>(), I = state[2].cast<int64_t>(),
          rt = state[3].cast<int64_t>();
  bool has_vq = !state[4].is_none();
  int64_t Vq = has_vq ? state[4].cast<int64_t>() : 0;
  std::vector<int64_t> rg(ring.size());
  for (size_t i = 0; i < rg.size(); i++) rg[i] = ring[i].cast<int64_t>();
  std::vector<int64_t> vs, gs;
  if (record) {
    vs.reserve((size_t)n);
    gs.reserve((size_t)n);
  }
  int64_t hit = -1;
  // a spike: reset, refractory, the current's decay of the tick (returns true)
  auto fire = [&](int64_t i) {
    V = v_reset;
    rt = T_ref;
    I = shr((__int128)I * dec, 32);
    hit = i;
    return true;
  };
  int64_t inj = inj_first >= 0 ? inj_first : n;
  for (int64_t i = 0; i < n; i++) {
    if (i == inj) {   // reference.py inject(): the slot of t + delay, saturating
      const size_t s = (size_t)((t + delay) & mask);
      const int64_t y = rg[s] + w_units;
      rg[s] = y < 0xFFFF ? y : 0xFFFF;
      inj += inj_period;
    }
    int64_t k = t & mask;
    int64_t x = rg[(size_t)k];
    if (x) {
      rg[(size_t)k] = 0;
      I += shr((__int128)(x << shift) * init, 32);
      if (I >= W) I = ((I + W) & M) - W;
    }
    if (record) {
      vs.push_back(V);
      gs.push_back(I);
    }
    t += 1;
    if (rt <= 0) {
      if (I == 0 && has_vq && V == Vq) continue;   // quiescent
      int64_t V0 = V;
      if (-LI < I && I < LI && -LV < V && V < LV) {
        int64_t alpha = shr((__int128)(I + i_off) * R, 15) + v_rest;
        V = alpha - shr((__int128)eTC * (alpha - V), 15);
      } else {
        int64_t inp = wrap32(I + i_off);
        int64_t alpha = wrap32(shr((__int128)inp * R, 15) + v_rest);
        V = wrap32(alpha - shr((__int128)eTC * wrap32(alpha - V), 15));
      }
      if (V >= v_th && fire(i)) break;
      if (I == 0) {
        if (V == V0) {
          Vq = V;
          has_vq = true;
        }
      } else {
        I = shr((__int128)I * dec, 32);
      }
      continue;
    }
    rt -= 1;
    if (V >= v_th && fire(i)) break;
    I = shr((__int128)I * dec, 32);
  }
  for (size_t i = 0; i < rg.size(); i++) ring[i] = rg[i];
  return py::make_tuple(t, V, I, rt, has_vq ? py::object(py::int_(Vq)) : py::object(py::none()), hit, vs, gs);
}

py::tuple float_run(py::tuple consts, py::tuple state, py::list ring, int64_t n, bool record, int64_t inj_first,
                    int64_t inj_period) {
  const double R = consts[0].cast<double>(), eTC = consts[1].cast<double>(), dec = consts[2].cast<double>(),
               init = consts[3].cast<double>(), v_rest = consts[4].cast<double>(),
               v_reset = consts[5].cast<double>(), v_th = consts[6].cast<double>(),
               i_off = consts[7].cast<double>();
  const int64_t T_ref = consts[8].cast<int64_t>(), mask = consts[9].cast<int64_t>();
  const double w = consts[10].cast<double>();
  const int64_t delay = consts[11].cast<int64_t>();
  int64_t t = state[0].cast<int64_t>(), rt = state[3].cast<int64_t>();
  double V = state[1].cast<double>(), I = state[2].cast<double>();
  std::vector<double> rg(ring.size());
  for (size_t i = 0; i < rg.size(); i++) rg[i] = ring[i].cast<double>();
  std::vector<double> vs, gs;
  int64_t hit = -1;
  int64_t inj = inj_first >= 0 ? inj_first : n;
  for (int64_t i = 0; i < n; i++) {
    if (i == inj) {
      rg[(size_t)((t + delay) & mask)] += w;
      inj += inj_period;
    }
    int64_t k = t & mask;
    double x = rg[(size_t)k];
    if (x != 0.0) {
      rg[(size_t)k] = 0.0;
      I += x * init;
    }
    if (record) {
      vs.push_back(V);
      gs.push_back(I);
    }
    t += 1;
    if (rt <= 0) {
      double alpha = (I + i_off) * R + v_rest;
      V = alpha - eTC * (alpha - V);
    } else {
      rt -= 1;
    }
    I *= dec;
    if (V >= v_th) {
      V = v_reset;
      rt = T_ref;
      hit = i;
      break;
    }
  }
  for (size_t i = 0; i < rg.size(); i++) ring[i] = rg[i];
  return py::make_tuple(t, V, I, rt, py::none(), hit, vs, gs);
}

}  // namespace

void bind_neuron(py::module_& m) {
  m.def("fixed_neuron_run", &fixed_run, py::arg("consts"), py::arg("state"), py::arg("ring"), py::arg("n"),
        py::arg("record"), py::arg("inj_first") = -1, py::arg("inj_period") = 1,
        "n ticks of the reference backend's fixed-point neuron (reference.py), injecting at tick offsets "
        "inj_first + k inj_period (none: -1), stopping at the first spike: (t, V, I, rt, Vq, hit or -1, vs, gs).");
  m.def("float_neuron_run", &float_run, py::arg("consts"), py::arg("state"), py::arg("ring"), py::arg("n"),
        py::arg("record"), py::arg("inj_first") = -1, py::arg("inj_period") = 1, "The same for the float64 mode.");
}

}  // namespace kernel
}  // namespace rtod
