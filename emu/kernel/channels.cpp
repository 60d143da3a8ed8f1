// channels.cpp - UartChannel and SpikeLine (ports of models/uart.py and
// models/spike_line.py).
// pybind11 before the kernel headers: their forward declarations of
// pybind11 classes must not come first (visibility warnings)
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "channels.h"

#include <chrono>
#include <initializer_list>
#include <limits>
#include <stdexcept>
#include <utility>

namespace rtod {
namespace kernel {

namespace {
constexpr double NS = 1e9;  // _NS = 1_000_000_000 (int / int: the same double quotient)
constexpr double NEG_INF = -std::numeric_limits<double>::infinity();
constexpr double POS_INF = std::numeric_limits<double>::infinity();

double check_prob(const std::string& name, double v) {
  if (!(0.0 <= v && v <= 1.0)) throw std::invalid_argument(name + " must be in [0, 1], got " + cpy::repr(v));
  return v;
}
}  // namespace

// ============================================================ UartChannel
UartChannel::UartChannel(std::string name, double drop_prob, double flip_prob, uint64_t seed,
                         double baud_tolerance)
    : name_(std::move(name)),
      drop_prob_(check_prob(name_ + ": drop_prob", drop_prob)),
      flip_prob_(check_prob(name_ + ": flip_prob", flip_prob)),
      baud_tolerance_(check_prob(name_ + ": baud_tolerance", baud_tolerance)),
      rng_(seed),
      search_from_(NEG_INF) {}

bool UartChannel::mismatched(int64_t src_baud, int64_t dst_baud) const {
  if (dst_baud <= 0 || src_baud <= 0) return false;
  int64_t diff = src_baud - dst_baud;
  return static_cast<double>(diff < 0 ? -diff : diff) > baud_tolerance_ * static_cast<double>(dst_baud);
}

const std::vector<TimedByte>& UartChannel::carry(const std::vector<TimedByte>& tx, int64_t src_baud,
                                                 int64_t dst_baud, std::optional<int64_t> now_ns) {
  out_.clear();
  carry(tx.data(), tx.size(), src_baud, dst_baud, now_ns, out_);
  return out_;
}

void UartChannel::carry(const TimedByte* tx, size_t n, int64_t src_baud, int64_t dst_baud,
                        std::optional<int64_t> now_ns, std::vector<TimedByte>& out) {
  for (size_t i = 1; i < n; i++)
    if (tx[i].t < tx[i - 1].t) throw std::invalid_argument(name_ + ": tx bytes must be in time order");
  if (src_baud < 0)
    throw std::invalid_argument(name_ + ": src_baud must be a finite number >= 0, got " + std::to_string(src_baud));
  if (dst_baud < 0)
    throw std::invalid_argument(name_ + ": dst_baud must be a finite number >= 0, got " + std::to_string(dst_baud));
  const int64_t count = static_cast<int64_t>(n);
  counters_.bytes += count;
  if (dst_baud <= 0) {
    counters_.lost_no_receiver += count;
    reset_waveform();
    return;
  }
  if (src_baud <= 0) {  // a core always knows its own baud when it sends; treat as lost
    counters_.lost_no_receiver += count;
    return;
  }
  received_.clear();
  if (!mismatched(src_baud, dst_baud)) {
    if (frames_pending()) {  // leftovers of an earlier mismatch: line idle after them
      receive(dst_baud, POS_INF);
      reset_waveform();
      for (const Received& r : received_) apply_faults(r.t, r.b, r.framing_error, out);
    }
    for (size_t i = 0; i < n; i++) apply_faults(tx[i].t, tx[i].b, false, out);
    return;
  }
  // mismatch: the sender's waveform, sampled by a receiver at dst_baud
  counters_.baud_mismatch += count;
  const double bit_ns = NS / static_cast<double>(src_baud);
  for (size_t i = 0; i < n; i++) {
    double start = static_cast<double>(tx[i].t) - 10.0 * bit_ns;
    uint32_t bits = (static_cast<uint32_t>(tx[i].b) << 1) | (1u << 9);
    frames_.push_back(Frame{start, bit_ns, bits});
    starts_.push_back(start);
  }
  double known = frames_pending() ? frames_.back().start + 10.0 * frames_.back().bit_ns : NEG_INF;
  if (now_ns) {
    // any byte not reported yet ends after now, so starts after now - 10 bits
    double idle = static_cast<double>(*now_ns) - 10.0 * bit_ns;
    if (idle > known) known = idle;
  }
  receive(dst_baud, known);
  for (const Received& r : received_) apply_faults(r.t, r.b, r.framing_error, out);
}

void UartChannel::apply_faults(int64_t t, uint8_t b, bool framing_error, std::vector<TimedByte>& out) {
  // three draws for every received character, whatever the settings (the
  // stream, seeded per channel, is the Python model's); a channel that can
  // neither drop nor flip (its probabilities are fixed at construction)
  // never uses them, and nothing else reads its generator: none are drawn
  UartCounters& c = counters_;
  if (framing_error) c.framing_errors++;
  double r_drop = 1.0, r_flip = 1.0;
  int bit = 0;
  if (drop_prob_ > 0.0 || flip_prob_ > 0.0) {
    r_drop = rng_.random();
    r_flip = rng_.random();
    bit = static_cast<int>(rng_.randbelow(8));  // randrange(8)
  }
  if (cut_) {
    c.cut++;
    return;
  }
  if (r_drop < drop_prob_) {
    c.dropped++;
    return;
  }
  if (r_flip < flip_prob_) {
    b = static_cast<uint8_t>(b ^ (1u << bit));
    c.flipped++;
  }
  c.delivered++;
  out.push_back(TimedByte{t, b});
}

void UartChannel::reset_waveform() {
  frames_.clear();
  starts_.clear();
  head_ = 0;
  search_from_ = NEG_INF;
}

int UartChannel::level(double t) const {
  size_t j = cpy::bisect_right(starts_.data() + head_, frames_.size() - head_, t);
  if (j == 0) return 1;
  const Frame& f = frames_[head_ + j - 1];
  double k = cpy::floordiv(t - f.start, f.bit_ns);  // int((t - start) // bit_ns)
  if (!(k >= 0.0 && k < 10.0)) return 1;
  return static_cast<int>((f.bits >> static_cast<int>(k)) & 1u);
}

std::optional<double> UartChannel::next_fall(double t) const {
  // first HIGH->LOW transition at or after t
  size_t j = cpy::bisect_right(starts_.data() + head_, frames_.size() - head_, t);
  for (size_t i = head_ + (j ? j - 1 : 0); i < frames_.size(); i++) {
    const Frame& f = frames_[i];
    uint32_t prev = 1;
    for (int k = 0; k < 10; k++) {
      uint32_t bit = (f.bits >> k) & 1u;
      if (prev == 1 && bit == 0) {
        double edge = f.start + static_cast<double>(k) * f.bit_ns;
        if (edge >= t) return edge;
      }
      prev = bit;
    }
  }
  return std::nullopt;
}

void UartChannel::receive(int64_t dst_baud, double known_until) {
  // an 8N1 receiver at dst_baud over the stored waveform
  const double bd = NS / static_cast<double>(dst_baud);
  for (;;) {
    double s = search_from_;
    std::optional<double> found = (s > NEG_INF && level(s) == 0) ? std::optional<double>(s) : next_fall(s);
    if (!found || *found + 9.5 * bd > known_until) break;
    double ts = *found;
    if (level(ts + 0.5 * bd) != 0) {  // glitch, not a start bit
      search_from_ = ts + 0.5 * bd;
      continue;
    }
    int byte = 0;
    for (int i = 0; i < 8; i++) byte |= level(ts + (static_cast<double>(i) + 1.5) * bd) << i;
    bool stop_ok = level(ts + 9.5 * bd) == 1;
    received_.push_back(Received{cpy::round_int(ts + 10.0 * bd), static_cast<uint8_t>(byte), !stop_ok});
    search_from_ = ts + 9.5 * bd;
  }
  // forget frames the receiver is done with
  size_t keep = head_;
  while (keep < frames_.size() && frames_[keep].start + 10.0 * frames_[keep].bit_ns <= search_from_) keep++;
  head_ = keep;
  if (head_ == frames_.size()) {
    frames_.clear();
    starts_.clear();
    head_ = 0;
  } else if (head_ >= 1024 && 2 * head_ >= frames_.size()) {
    frames_.erase(frames_.begin(), frames_.begin() + static_cast<std::ptrdiff_t>(head_));
    starts_.erase(starts_.begin(), starts_.begin() + static_cast<std::ptrdiff_t>(head_));
    head_ = 0;
  }
}

// ============================================================ SpikeLine
SpikeLine::SpikeLine(int64_t min_pulse_ns, std::string name) : name_(std::move(name)), min_pulse_ns_(min_pulse_ns) {
  if (min_pulse_ns < 0)
    throw std::invalid_argument(name_ + ": min_pulse_ns must be >= 0, got " + std::to_string(min_pulse_ns));
}

const std::vector<Edge>& SpikeLine::carry(const std::vector<Edge>& edges, int64_t src_now_ns) {
  out_.clear();
  carry(edges.data(), edges.size(), src_now_ns, out_);
  return out_;
}

void SpikeLine::carry(const Edge* edges, size_t n, int64_t src_now_ns, std::vector<Edge>& out) {
  SpikeLineCounters& c = counters_;
  for (size_t i = 0; i < n; i++) {
    const int64_t t = edges[i].t;
    const int lvl = edges[i].level ? 1 : 0;
    if (has_last_t_ && t < last_t_)
      throw std::invalid_argument(name_ + ": edges must be in time order (" + std::to_string(t) + " < " +
                                  std::to_string(last_t_) + ")");
    has_last_t_ = true;
    last_t_ = t;
    if (lvl == src_level_) {
      c.redundant++;
      continue;
    }
    c.edges_in++;
    src_level_ = lvl;
    if (lvl == 1) {
      has_pending_ = true;
      pending_rise_ = t;
      pending_was_held_ = false;
      continue;
    }
    // fall
    if (has_pending_) {
      int64_t rise = pending_rise_;
      has_pending_ = false;
      if (t - rise < min_pulse_ns_) {
        c.lost_short++;
        pending_was_held_ = false;
        continue;
      }
      release(rise, out);
    }
    if (out_level_ == 1) {
      out.push_back(Edge{t, 0});
      out_level_ = 0;
    }
  }
  if (has_pending_) {
    if (src_now_ns >= pending_rise_ + min_pulse_ns_) {
      has_pending_ = false;
      release(pending_rise_, out);
    } else {
      pending_was_held_ = true;
    }
  }
}

void SpikeLine::release(int64_t rise, std::vector<Edge>& out) {
  counters_.pulses++;
  if (pending_was_held_) {
    counters_.held++;
    pending_was_held_ = false;
  }
  out.push_back(Edge{rise, 1});
  out_level_ = 1;
}

// ============================================================ bindings
// Conversions shared with hcsr04.cpp's bindings (declared there).
namespace bindutil {
namespace pyb = pybind11;

int64_t py_int64(pyb::handle v) {  // int(v) as an int64_t (OverflowError beyond)
  pyb::object i = pyb::reinterpret_steal<pyb::object>(PyNumber_Long(v.ptr()));
  if (!i) throw pyb::error_already_set();
  long long x = PyLong_AsLongLong(i.ptr());
  if (x == -1 && PyErr_Occurred()) throw pyb::error_already_set();
  return static_cast<int64_t>(x);
}

// [(t, x), ...] -> pairs (int(t), item x), unpacked as Python's `for t, x in seq`
template <class F>
void for_pairs(pyb::handle seq, F&& f) {
  for (pyb::handle item : pyb::iter(seq)) {
    pyb::object fast = pyb::reinterpret_steal<pyb::object>(PySequence_Fast(item.ptr(), "cannot unpack"));
    if (!fast) throw pyb::error_already_set();
    if (PySequence_Fast_GET_SIZE(fast.ptr()) != 2)
      throw pyb::value_error("expected (t_ns, value) pairs");
    PyObject** it = PySequence_Fast_ITEMS(fast.ptr());
    f(py_int64(it[0]), pyb::handle(it[1]));
  }
}

std::vector<Edge> edges_from_py(pyb::handle seq) {
  std::vector<Edge> v;
  for_pairs(seq, [&](int64_t t, pyb::handle lvl) {
    int truth = PyObject_IsTrue(lvl.ptr());
    if (truth < 0) throw pyb::error_already_set();
    v.push_back(Edge{t, truth});
  });
  return v;
}

pyb::list edges_to_py(const std::vector<Edge>& v) {
  pyb::list out(v.size());
  for (size_t i = 0; i < v.size(); i++) out[i] = pyb::make_tuple(v[i].t, v[i].level);
  return out;
}

// a counters struct as the model's vars(counters): {name: value} in field order
pyb::dict named_ints(std::initializer_list<std::pair<const char*, int64_t>> fields) {
  pyb::dict d;
  for (const auto& f : fields) d[f.first] = f.second;
  return d;
}

double bench_ns(const std::chrono::steady_clock::time_point& t0, int64_t calls) {
  auto dt = std::chrono::steady_clock::now() - t0;
  return static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(dt).count()) /
         static_cast<double>(calls > 0 ? calls : 1);
}
}  // namespace bindutil

namespace {
namespace pyb = pybind11;
using bindutil::for_pairs;

std::vector<TimedByte> bytes_from_py(pyb::handle seq) {
  std::vector<TimedByte> v;
  pyb::int_ mask(0xFF);
  for_pairs(seq, [&](int64_t t, pyb::handle b) {
    pyb::object i = pyb::reinterpret_steal<pyb::object>(PyNumber_Long(b.ptr()));
    if (!i) throw pyb::error_already_set();
    pyb::object low = pyb::reinterpret_steal<pyb::object>(PyNumber_And(i.ptr(), mask.ptr()));
    if (!low) throw pyb::error_already_set();
    v.push_back(TimedByte{t, static_cast<uint8_t>(low.cast<int>())});
  });
  return v;
}

pyb::list bytes_to_py(const std::vector<TimedByte>& v) {
  pyb::list out(v.size());
  for (size_t i = 0; i < v.size(); i++) out[i] = pyb::make_tuple(v[i].t, static_cast<int>(v[i].b));
  return out;
}

pyb::dict uart_counters(const UartCounters& c) {
  return bindutil::named_ints({{"bytes", c.bytes}, {"delivered", c.delivered}, {"dropped", c.dropped},
                               {"flipped", c.flipped}, {"framing_errors", c.framing_errors},
                               {"baud_mismatch", c.baud_mismatch}, {"lost_no_receiver", c.lost_no_receiver},
                               {"cut", c.cut}});
}

pyb::dict spike_counters(const SpikeLineCounters& c) {
  return bindutil::named_ints({{"pulses", c.pulses}, {"lost_short", c.lost_short}, {"held", c.held},
                               {"edges_in", c.edges_in}, {"redundant", c.redundant}});
}

// ns per carry() of `bytes` matched-baud bytes with faults armed (C++ loop)
double bench_uart(int64_t calls, int bytes) {
  UartChannel ch("bench", 0.01, 0.01, 1);
  std::vector<TimedByte> tx(static_cast<size_t>(bytes)), out;
  out.reserve(tx.size());
  int64_t t = 0;
  auto t0 = std::chrono::steady_clock::now();
  for (int64_t c = 0; c < calls; c++) {
    for (auto& b : tx) b = TimedByte{t += 260417, static_cast<uint8_t>(t)};
    out.clear();
    ch.carry(tx.data(), tx.size(), 38400, 38400, t, out);
  }
  return bindutil::bench_ns(t0, calls);
}

// ns per carry() of one 9600-baud byte into a 38400-baud receiver
double bench_uart_mismatch(int64_t calls) {
  UartChannel ch("bench");
  std::vector<TimedByte> tx(1), out;
  int64_t t = 0;
  auto t0 = std::chrono::steady_clock::now();
  for (int64_t c = 0; c < calls; c++) {
    tx[0] = TimedByte{t += 1041667, static_cast<uint8_t>(c * 37)};
    out.clear();
    ch.carry(tx.data(), 1, 9600, 38400, t, out);
  }
  return bindutil::bench_ns(t0, calls);
}

// ns per carry() of one pulse (rise + fall)
double bench_spike(int64_t calls) {
  SpikeLine sl;
  std::vector<Edge> e(2), out;
  out.reserve(4);
  int64_t t = 0;
  auto t0 = std::chrono::steady_clock::now();
  for (int64_t c = 0; c < calls; c++) {
    e[0] = Edge{t += 1000, 1};
    e[1] = Edge{t += 500, 0};
    out.clear();
    sl.carry(e.data(), 2, t, out);
  }
  return bindutil::bench_ns(t0, calls);
}
}  // namespace

void bind_channels(pybind11::module_& m) {
  pyb::class_<UartChannel>(m, "UartChannel", "models/uart.py UartChannel (no tap)")
      .def(pyb::init<std::string, double, double, uint64_t, double>(), pyb::arg("name") = "uart",
           pyb::arg("drop_prob") = 0.0, pyb::arg("flip_prob") = 0.0, pyb::arg("seed") = 0,
           pyb::arg("baud_tolerance") = 0.02)
      .def("mismatched", &UartChannel::mismatched)
      .def(
          "carry",
          [](UartChannel& ch, pyb::handle tx, int64_t src_baud, int64_t dst_baud, std::optional<int64_t> now_ns) {
            return bytes_to_py(ch.carry(bytes_from_py(tx), src_baud, dst_baud, now_ns));
          },
          pyb::arg("tx"), pyb::arg("src_baud"), pyb::arg("dst_baud"), pyb::arg("now_ns") = pyb::none())
      .def("reset_counters", &UartChannel::reset_counters)
      .def_property_readonly("counters", [](const UartChannel& ch) { return uart_counters(ch.counters()); })
      .def_property_readonly("name", &UartChannel::name)
      .def_property_readonly("drop_prob", &UartChannel::drop_prob)
      .def_property_readonly("flip_prob", &UartChannel::flip_prob)
      .def_property_readonly("baud_tolerance", &UartChannel::baud_tolerance)
      .def_property_readonly("frames_pending", &UartChannel::frames_pending);

  pyb::class_<SpikeLine>(m, "SpikeLine", "models/spike_line.py SpikeLine")
      .def(pyb::init<int64_t, std::string>(), pyb::arg("min_pulse_ns") = 125, pyb::arg("name") = "spike_line")
      .def(
          "carry",
          [](SpikeLine& sl, pyb::handle edges, int64_t src_now_ns) {
            return bindutil::edges_to_py(sl.carry(bindutil::edges_from_py(edges), src_now_ns));
          },
          pyb::arg("edges"), pyb::arg("src_now_ns"))
      .def("horizon_ns", &SpikeLine::horizon_ns)
      .def_property_readonly("pending_rise_ns", &SpikeLine::pending_rise_ns)
      .def_property_readonly("level", &SpikeLine::level)
      .def_property_readonly("min_pulse_ns", &SpikeLine::min_pulse_ns)
      .def_property_readonly("name", &SpikeLine::name)
      .def_property_readonly("counters", [](const SpikeLine& sl) { return spike_counters(sl.counters()); });

  m.def("_bench_uart", &bench_uart, pyb::arg("calls"), pyb::arg("bytes") = 1);
  m.def("_bench_uart_mismatch", &bench_uart_mismatch, pyb::arg("calls"));
  m.def("_bench_spike", &bench_spike, pyb::arg("calls"));
}

}  // namespace kernel
}  // namespace rtod
