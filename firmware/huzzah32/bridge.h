// HUZZAH32 bridge logic, plain C++ (no Arduino dependency): takes bytes,
// datagrams and time; acts through BridgeIO. The sketch (huzzah32.ino)
// wires BridgeIO to Serial2, WiFiUDP and the spike pin.
//
//  - sessions (docs/protocol.md, "Sessions"): the bridge serves one host
//    session at a time. A SESSION_OPEN that echoes the bridge's current
//    challenge opens a new one (the host's sequence tracking and the
//    bridge's own datagram counter restart; the challenge is renewed, so no
//    SESSION_OPEN opens twice); any other datagram of a session that is not
//    open here is dropped, counted, and answered (at most every
//    challenge_interval_ms) with a SESSION_STATE challenge, so a restarted
//    host (or this bridge after a reboot) gets a session again;
//  - authentication (key configured): every datagram must carry a valid
//    tag, and the bridge tags its own; forged, unauthenticated, replayed and
//    old-session datagrams are dropped and counted;
//  - each complete UART frame from the Romeo -> one UDP datagram to the host
//    (same TYPE and payload, the bridge's own u32 SEQ), once a session is
//    open (before: dropped, counted `no_session`);
//  - each valid SPIKE datagram -> one pulse on the spike line (queued,
//    generated non-blocking from pulses(now_us)); the side lines carry the
//    datagram's neuron (its low two bits: the sonar of the three-sonar
//    robot, docs/protocol.md "Several sonars") during the pulse. A pulse
//    whose code differs from the lines' levels sets them first and rises
//    SIDE_SETUP_US later; a host that only ever sends neuron 0 (the
//    one-sonar robot) never touches the side lines, and its pulses are
//    timed exactly as before;
//  - each valid CMD_* datagram (TYPE 0x10..0x1F, e.g. the host's
//    CMD_HEARTBEAT every 100 ms, the Romeo's fail-safe) -> one UART frame to
//    the Romeo (bridge's own u8 SEQ; dropped and counted if the UART TX
//    buffer lacks room); a CMD_HELLO is also answered with a BRIDGE_IDENT
//    datagram before it is forwarded;
//  - CMD_RESET (docs/protocol.md, "Reset"): forwarded like any CMD_*; once
//    the Romeo's answer (TLM_HELLO, then ROMEO_STATUS) has been forwarded in
//    the session that asked, the bridge closes that session and starts its
//    counters, sequences and spike queue from zero (BRIDGE_HELLO to the
//    Romeo), as after a boot;
//  - foreign source, malformed, duplicate, stale, too far ahead (a jump
//    beyond SEQ_JUMP_MAX never moves the window), unexpected type/length:
//    dropped and counted; when the open session has accepted nothing for
//    SEQ_RESYNC_MS while its datagrams keep arriving stale or too far
//    ahead, the bridge answers one with a challenge and the host opens a
//    new session (resynchronisation); a partial UART frame idle for uart_timeout_ms is
//    abandoned and counted as truncated. Gaps in the Romeo's frame SEQ and
//    in the host's datagram SEQ are counted (lost; reordered ones filled in).
#ifndef HUZZAH_BRIDGE_H
#define HUZZAH_BRIDGE_H

#include <stddef.h>
#include <stdint.h>

#include <rtod_link.h>

enum BridgeEvent {
  EV_UART_BAD_HEADER = 0,  // a: total
  EV_UART_BAD_CRC,         // a: total
  EV_UART_TRUNCATED,       // a: total
  EV_UART_SEQ_GAP,         // a: frames lost (Romeo SEQ gap), b: total lost
  EV_ROMEO_HELLO,          // a: build, b: proto version
  EV_UDP_FOREIGN,          // a: source IPv4 (a.b.c.d as a<<24|b<<16|c<<8|d), b: source port
  EV_UDP_MALFORMED,        // a: rtod::DgramStatus, b: datagram length
  EV_UDP_DUPLICATE,        // a: seq
  EV_UDP_STALE,            // a: seq
  EV_UDP_REORDERED,        // a: seq (late, accepted)
  EV_UDP_LOST,             // a: datagrams lost (host SEQ gap), b: seq
  EV_UDP_BAD_TYPE,         // a: type, b: payload length (unexpected type or wrong length)
  EV_UART_TX_FULL,         // a: type, b: total
  EV_UDP_TX_FAIL,          // a: type, b: total (once per run of failures)
  EV_PULSE_QUEUE_FULL,     // a: total
  EV_IDENT,                // a: firmware id, b: proto version (answered a CMD_HELLO)
  EV_UDP_AUTH,             // a: 0 unauthenticated (no tag), 1 bad tag, 2 tagged but no key here; b: total
  EV_UDP_OLD_SESSION,      // a: low 32 bits of the datagram's session, b: total (no session open: b counts too)
  EV_SESSION_OPEN,         // a: low 32 bits of the new session, b: sessions opened
  EV_SESSION_REJECTED,     // a: low 32 bits of the session, b: total (SESSION_OPEN without the current challenge)
  EV_RESET,                // a: low 32 bits of the session it closed, b: resets since boot (CMD_RESET done)
  EV_UDP_FAR,              // a: seq, b: total (a forward jump beyond SEQ_JUMP_MAX: rejected, the window stays)
  EV_SESSION_RESYNC,       // a: low 32 bits of the session, b: total (nothing accepted for SEQ_RESYNC_MS: challenge)
  EV_COUNT
};

class BridgeIO {
 public:
  virtual ~BridgeIO() {}
  // Send one datagram to the configured host; false if it could not be sent.
  virtual bool udp_send(const uint8_t* data, size_t len) = 0;
  // Free space in the UART TX buffer (bytes) and a write that fits in it.
  virtual size_t uart_room() = 0;
  virtual void uart_write(const uint8_t* data, size_t len) = 0;
  // Spike line level.
  virtual void spike_pin(bool high) = 0;
  // Side line levels: bit 0 and bit 1 of code (first call: the pins become
  // outputs). Called only when the code changes, before the pulse rises.
  virtual void side_pins(uint8_t code) { (void)code; }
  // A fresh random 64-bit value (the session challenge; esp_random() on the chip).
  virtual uint64_t random64() = 0;
  // Something worth one console line.
  virtual void event(BridgeEvent ev, uint32_t a, uint32_t b) = 0;
};

struct BridgeConfig {
  uint8_t host_ip[4];
  uint16_t host_port;        // datagrams go to and are accepted only from host_ip:host_port
  uint32_t pulse_width_us;   // spike pulse HIGH time
  uint32_t pulse_gap_us;     // minimum LOW time between two pulses
  uint32_t uart_timeout_ms;  // inter-byte timeout of the UART frame receiver
  uint16_t pulse_queue_max;  // pending pulses kept at most (more: dropped, counted)
  uint32_t firmware_id;      // reported in BRIDGE_IDENT (rtod::FIRMWARE_ID)
  uint8_t wifi_mode;         // reported in BRIDGE_IDENT: 0 access point, 1 station
  uint32_t challenge_interval_ms;  // at most one SESSION_STATE challenge this often
  rtod::LinkKey key;         // datagram authentication key (len 0: none)
};

struct BridgeCounters {
  uint32_t uart_frames;      // frames received from the Romeo
  uint32_t uart_bad_header;
  uint32_t uart_bad_crc;
  uint32_t uart_truncated;
  uint32_t uart_skipped;     // garbage bytes skipped while hunting
  uint32_t uart_seq_lost;    // gaps in the Romeo's u8 SEQ
  uint32_t udp_tx;           // datagrams sent to the host (frames + status + session)
  uint32_t udp_tx_fail;      // datagrams that could not be sent (WiFi down)
  uint32_t no_session;       // Romeo frames not forwarded: no host session open yet
  uint32_t udp_rx;           // datagrams received (any source)
  uint32_t udp_foreign;      // not from host_ip:host_port
  uint32_t udp_malformed;    // decode_datagram failed
  uint32_t udp_unauth;       // key configured, datagram without a tag
  uint32_t udp_bad_tag;      // key configured, tag does not verify (forged or corrupted)
  uint32_t udp_tagged;       // tagged datagram, but no key configured here
  uint32_t udp_old_session;  // valid datagram of a session that is not open here
  uint32_t udp_duplicate;    // seen already (duplicated or replayed)
  uint32_t udp_stale;        // too far behind (late or replayed)
  uint32_t udp_far;          // too far ahead (beyond SEQ_JUMP_MAX: a spoof, or a gap the window cannot span)
  uint32_t resyncs;          // challenges sent in the open session: nothing accepted for SEQ_RESYNC_MS
  uint32_t udp_reordered;    // late but new: accepted
  uint32_t udp_lost;         // gaps in the host's u32 SEQ not filled (yet)
  uint32_t udp_bad_type;     // valid datagram of an unexpected type or payload length
  uint32_t udp_accepted;     // passed the sequence check in the open session (or opened it)
  uint32_t udp_unopened;     // SESSION_OPEN with challenge 0 and no session: a request for a challenge
  uint32_t sessions;         // sessions opened
  uint32_t session_rejected; // SESSION_OPEN without the current challenge (old or replayed)
  uint32_t challenges;       // SESSION_STATE challenges sent
  uint32_t spikes_in;        // SPIKE datagrams accepted
  uint32_t spikes_out;       // pulses started on the spike line
  uint32_t pulse_queue_full;
  uint32_t heartbeats;       // CMD_HEARTBEAT datagrams accepted
  uint32_t cmd_forwarded;    // CMD_* frames written to the UART
  uint32_t uart_tx_full;     // CMD_* dropped: UART TX buffer lacked room
  uint32_t status_sent;
  uint32_t ident_sent;       // BRIDGE_IDENT answers to CMD_HELLO
};

// Pending pulses whose side code is kept (a ring of codes; more pulses than
// this: dropped and counted as pulse_queue_full, as beyond pulse_queue_max).
static const uint16_t SIDE_QUEUE = 1024;
// The side lines settle this long before a pulse that changed them rises
// (the Romeo's INT0 ISR reads them at the rising edge).
static const uint32_t SIDE_SETUP_US = 20;

// CMD_RESET progress: the Romeo's answer is forwarded before the session closes
enum ResetPhase { RESET_NONE = 0, RESET_ASKED, RESET_HELLO_SEEN };

class Bridge {
 public:
  Bridge(const BridgeConfig& cfg, BridgeIO& io);

  // BRIDGE_HELLO frame to the Romeo (from setup()): the bridge booted, its
  // frame SEQ starts again.
  void boot();
  // One byte from the Romeo's UART at now_ms.
  void uart_rx(uint8_t b, uint32_t now_ms);
  // Call when the UART RX buffer is empty: abandons a partial frame idle for
  // uart_timeout_ms (counted as truncated).
  void uart_check_timeout(uint32_t now_ms);
  // One datagram received from src_ip:src_port at now_us.
  void udp_rx(const uint8_t src_ip[4], uint16_t src_port, const uint8_t* data, size_t len,
              uint32_t now_us);
  // Spike-line pulse generator; call as often as possible.
  void pulses(uint32_t now_us);
  // BRIDGE_STATUS datagram to the host (every 5 s).
  bool send_status();
  // BRIDGE_IDENT datagram (answer to CMD_HELLO).
  bool send_ident();

  const BridgeCounters& counters() const { return c_; }
  uint32_t resets() const { return resets_; }
  uint16_t pulses_pending() const { return pending_; }
  bool pulse_active() const { return phase_ != PH_IDLE; }
  bool session_open() const { return have_session_; }
  uint64_t session() const { return have_session_ ? session_ : 0; }
  bool authenticated() const { return cfg_.key.len > 0; }
  // BRIDGE_STATUS fields (u16, wrapping).
  uint16_t status_uart_bad() const;
  uint16_t status_udp_bad() const;
  uint16_t status_udp_rejected() const;
  uint16_t status_not_sent() const;
  uint32_t udp_seq() const { return udp_seq_; }
  const rtod::SeqTracker& host_seq() const { return host_seq_; }

 private:
  enum Phase { PH_IDLE = 0, PH_HIGH, PH_GAP, PH_SETUP };
  bool send_datagram(uint8_t type, const uint8_t* payload, uint8_t len);
  bool send_raw(uint8_t type, uint64_t session, uint32_t seq, const uint8_t* payload, uint8_t len);
  void on_uart_frame(const rtod::Message& m);
  void sync_decoder_counters();
  bool authentic(const uint8_t* data, size_t len, const rtod::Datagram& d);
  void outside_session(const rtod::Datagram& d, uint32_t now_ms);
  void open_session(const rtod::Datagram& d, uint32_t now_ms);
  bool send_challenge(const rtod::Datagram& d, uint32_t now_ms);
  void send_session_state(uint8_t state, uint64_t session, uint32_t seq_echo, bool tracked);
  void dispatch(const rtod::Datagram& d, uint32_t now_us);
  void maybe_resync(const rtod::Datagram& d, uint32_t now_ms);
  void write_frame(uint8_t type, const uint8_t* payload, uint8_t len);
  void rise(uint32_t now_us);   // the oldest pending pulse rises now
  void finish_reset();

  BridgeConfig cfg_;
  BridgeIO& io_;
  BridgeCounters c_;
  rtod::FrameDecoder dec_;
  rtod::FrameSeq romeo_seq_;
  rtod::SeqTracker host_seq_;
  uint32_t last_rx_ms_;
  bool have_session_;
  uint64_t session_;
  uint64_t challenge_;
  bool challenged_once_;
  uint32_t last_challenge_ms_;
  uint32_t last_accept_ms_;   // the open session's last accepted datagram
  uint32_t udp_seq_;
  uint8_t uart_seq_;
  bool tx_failing_;
  uint16_t pending_;
  uint16_t side_head_;          // side code of the oldest pending pulse: side_q_[side_head_]
  uint8_t side_level_;          // the side lines' levels now (0 at boot)
  uint8_t side_q_[SIDE_QUEUE];
  Phase phase_;
  uint32_t phase_t_us_;
  ResetPhase reset_;
  uint32_t resets_;   // not a counter of the link: survives the reset it counts
};

#endif
