// neuron.h - the host's reference neurons in C++ (an exact port of the
// tick of host/rtod_host/snn/reference.py, the fixed s16.15 closure and the
// float64 one): the native tick loop the host's backends call
// (fixed_neuron_run / float_neuron_run, neuron.cpp) and the host's neurons
// as the kernel's robot run holds them (NeuronBank: host_beats.h). Python's
// ints are exact; the products here are taken in 128 bits, then the same
// floor shifts and 32-bit wraps as the Python code.
#pragma once

#include <stdint.h>

#include <string>
#include <utility>
#include <vector>

namespace pybind11 {
class tuple;
class list;
}  // namespace pybind11

namespace rtod {
namespace kernel {

inline int64_t shr(__int128 x, int s) { return (int64_t)(x >> s); }   // floor, as Python's >>

inline int64_t wrap32(int64_t x) {   // ((x + W) & M) - W
  const int64_t W = 0x80000000LL, M = 0xFFFFFFFFLL;
  return ((x + W) & M) - W;
}

// The host's live injectors fire on fixed schedules while no ToF arrives
// (encoder.py): neuron j injects one spike before its update at the run's
// tick offsets next, next + period, ... (next >= the run's length: none), as
// HostStack.tick does (injector.tick, backend.inject, backend.step). The
// neurons are independent (one per sonar: the network replicated per
// sensor, rtod_host/snn/bank.py; the reference backend is the case of one):
// each tick updates them all in index order, and a run stops after the
// first tick in which any of them spikes.
struct Schedule {
  int64_t next, period;
};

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

// n ticks of the neurons from t: the offset of the tick in which any spiked
// (the run stops after it; `fired`: those neurons) or -1; record: neuron
// 0's V before each tick and I after its input
template <typename C, typename N, typename R>
int64_t run_ticks(const C& c, std::vector<N>& ns, std::vector<Schedule>& sch, int64_t& t, int64_t n, bool record,
                  std::vector<R>& vs, std::vector<R>& gs, std::vector<int64_t>& fired) {
  fired.clear();
  if (record && vs.empty()) {   // (a tracked follow appends run after run: push_back's growth)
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
    if (!fired.empty()) return i;
  }
  return -1;
}

// The host's neurons of one backend (ReferenceBackend: one; ReferenceBank:
// one per sonar), in either mode, with their rings: what the kernel's run
// of the host's ticks computes (host_beats.h), the same ticks as the native
// tick loop. t: the next tick to compute.
class NeuronBank {
 public:
  bool fixed = true;
  FixedConsts fc{};
  FloatConsts dc{};
  std::vector<FixedNeuron> fn;
  std::vector<FloatNeuron> dn;
  int64_t t = 0;
  size_t size() const { return fixed ? fn.size() : dn.size(); }
  // up to n ticks from t, neuron j injecting at the run's tick offsets
  // sch[j].next + k sch[j].period (advanced past the ticks run); stops after
  // the first tick in which any neuron spikes: its offset, the neurons that
  // spiked then in `fired` (index order); -1: none did (all n ticks ran)
  int64_t run(int64_t n, std::vector<Schedule>& sch, std::vector<int64_t>& fired);
  // the same, neuron 0's V (before each update) and I (after its input)
  // appended per tick to vi/gi (fixed) or vd/gd (float64), as the backends record them
  int64_t run_recorded(int64_t n, std::vector<Schedule>& sch, std::vector<int64_t>& fired, std::vector<int64_t>& vi,
                       std::vector<int64_t>& gi, std::vector<double>& vd, std::vector<double>& gd);
};

// A bank from the native tick loop's arguments (mode "fixed" or "float64";
// the backend's constants, [(t, V, I, rt, Vq or None)], rings): its state now
NeuronBank neuron_bank(const std::string& mode, const pybind11::tuple& consts, const pybind11::list& states,
                       const pybind11::list& rings);

}  // namespace kernel
}  // namespace rtod
