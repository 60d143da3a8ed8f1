// echo_replay.h - recorded echoes in the HC-SR04's place: the C++ port of
// tools/rtod_tools/replay/parts.py EchoReplay (the reference; docs/replay.md).
//
// A replay's sensor: TRIG edges in, the two ECHO edges of every accepted
// trigger out, as HcSr04 (the same rules: a TRIG HIGH shorter than 10 us,
// or a trigger before the current echo's fall, starts nothing), but the
// echo of the n-th accepted trigger is the n-th recorded one: its delay and
// width, at this trigger (or at the recorded instant when this trigger lies
// within the tolerance of the recorded one). A trigger beyond the recording
// gets the module's no-echo pulse (460 us, 38 ms). Counters as the
// reference's.
#pragma once

#include <stdint.h>

#include <string>
#include <tuple>
#include <vector>

#include "kernel.h"

namespace rtod {
namespace kernel {

struct RecordedPing {
  int64_t index;         // accepted measurements since boot, from 0
  int64_t trig_fall_ns;  // the recorded TRIG fall
  int64_t delay_ns;      // TRIG fall -> ECHO rise
  int64_t width_ns;      // ECHO high
};

// the bindings' form of a recording's pings: (index, trig_fall_ns, delay_ns, width_ns)
using PingTuple = std::tuple<int64_t, int64_t, int64_t, int64_t>;
std::vector<RecordedPing> recorded_pings(const std::vector<PingTuple>& pings);

struct EchoReplayCounters {
  int64_t pings = 0;                 // accepted triggers
  int64_t replayed = 0;              // ... answered from the recording
  int64_t unrecorded = 0;            // ... beyond it (no echo)
  int64_t trig_moved = 0;            // ... farther than the tolerance from the recorded trigger
  int64_t max_trig_offset_ns = 0;
  int64_t ignored_short_trigger = 0;
  int64_t ignored_busy = 0;
};

class EchoReplay {
 public:
  static constexpr int64_t kNoEchoNs = 38000000;   // models/hcsr04.py no_echo_ns
  static constexpr int64_t kEchoDelayNs = 460000;  // its echo_delay_us (rig choice)
  static constexpr int64_t kMinTriggerNs = 10000;  // its min_trigger_us

  // pings in any order, indexes >= 0 and distinct (std::invalid_argument)
  EchoReplay(std::vector<RecordedPing> pings, int64_t trig_tolerance_ns, std::string name = "echo_replay");
  void on_trig_edges(const Edge* edges, size_t n, std::vector<Edge>& out);
  int64_t no_echo_ns() const { return kNoEchoNs; }
  const EchoReplayCounters& counters() const { return counters_; }
  const std::string& name() const { return name_; }

 private:
  std::string name_;
  std::vector<RecordedPing> by_index_;   // position = index (missing: index -1)
  int64_t tol_;
  int trig_level_ = 0;
  bool has_rise_ = false;
  int64_t rise_ = 0;
  int64_t busy_until_ = -1;
  int64_t n_ = 0;
  EchoReplayCounters counters_;
};

}  // namespace kernel
}  // namespace rtod
