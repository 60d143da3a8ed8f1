// pynn_kernel.cpp - the tick path of rtod_host.pynn's engine in C++: the
// LIF neuron update with exponential synapses (IF_curr_exp, IF_cond_exp;
// fixed s16.15 and float64) and the static synapses' delivery into the ring
// buffers (CSR rows, any delays).
//
// An exact port of the numpy array path of host/rtod_host/pynn/engine.py
// (NeuronGroup.update with _add_input / _lif_update / _shape, and
// SynapseBlock.deliver with _scatter_add), which stays as the oracle: a test
// runs random networks through both and asserts identical spikes and state
// (host/tests/test_pynn_native.py). Integer products are taken the way
// numpy's int64 arrays take them (wrapping 64-bit multiply, arithmetic
// shifts), then fixed.py's 32-bit wraps. The numpy path skips the wraps
// inside a box where nothing can wrap; here every wrap is always done (a
// wrap of an in-range value is the value, so both give the same bits).
// Floating point as numpy's: IEEE double, each operation rounded, no FMA
// contraction (-ffp-contract=off), the same operand order; float ring
// additions keep numpy's order and its dense (bincount, then one add) vs
// sparse (np.add.at) choice.
//
// The state arrays stay numpy arrays owned by the engine: every call gets
// them and changes them in place (they must be C-contiguous, writeable and
// of the engine's dtype; anything else is an error, never a silent copy).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "rtod_build_id.h"  // generated (firmware/build_id.py): the module's identity

#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define RTOD_HAVE_CALLGRIND 1
#endif

#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;

namespace {

constexpr int64_t RING_MAX = 0xFFFF;  // a ring-buffer slot saturates at 16 bits
constexpr int COND_SHIFT = 10;        // IF_cond_exp: g = state >> 10

inline int64_t wrap32(int64_t x) { return (int64_t)(int32_t)(uint32_t)(uint64_t)x; }
// numpy int64 products wrap modulo 2^64; >> is arithmetic (floor)
inline int64_t mul64(int64_t a, int64_t b) { return (int64_t)((uint64_t)a * (uint64_t)b); }
inline int64_t mul_kk(int64_t a, int64_t b) { return wrap32(mul64(a, b) >> 15); }
inline int64_t mul_ku(int64_t x, int64_t d) { return mul64(x, d) >> 32; }

template <typename T>
T* mutable_ptr(py::array& a, py::ssize_t n, const char* what) {
  if (!py::isinstance<py::array_t<T>>(a) || a.ndim() < 1)
    throw std::invalid_argument(std::string("pynn kernel: ") + what + ": wrong dtype");
  if (!(a.flags() & py::array::c_style) || !a.writeable())
    throw std::invalid_argument(std::string("pynn kernel: ") + what + ": not a writeable C-contiguous array");
  if (n >= 0 && a.size() != n)
    throw std::invalid_argument(std::string("pynn kernel: ") + what + ": size " + std::to_string(a.size()) +
                                ", expected " + std::to_string(n));
  return static_cast<T*>(a.mutable_data());
}

template <typename T>
const T* const_ptr(const py::array& a, py::ssize_t n, const char* what) {
  if (!py::isinstance<py::array_t<T>>(a) || !(a.flags() & py::array::c_style))
    throw std::invalid_argument(std::string("pynn kernel: ") + what + ": wrong dtype or not C-contiguous");
  if (n >= 0 && a.size() != n)
    throw std::invalid_argument(std::string("pynn kernel: ") + what + ": size " + std::to_string(a.size()) +
                                ", expected " + std::to_string(n));
  return static_cast<const T*>(a.data());
}

// A per-neuron parameter: one value for the group, or one per neuron.
template <typename T>
struct Column {
  std::vector<T> v;
  size_t stride = 0;
  T operator[](size_t i) const { return v[i * stride]; }
};

template <typename T>
Column<T> column(const py::array& a, size_t n, const char* what) {
  Column<T> c;
  auto arr = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(a);
  if (!arr) throw std::invalid_argument(std::string("pynn kernel: parameter ") + what);
  size_t m = (size_t)arr.size();
  if (m != 1 && m != n)
    throw std::invalid_argument(std::string("pynn kernel: parameter ") + what + " has " + std::to_string(m) +
                                " values for " + std::to_string(n) + " neurons");
  c.v.assign(arr.data(), arr.data() + m);
  c.stride = m == 1 ? 0 : 1;
  return c;
}

py::array_t<int64_t> index_array(const std::vector<int64_t>& v) {
  py::array_t<int64_t> out((py::ssize_t)v.size());
  if (!v.empty()) std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

// ------------------------------------------------------------------ neurons

// The parameter order of both neuron classes (rtod_host.pynn.native builds it)
enum P { R_, ETC, TREF, VREST, VRESET, VTHRESH, IOFF, INIT_E, INIT_I, DEC_E, DEC_I, EREV_E, EREV_I, NPARAM };
const char* const PNAMES[NPARAM] = {"R",        "exp_TC",   "T_refract", "v_rest",  "v_reset", "v_thresh", "i_offset",
                                    "init_exc", "init_inh", "decay_exc", "decay_inh", "e_rev_E", "e_rev_I"};

// One group of LIF neurons with exponential synapses; T is int64_t (fixed,
// s16.15 raw values, u0.32 decay/init) or double (float64 mode).
template <typename T>
class LifGroup {
 public:
  LifGroup(size_t n, bool cond, bool refractory_possible, const std::vector<py::array>& params)
      : n_(n), cond_(cond), refr_(refractory_possible) {
    if (params.size() != NPARAM) throw std::invalid_argument("pynn kernel: LifGroup needs 13 parameter columns");
    for (int k = 0; k < NPARAM; k++) {
      if (k == TREF)
        tref_ = column<int64_t>(params[k], n, PNAMES[k]);
      else
        p_[k] = column<T>(params[k], n, PNAMES[k]);
    }
    uniform_ = tref_.stride == 0;
    for (int k = 0; k < NPARAM; k++)
      if (k != TREF) uniform_ = uniform_ && p_[k].stride == 0;
  }

  // Step 1 of the tick: ring slot k of each receptor into the synaptic state
  // (only a receptor whose slot holds anything, as the numpy path), slot cleared.
  void input(py::array rings, int64_t k, py::array Ie, py::array Ii, int shift_e, int shift_i) {
    if (rings.ndim() != 3 || rings.shape(0) != 2 || (size_t)rings.shape(2) != n_)
      throw std::invalid_argument("pynn kernel: rings must be (2, L, n)");
    const int64_t L = rings.shape(1);
    if (k < 0 || k >= L) throw std::invalid_argument("pynn kernel: ring slot out of range");
    T* rg = mutable_ptr<T>(rings, -1, "rings");
    T* I[2] = {mutable_ptr<T>(Ie, (py::ssize_t)n_, "Ie"), mutable_ptr<T>(Ii, (py::ssize_t)n_, "Ii")};
    const int shift[2] = {shift_e, shift_i};
    for (int r = 0; r < 2; r++) {
      T* x = rg + ((size_t)r * L + (size_t)k) * n_;
      size_t first = 0;
      while (first < n_ && x[first] == T(0)) first++;
      if (first == n_) continue;
      const Column<T>& init = p_[r == 0 ? INIT_E : INIT_I];
      T* cur = I[r];
      for (size_t i = 0; i < n_; i++) cur[i] = add_input(cur[i], x[i], shift[r], init[i]);
      std::fill(x, x + n_, T(0));
    }
  }

  // Steps 3-5: the update (or refractory countdown), threshold and reset,
  // the synaptic decay. cs: the current sources' sum (or None). Returns the
  // indices that fired, ascending.
  py::array_t<int64_t> update(py::array V, py::array Ie, py::array Ii, py::array rt, py::object cs) {
    State st = state(V, Ie, Ii, rt);
    py::array cs_arr;
    if (!cs.is_none()) {
      cs_arr = cs.cast<py::array>();
      st.cs = const_ptr<T>(cs_arr, (py::ssize_t)n_, "current sources");
    }
    run(st);
    return index_array(fired_);
  }

  // A whole tick without sampling, probe or current sources: input and
  // update in one pass over the neurons.
  py::array_t<int64_t> step(py::array rings, int64_t k, py::array V, py::array Ie, py::array Ii, py::array rt,
                            int shift_e, int shift_i) {
    if (rings.ndim() != 3 || rings.shape(0) != 2 || (size_t)rings.shape(2) != n_)
      throw std::invalid_argument("pynn kernel: rings must be (2, L, n)");
    const int64_t L = rings.shape(1);
    if (k < 0 || k >= L) throw std::invalid_argument("pynn kernel: ring slot out of range");
    T* rg = mutable_ptr<T>(rings, -1, "rings");
    State st = state(V, Ie, Ii, rt);
    T* x[2] = {rg + (size_t)k * n_, rg + ((size_t)L + (size_t)k) * n_};
    for (int r = 0; r < 2; r++) {
      size_t first = 0;
      while (first < n_ && x[r][first] == T(0)) first++;
      if (first < n_) st.x[r] = x[r];  // else: the receptor has no input this tick (nothing is added)
    }
    st.shift[0] = shift_e;
    st.shift[1] = shift_i;
    run(st);
    return index_array(fired_);
  }

  size_t size() const { return n_; }

 private:
  struct State {
    T *v, *ie, *ii;
    int64_t* rt;
    const T* cs = nullptr;
    T* x[2] = {nullptr, nullptr};  // ring slots to take in (and clear), or none
    int shift[2] = {0, 0};
  };
  // one neuron's parameters (loaded once per tick when the group shares them)
  struct Par {
    T R, eTC, v_rest, v_reset, v_thresh, i_off, init_e, init_i, dec_e, dec_i, E_e, E_i;
    int64_t T_ref;
  };

  State state(py::array& V, py::array& Ie, py::array& Ii, py::array& rt) {
    State st;
    st.v = mutable_ptr<T>(V, (py::ssize_t)n_, "V");
    st.ie = mutable_ptr<T>(Ie, (py::ssize_t)n_, "Ie");
    st.ii = mutable_ptr<T>(Ii, (py::ssize_t)n_, "Ii");
    st.rt = mutable_ptr<int64_t>(rt, (py::ssize_t)n_, "rt");
    return st;
  }

  Par par(size_t i) const {
    return Par{p_[R_][i],   p_[ETC][i],   p_[VREST][i], p_[VRESET][i], p_[VTHRESH][i], p_[IOFF][i], p_[INIT_E][i],
               p_[INIT_I][i], p_[DEC_E][i], p_[DEC_I][i], p_[EREV_E][i], p_[EREV_I][i], tref_[i]};
  }

  void run(const State& st) {
    fired_.clear();
    if (uniform_)
      cond_ ? run_<true, true>(st) : run_<true, false>(st);
    else
      cond_ ? run_<false, true>(st) : run_<false, false>(st);
  }

  template <bool UNIFORM, bool COND>
  void run_(const State& st) {
    const Par shared = par(0);
    T *v = st.v, *ie = st.ie, *ii = st.ii, *xe = st.x[0], *xi = st.x[1];
    int64_t* rt = st.rt;
    for (size_t i = 0; i < n_; i++) {
      const Par q = UNIFORM ? shared : par(i);
      T e = ie[i], h = ii[i];
      if (xe) {
        e = add_input(e, xe[i], st.shift[0], q.init_e);
        xe[i] = T(0);
      }
      if (xi) {
        h = add_input(h, xi[i], st.shift[1], q.init_i);
        xi[i] = T(0);
      }
      const T vi = v[i];
      T nv = integrate<COND>(q, vi, e, h, st.cs ? st.cs[i] : T(0), st.cs != nullptr);
      if (refr_ && rt[i] > 0) {
        nv = vi;
        rt[i] -= 1;
      }
      if (nv >= q.v_thresh) {
        nv = q.v_reset;
        if (refr_) rt[i] = q.T_ref;
        fired_.push_back((int64_t)i);
      }
      v[i] = nv;
      ie[i] = decay(e, q.dec_e);
      ii[i] = decay(h, q.dec_i);
    }
  }

  static inline __attribute__((always_inline)) T add_input(T cur, T x, int shift, T init);
  template <bool COND>
  static inline __attribute__((always_inline)) T integrate(const Par& q, T v, T ie, T ii, T cs, bool has_cs);
  static inline __attribute__((always_inline)) T decay(T x, T d);

  size_t n_;
  bool cond_, refr_, uniform_ = true;
  Column<T> p_[NPARAM];
  Column<int64_t> tref_;
  std::vector<int64_t> fired_;
};

// fixed: I = wrap32(I + ((min(slot, 0xFFFF) << shift) * init >> 32))
template <>
inline int64_t LifGroup<int64_t>::add_input(int64_t cur, int64_t x, int shift, int64_t init) {
  int64_t in = (x < RING_MAX ? x : RING_MAX) << shift;
  return wrap32(cur + mul_ku(in, init));
}
template <>
inline double LifGroup<double>::add_input(double cur, double x, int, double init) {
  return cur + x * init;
}

template <>
template <bool COND>
inline int64_t LifGroup<int64_t>::integrate(const Par& q, int64_t v, int64_t ie, int64_t ii, int64_t cs, bool has_cs) {
  int64_t inp;
  if (COND) {
    int64_t exc = mul_kk(ie >> COND_SHIFT, wrap32(q.E_e - v));
    int64_t inh = mul_kk(-(ii >> COND_SHIFT), wrap32(q.E_i - v));
    inp = wrap32(wrap32(exc - inh) + q.i_off);
  } else {
    inp = ie - ii + q.i_off;
  }
  if (has_cs) inp = wrap32(wrap32(inp) + cs);
  inp = wrap32(inp);
  int64_t alpha = wrap32(mul_kk(inp, q.R) + q.v_rest);
  return wrap32(alpha - mul_kk(q.eTC, wrap32(alpha - v)));
}
template <>
template <bool COND>
inline double LifGroup<double>::integrate(const Par& q, double v, double ie, double ii, double cs, bool has_cs) {
  double inp;
  if (COND) {
    double exc = ie * (q.E_e - v);
    double inh = -(ii * (q.E_i - v));
    inp = (exc - inh) + q.i_off;
  } else {
    inp = (ie - ii) + q.i_off;
  }
  if (has_cs) inp = inp + cs;
  double alpha = inp * q.R + q.v_rest;
  return alpha - q.eTC * (alpha - v);
}

template <>
inline int64_t LifGroup<int64_t>::decay(int64_t x, int64_t d) { return mul_ku(x, d); }
template <>
inline double LifGroup<double>::decay(double x, double d) { return x * d; }

// ----------------------------------------------------------------- synapses

// The static synapses of one SynapseBlock: CSR rows by presynaptic index,
// int32 targets, weights (one for the block, or per synapse: int32 ring
// units in fixed mode, float64 in float64 mode), delays in ticks (one for
// the block, or int32 per synapse). The block's own arrays, kept alive
// here, not copied (its weights never change: STDP blocks stay in Python).
class Synapses {
 public:
  Synapses(bool fixed, py::array indptr, py::array target, py::object weight, py::object delay, size_t n_post)
      : fixed_(fixed), indptr_(indptr), target_(target), n_post_(n_post) {
    if (indptr.ndim() != 1 || indptr.size() < 1) throw std::invalid_argument("pynn kernel: indptr is empty");
    n_pre_ = (size_t)indptr.size() - 1;
    ip_ = const_ptr<int64_t>(indptr_, -1, "indptr");
    tgt_ = const_ptr<int32_t>(target_, -1, "target");
    n_syn_ = (size_t)target_.size();
    if (ip_[0] != 0 || (size_t)ip_[n_pre_] != n_syn_)
      throw std::invalid_argument("pynn kernel: indptr does not match the targets");
    for (size_t i = 0; i < n_pre_; i++)
      if (ip_[i + 1] < ip_[i]) throw std::invalid_argument("pynn kernel: indptr is not ascending");
    for (size_t j = 0; j < n_syn_; j++)
      if (tgt_[j] < 0 || (size_t)tgt_[j] >= n_post) throw std::invalid_argument("pynn kernel: a target is out of range");
    // rows whose targets ascend (what the connectors build: connections made
    // per target, then ordered by source) can be delivered a chunk of the
    // ring slot at a time (deliver_chunked)
    ascending_ = true;
    for (size_t i = 0; i < n_pre_ && ascending_; i++)
      for (size_t j = (size_t)ip_[i] + 1; j < (size_t)ip_[i + 1]; j++)
        if (tgt_[j] < tgt_[j - 1]) {
          ascending_ = false;
          break;
        }
    if (py::isinstance<py::array>(weight)) {
      weight_arr_ = weight.cast<py::array>();
      if (fixed)
        wi_ = const_ptr<int32_t>(weight_arr_, (py::ssize_t)n_syn_, "weight");
      else
        wf_ = const_ptr<double>(weight_arr_, (py::ssize_t)n_syn_, "weight");
    } else if (fixed) {
      const_wi_ = weight.cast<int64_t>();
    } else {
      throw std::invalid_argument("pynn kernel: float64 blocks have per-synapse weights");
    }
    if (py::isinstance<py::array>(delay)) {
      delay_arr_ = delay.cast<py::array>();
      d_ = const_ptr<int32_t>(delay_arr_, (py::ssize_t)n_syn_, "delay");
    } else {
      const_d_ = delay.cast<int64_t>();
    }
  }

  // Spikes of presynaptic neurons idx (in this order, repeats allowed) at
  // `tick`: each of their synapses adds its weight to ring slot
  // (tick + delay) & mask of its target.
  void deliver(py::array_t<int64_t, py::array::c_style | py::array::forcecast> idx, int64_t tick, py::array ring,
               int64_t mask) {
    if (ring.ndim() != 2 || (size_t)ring.shape(1) != n_post_ || ring.shape(0) != mask + 1)
      throw std::invalid_argument("pynn kernel: ring must be (mask + 1, n_post)");
    const int64_t* ix = idx.data();
    const size_t m = (size_t)idx.size();
    for (size_t a = 0; a < m; a++)
      if (ix[a] < 0 || (size_t)ix[a] >= n_pre_) throw std::invalid_argument("pynn kernel: presynaptic index out of range");
    if (fixed_)
      deliver_fixed(ix, m, tick, mutable_ptr<int64_t>(ring, -1, "ring"), mask);
    else
      deliver_float(ix, m, tick, mutable_ptr<double>(ring, -1, "ring"), mask);
  }

  size_t size() const { return n_syn_; }

  // the ring elements one pass of deliver_chunked covers (tests set it small)
  size_t chunk() const { return chunk_; }
  void set_chunk(size_t c) {
    if (c < 1) throw std::invalid_argument("pynn kernel: chunk must be at least 1");
    chunk_ = c;
  }
  bool ascending() const { return ascending_; }

 private:
  // Integer sums: the order of the additions does not matter (int64 adds
  // wrap modulo 2^64, commutative and associative), so any order gives the
  // numpy path's bits. With a big network the targets scatter over a ring
  // slot of n_post int64s (800 kB at 100 000 neurons: L2-sized, not L1)
  // and the rows come from memory (3e7 targets are 120 MB). Constant
  // delay, ascending rows and a slot larger than a chunk: deliver_chunked.
  void deliver_fixed(const int64_t* ix, size_t m, int64_t tick, int64_t* rg, int64_t mask) {
    const size_t n = n_post_;
    if (d_ == nullptr) {
      int64_t* row = rg + (size_t)((tick + const_d_) & mask) * n;
      if (ascending_ && n > chunk_ && m > 1) {
        if (wi_ == nullptr)
          deliver_chunked<true>(ix, m, row);
        else
          deliver_chunked<false>(ix, m, row);
        return;
      }
      for (size_t a = 0; a < m; a++) {
        const size_t b = (size_t)ip_[ix[a]], e = (size_t)ip_[ix[a] + 1];
        if (wi_ == nullptr)
          for (size_t j = b; j < e; j++) row[tgt_[j]] += const_wi_;
        else
          for (size_t j = b; j < e; j++) row[tgt_[j]] += wi_[j];
      }
      return;
    }
    for (size_t a = 0; a < m; a++)
      for (size_t j = (size_t)ip_[ix[a]], e = (size_t)ip_[ix[a] + 1]; j < e; j++)
        rg[(size_t)((tick + d_[j]) & mask) * n + tgt_[j]] += (wi_ == nullptr ? const_wi_ : (int64_t)wi_[j]);
  }

  // The tick's rows a chunk of the slot at a time: every row's cursor moves
  // through its (ascending) targets below the chunk's end, so each pass
  // touches chunk_ ring elements (128 kB: L2-resident, 32 pages) instead of
  // scattering over the whole slot. The per-row cursors are scratch kept
  // between calls (no allocation per tick once grown).
  template <bool CONST_W>
  void deliver_chunked(const int64_t* ix, size_t m, int64_t* row) {
    if (cur_.size() < m) {
      cur_.resize(m);
      end_.resize(m);
    }
    size_t* cur = cur_.data();
    size_t* end = end_.data();
    size_t live = 0;  // rows with targets left, packed to the front
    for (size_t a = 0; a < m; a++) {
      const size_t b = (size_t)ip_[ix[a]], e = (size_t)ip_[ix[a] + 1];
      if (b < e) {
        cur[live] = b;
        end[live] = e;
        live++;
      }
    }
    const int64_t w = const_wi_;
    constexpr size_t ROWS_AHEAD = 16;
    for (size_t lo = 0; lo < n_post_ && live; lo += chunk_) {
      const int32_t hi = (int32_t)std::min(n_post_, lo + chunk_);
      size_t keep = 0;
      for (size_t a = 0; a < live; a++) {
        // the row a few ahead: where its run in this chunk starts (each run
        // is a cache line or two of a row somewhere in the 120 MB of targets)
        if (a + ROWS_AHEAD < live) __builtin_prefetch(tgt_ + cur[a + ROWS_AHEAD]);
        size_t j = cur[a];
        const size_t e = end[a];
        for (; j < e && tgt_[j] < hi; j++) row[tgt_[j]] += CONST_W ? w : (int64_t)wi_[j];
        if (j < e) {  // the row goes on in a later chunk
          cur[keep] = j;
          end[keep] = e;
          keep++;
        }
      }
      live = keep;
    }
  }

  // float sums round: numpy's order. _scatter_add takes bincount (the sums
  // per element from 0.0, in synapse order, then one add into the ring)
  // when more than 64 synapses fire and 4 x their number exceeds the
  // elements it sees (a ring slot's n_post, or the whole ring with varying
  // delays), else np.add.at (one add per synapse, in order).
  void deliver_float(const int64_t* ix, size_t m, int64_t tick, double* rg, int64_t mask) {
    const size_t n = n_post_;
    size_t total = 0;
    for (size_t a = 0; a < m; a++) total += (size_t)(ip_[ix[a] + 1] - ip_[ix[a]]);
    if (total == 0) return;
    const size_t elements = d_ == nullptr ? n : (size_t)(mask + 1) * n;
    const bool dense = total > 64 && total * 4 > elements;
    const size_t base = d_ == nullptr ? (size_t)((tick + const_d_) & mask) * n : 0;
    auto pos = [&](size_t j) {
      return d_ == nullptr ? base + (size_t)tgt_[j] : (size_t)((tick + d_[j]) & mask) * n + (size_t)tgt_[j];
    };
    if (!dense) {
      for (size_t a = 0; a < m; a++)
        for (size_t j = (size_t)ip_[ix[a]], e = (size_t)ip_[ix[a] + 1]; j < e; j++) rg[pos(j)] += wf_[j];
      return;
    }
    // the ring never holds -0.0 (zeroed slots, sums of |w|), so adding the
    // elements no synapse hit (bincount's 0.0) changes nothing: skipped
    if (acc_.size() < elements) acc_.assign(elements, 0.0);
    double* acc = acc_.data();
    const size_t off = d_ == nullptr ? base : 0;
    for (size_t a = 0; a < m; a++)
      for (size_t j = (size_t)ip_[ix[a]], e = (size_t)ip_[ix[a] + 1]; j < e; j++) acc[pos(j) - off] += wf_[j];
    double* out = rg + off;
    for (size_t p = 0; p < elements; p++)
      if (acc[p] != 0.0) {
        out[p] += acc[p];
        acc[p] = 0.0;
      }
  }

  bool fixed_;
  py::array indptr_, target_, weight_arr_, delay_arr_;
  const int64_t* ip_ = nullptr;
  const int32_t* tgt_ = nullptr;
  const int32_t* wi_ = nullptr;
  const double* wf_ = nullptr;
  const int32_t* d_ = nullptr;
  int64_t const_wi_ = 0, const_d_ = 0;
  size_t n_pre_ = 0, n_syn_ = 0, n_post_;
  bool ascending_ = true;
  size_t chunk_ = 16384;                // int64 ring elements per pass: 128 kB
  std::vector<size_t> cur_, end_;       // deliver_chunked's row cursors (scratch)
  std::vector<double> acc_;  // float64: the bincount sums (dense case), zero between calls
};

template <typename T>
void bind_lif(py::module_& m, const char* name) {
  py::class_<LifGroup<T>>(m, name)
      .def(py::init<size_t, bool, bool, const std::vector<py::array>&>(), py::arg("n"), py::arg("cond"),
           py::arg("refractory_possible"), py::arg("params"))
      .def("input", &LifGroup<T>::input, py::arg("rings"), py::arg("slot"), py::arg("Ie"), py::arg("Ii"),
           py::arg("shift_exc"), py::arg("shift_inh"))
      .def("update", &LifGroup<T>::update, py::arg("V"), py::arg("Ie"), py::arg("Ii"), py::arg("rt"),
           py::arg("current") = py::none())
      .def("step", &LifGroup<T>::step, py::arg("rings"), py::arg("slot"), py::arg("V"), py::arg("Ie"), py::arg("Ii"),
           py::arg("rt"), py::arg("shift_exc"), py::arg("shift_inh"))
      .def("__len__", &LifGroup<T>::size);
}

}  // namespace

PYBIND11_MODULE(_pynn, m) {
  m.doc() = "rtod_host.pynn's tick path in C++ (host/pynn_kernel): LIF exp neurons, static synapse delivery.";
  m.attr("MODULE_HASH") = RTOD_MODULE_HASH;
  bind_lif<int64_t>(m, "FixedLif");
  bind_lif<double>(m, "FloatLif");
  m.attr("PARAMETERS") = py::make_tuple("R", "exp_TC", "T_refract", "v_rest", "v_reset", "v_thresh", "i_offset",
                                        "init_exc", "init_inh", "decay_exc", "decay_inh", "e_rev_E", "e_rev_I");
  // tools/bench/bench_pynn.py --callgrind: count the instructions of the
  // timed run only (valgrind --instr-atstart=no); False when not under
  // callgrind or built without valgrind's header
  m.def(
      "callgrind_instrumentation",
      [](bool on) {
#ifdef RTOD_HAVE_CALLGRIND
        if (!RUNNING_ON_VALGRIND) return false;
        if (on)
          CALLGRIND_START_INSTRUMENTATION;
        else
          CALLGRIND_STOP_INSTRUMENTATION;
        return true;
#else
        (void)on;
        return false;
#endif
      },
      py::arg("on"));
  py::class_<Synapses>(m, "Synapses")
      .def(py::init<bool, py::array, py::array, py::object, py::object, size_t>(), py::arg("fixed"),
           py::arg("indptr"), py::arg("target"), py::arg("weight"), py::arg("delay"), py::arg("n_post"))
      .def("deliver", &Synapses::deliver, py::arg("idx"), py::arg("tick"), py::arg("ring"), py::arg("mask"))
      .def_property("chunk", &Synapses::chunk, &Synapses::set_chunk)
      .def_property_readonly("ascending", &Synapses::ascending)
      .def("__len__", &Synapses::size);
}
