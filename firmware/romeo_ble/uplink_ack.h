// End-to-end liveness of the link up (Romeo -> HUZZAH32 -> host): every ToF
// frame carries the Romeo's u16 tof_seq, and every host heartbeat carries the
// tof_seq of the newest ToF the host received (docs/protocol.md, "Heartbeat
// and fail-safe stop"). The uplink is late when the host is alive
// (heartbeats arrive) but does not hear the robot, so it cannot see the
// wall coming:
//  - a ToF has waited `grace_ms` (far longer than an acknowledgement takes)
//    without being acknowledged, and
//  - the newest ToF the host did acknowledge (before any: that waiting ToF)
//    was sent `limit_ms` (HOST_SILENCE_STOP_MS) ago,
// so the motors stop at most limit_ms after the last ToF that got through,
// whatever the ToF rate. The grace keeps a ToF sent after a long quiet spell
// (the maxHits filter sends nothing while the readings disagree) from
// counting before the host could answer it.
//
// The instant it becomes late is worked out when a ToF leaves or an
// acknowledgement comes (a ring of the last RING send times), so the loop's
// check is one comparison. RING is chosen so that (RING - 1) ToFs, at least
// PING_PERIOD_MS apart, span more than limit_ms: a ToF older than the ring
// is late anyway. An acknowledgement ahead of the newest ToF sent (a host
// that still remembers this Romeo's ToFs from before a reset) is ignored.
//
// Plain C++, no Arduino dependency; times are millis() values, compared
// with wrap-safe uint32_t subtraction.
#ifndef ROMEO_UPLINK_ACK_H
#define ROMEO_UPLINK_ACK_H

#include <stdint.h>

template <uint8_t RING>
class UplinkAck {
  static_assert((RING & (RING - 1)) == 0, "RING must be a power of two");

 public:
  UplinkAck(uint32_t grace_ms, uint32_t limit_ms)
      : grace_ms_(grace_ms), limit_ms_(limit_ms), acked_sent_ms_(0), late_at_ms_(0), next_(0), acked_next_(0),
        have_ack_(false), acks_(0) {}
  // The tof_seq of the next ToF frame.
  uint16_t next_seq() const { return next_; }
  // The ToF frame with next_seq() left at now_ms.
  void sent(uint32_t now_ms) {
    sent_ms_[next_ & (RING - 1)] = now_ms;
    next_++;
    if (pending() == 1) rearm();   // the first one waiting: the clock starts
  }
  // A heartbeat acknowledged tof_seq `ack`: it and every ToF before it arrived.
  void acked(uint16_t ack) {
    uint16_t ahead = (uint16_t)(next_ - 1 - ack);      // ToFs sent after the acknowledged one
    // not newer than what is known (or from before a reset), or older than
    // the ring (its send time is gone: the next acknowledgement will do)
    if (ahead >= pending() || ahead >= RING) return;
    acked_sent_ms_ = sent_ms_[ack & (RING - 1)];
    have_ack_ = true;
    acked_next_ = (uint16_t)(ack + 1);
    acks_++;
    if (pending()) rearm();
  }
  // True when the uplink is late at now_ms (see above).
  bool late(uint32_t now_ms) const {
    uint16_t n = pending();
    if (n == 0) return false;
    if (n > RING) return true;   // older than the ring: longer than RING - 1 pings
    return (int32_t)(now_ms - late_at_ms_) >= 0;
  }
  uint16_t pending() const { return (uint16_t)(next_ - acked_next_); }
  uint32_t acks() const { return acks_; }

 private:
  void rearm() {
    uint32_t waiting = sent_ms_[acked_next_ & (RING - 1)];
    uint32_t a = waiting + grace_ms_;
    uint32_t b = (have_ack_ ? acked_sent_ms_ : waiting) + limit_ms_;
    late_at_ms_ = (int32_t)(a - b) > 0 ? a : b;   // the later of the two
  }

  uint32_t sent_ms_[RING];
  uint32_t grace_ms_;
  uint32_t limit_ms_;
  uint32_t acked_sent_ms_;   // send time of the newest acknowledged ToF
  uint32_t late_at_ms_;      // while ToFs wait: when the uplink becomes late
  uint16_t next_;            // tof_seq of the next ToF
  uint16_t acked_next_;      // the oldest ToF not acknowledged (== next_: all acknowledged)
  bool have_ack_;
  uint32_t acks_;
};

#endif
