// End-to-end liveness of the link up (Romeo -> HUZZAH32 -> host): every ToF
// frame carries the Romeo's u16 tof_seq, and every host heartbeat carries the
// tof_seq of the newest ToF the host received (docs/protocol.md, "Heartbeat
// and fail-safe stop"). The uplink lags when the host is alive (heartbeats
// arrive) but does not hear the robot, so it cannot see the wall coming:
// a ToF has waited `grace_ms` (far longer than an acknowledgement takes)
// without one, and the newest ToF the host did acknowledge was sent long
// ago. The lag is the age of that newest acknowledged ToF (of the oldest
// waiting one before any acknowledgement), so a stop comes at most
// HOST_SILENCE_STOP_MS after the last ToF that got through, whatever the
// ToF rate; Drive stops the motors when the lag reaches it, as it does for
// heartbeat silence. The grace keeps a ToF sent after a long quiet spell
// (the maxHits filter sends nothing while the readings disagree) from
// counting as lag before the host could answer it.
//
// A ring of the send times of the last RING ToFs; RING is chosen so that
// (RING - 1) ToFs, at least PING_PERIOD_MS apart, span more than the stop
// lag: an acknowledgement older than the ring means a lag above it. An
// acknowledgement ahead of the newest ToF sent (a host that still remembers
// the ToFs of this Romeo before a reset) is ignored.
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
  explicit UplinkAck(uint32_t grace_ms)
      : grace_ms_(grace_ms), acked_sent_ms_(0), next_(0), acked_next_(0), have_ack_(false), acks_(0) {}
  // The tof_seq of the next ToF frame.
  uint16_t next_seq() const { return next_; }
  // The ToF frame with next_seq() left at now_ms.
  void sent(uint32_t now_ms) {
    sent_ms_[next_ & (RING - 1)] = now_ms;
    next_++;
  }
  // A heartbeat acknowledged tof_seq `ack`: it and every ToF before it arrived.
  void acked(uint16_t ack) {
    uint16_t ahead = (uint16_t)(next_ - 1 - ack);      // ToFs sent after the acknowledged one
    uint16_t pending = (uint16_t)(next_ - acked_next_);
    // not newer than what is known (or from before a reset), or older than
    // the ring (its send time is gone: the next acknowledgement will do)
    if (ahead >= pending || ahead >= RING) return;
    acked_sent_ms_ = sent_ms_[ack & (RING - 1)];
    have_ack_ = true;
    acked_next_ = (uint16_t)(ack + 1);
    acks_++;
  }
  // The uplink's lag at now_ms (0: nothing has waited grace_ms).
  uint32_t lag_ms(uint32_t now_ms) const {
    uint16_t pending = (uint16_t)(next_ - acked_next_);
    if (pending == 0) return 0;
    if (pending > RING) return 0xFFFFFFFFUL;            // older than the ring: longer than RING - 1 pings
    uint32_t waited = (uint32_t)(now_ms - sent_ms_[acked_next_ & (RING - 1)]);
    if (waited < grace_ms_) return 0;
    if (!have_ack_) return waited;
    uint32_t heard = (uint32_t)(now_ms - acked_sent_ms_);
    return heard > waited ? heard : waited;
  }
  uint16_t pending() const { return (uint16_t)(next_ - acked_next_); }
  uint32_t acks() const { return acks_; }

 private:
  uint32_t sent_ms_[RING];
  uint32_t grace_ms_;
  uint32_t acked_sent_ms_;   // send time of the newest acknowledged ToF
  uint16_t next_;         // tof_seq of the next ToF
  uint16_t acked_next_;   // the oldest ToF not acknowledged (== next_: all acknowledged)
  bool have_ack_;
  uint32_t acks_;
};

#endif
