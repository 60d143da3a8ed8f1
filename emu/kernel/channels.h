// channels.h - the wires between the boards: UartChannel (one direction of
// the serial link) and SpikeLine (HUZZAH32 spike pin -> Romeo interrupt pin).
//
// Exact ports of emu/rtod_emu/models/uart.py and spike_line.py (docs/
// emulator-models.md, sections 1 and 2): same double arithmetic in the same
// order, same draws from the same generator (PyRandom), same counters, same
// errors (std::invalid_argument where the model raises ValueError, with its
// message). The Python models' `tap` callbacks are not ported: the caller has
// the returned bytes / edges.
//
// Output: each carry() has an appending form (`out` is appended to, never
// cleared) and a convenience form that returns a buffer owned by the object,
// valid until its next call; neither allocates once the buffers have grown.
// When carry() throws, the object's state is what the Python model's is after
// the same raise (edges before the bad one applied); what was appended to
// `out` by then is not meaningful (Python returns nothing).
#pragma once

#include <stdint.h>

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "kernel.h"
#include "rng.h"

namespace rtod {
namespace kernel {

struct UartCounters {
  int64_t bytes = 0;             // bytes offered by the sender
  int64_t delivered = 0;         // characters handed to the receiver
  int64_t dropped = 0;           // lost by the drop fault
  int64_t flipped = 0;           // delivered with one bit flipped
  int64_t framing_errors = 0;    // characters whose stop bit sampled LOW (baud mismatch)
  int64_t baud_mismatch = 0;     // bytes sent while the two bauds disagreed
  int64_t lost_no_receiver = 0;  // bytes sent while the receiver had no baud (no begin)
  int64_t cut = 0;               // lost while the wire was cut (scenario events uart_cut / uart_restore)
};

class UartChannel {
 public:
  // UartChannel(name, drop_prob, flip_prob, seed, baud_tolerance): the
  // probabilities and the tolerance must be in [0, 1] (std::invalid_argument
  // "<name>: drop_prob must be in [0, 1], got <repr>" otherwise).
  explicit UartChannel(std::string name = "uart", double drop_prob = 0.0, double flip_prob = 0.0,
                       uint64_t seed = 0, double baud_tolerance = 0.02);

  // True when a receiver at dst_baud cannot decode src_baud.
  bool mismatched(int64_t src_baud, int64_t dst_baud) const;

  // The sender's timed bytes (t = end of the stop bit, in time order) -> the
  // characters the receiver gets, appended to `out`. now_ns: the sender's
  // clock (mismatch only: lets characters that ran into idle line complete).
  // std::invalid_argument: bytes out of time order, a negative baud.
  void carry(const TimedByte* tx, size_t n, int64_t src_baud, int64_t dst_baud, std::optional<int64_t> now_ns,
             std::vector<TimedByte>& out);
  const std::vector<TimedByte>& carry(const std::vector<TimedByte>& tx, int64_t src_baud, int64_t dst_baud,
                                      std::optional<int64_t> now_ns = std::nullopt);

  const UartCounters& counters() const { return counters_; }
  void reset_counters() { counters_ = UartCounters(); }
  const std::string& name() const { return name_; }
  double drop_prob() const { return drop_prob_; }
  double flip_prob() const { return flip_prob_; }
  double baud_tolerance() const { return baud_tolerance_; }
  // A cut wire: every character is lost (after the fault draws, so the
  // random streams stay aligned with an uncut run) until restored.
  void set_cut(bool cut) { cut_ = cut; }
  bool is_cut() const { return cut_; }
  // mismatched-baud waveform frames not yet fully sampled by the receiver
  size_t frames_pending() const { return frames_.size() - head_; }

 private:
  struct Frame {
    double start;    // start-bit edge (ns, double as in the model)
    double bit_ns;   // sender's bit time
    uint32_t bits;   // bit k (0..9) of the 8N1 frame: start 0, data LSB first, stop 1
  };
  struct Received {
    int64_t t;
    uint8_t b;
    bool framing_error;
  };

  int level(double t) const;
  std::optional<double> next_fall(double t) const;
  void receive(int64_t dst_baud, double known_until);  // appends to received_
  void reset_waveform();
  void apply_faults(int64_t t, uint8_t b, bool framing_error, std::vector<TimedByte>& out);

  std::string name_;
  double drop_prob_;
  double flip_prob_;
  double baud_tolerance_;
  bool cut_ = false;
  PyRandom rng_;
  UartCounters counters_;
  // frames_[head_:] and starts_[head_:] are the model's _frames / _starts
  std::vector<Frame> frames_;
  std::vector<double> starts_;
  size_t head_ = 0;
  double search_from_;
  std::vector<Received> received_;
  std::vector<TimedByte> out_;
};

struct SpikeLineCounters {
  int64_t pulses = 0;      // valid pulses (rise delivered)
  int64_t lost_short = 0;  // pulses shorter than min_pulse_ns, neither edge delivered
  int64_t held = 0;        // rises delivered after having been held across a call
  int64_t edges_in = 0;    // level changes seen from the source
  int64_t redundant = 0;   // "edges" that did not change the level (ignored)
};

class SpikeLine {
 public:
  // std::invalid_argument "<name>: min_pulse_ns must be >= 0, got <n>" for n < 0
  explicit SpikeLine(int64_t min_pulse_ns = 125, std::string name = "spike_line");

  // Edges the source drove up to src_now_ns (any level != 0 is HIGH) -> edges
  // for the receiver, appended to `out`. std::invalid_argument
  // "<name>: edges must be in time order (<t> < <last>)" (also across calls).
  void carry(const Edge* edges, size_t n, int64_t src_now_ns, std::vector<Edge>& out);
  const std::vector<Edge>& carry(const std::vector<Edge>& edges, int64_t src_now_ns);

  // Latest instant up to which the receiver's input is final.
  int64_t horizon_ns(int64_t src_now_ns) const {
    return (has_pending_ && pending_rise_ < src_now_ns) ? pending_rise_ : src_now_ns;
  }
  std::optional<int64_t> pending_rise_ns() const {
    return has_pending_ ? std::optional<int64_t>(pending_rise_) : std::nullopt;
  }
  bool has_pending() const { return has_pending_; }
  int level() const { return out_level_; }   // level delivered to the receiver
  int64_t min_pulse_ns() const { return min_pulse_ns_; }
  const std::string& name() const { return name_; }
  const SpikeLineCounters& counters() const { return counters_; }

 private:
  void release(int64_t rise, std::vector<Edge>& out);

  std::string name_;
  int64_t min_pulse_ns_;
  SpikeLineCounters counters_;
  int src_level_ = 0;
  int out_level_ = 0;
  bool has_pending_ = false;
  int64_t pending_rise_ = 0;
  bool pending_was_held_ = false;
  bool has_last_t_ = false;
  int64_t last_t_ = 0;
  std::vector<Edge> out_;
};

}  // namespace kernel
}  // namespace rtod
