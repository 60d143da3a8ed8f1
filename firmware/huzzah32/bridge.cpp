#include "bridge.h"

#include <string.h>

Bridge::Bridge(const BridgeConfig& cfg, BridgeIO& io)
    : cfg_(cfg), io_(io), last_rx_ms_(0), have_session_(false), session_(0), challenge_(0),
      challenged_once_(false), last_challenge_ms_(0), last_accept_ms_(0), udp_seq_(0), uart_seq_(0), tx_failing_(false),
      pending_(0), side_head_(0), side_level_(0), phase_(PH_IDLE), phase_t_us_(0), reset_(RESET_NONE), resets_(0) {
  memset(&c_, 0, sizeof(c_));
}

void Bridge::boot() {
  uint8_t p[rtod::LEN_BRIDGE_HELLO] = {rtod::PROTO_VERSION};
  write_frame(rtod::MSG_BRIDGE_HELLO, p, sizeof(p));
}

bool Bridge::send_raw(uint8_t type, uint64_t session, uint32_t seq, const uint8_t* payload, uint8_t len) {
  uint8_t buf[rtod::DGRAM_MAX];
  size_t n = rtod::encode_datagram(type, session, seq, payload, len, &cfg_.key, buf, sizeof(buf));
  if (n == 0) return false;
  if (io_.udp_send(buf, n)) {
    c_.udp_tx++;
    tx_failing_ = false;
    return true;
  }
  c_.udp_tx_fail++;
  // One event line per run of failures (e.g. no host associated yet);
  // STATUS lines carry the running count.
  if (!tx_failing_) io_.event(EV_UDP_TX_FAIL, type, c_.udp_tx_fail);
  tx_failing_ = true;
  return false;
}

bool Bridge::send_datagram(uint8_t type, const uint8_t* payload, uint8_t len) {
  if (!have_session_) return false;   // nobody to send it to yet
  // the SEQ advances even on a failed send: the host sees the gap as loss
  return send_raw(type, session_, udp_seq_++, payload, len);
}

// ------------------------------------------------------------- UART -> UDP

void Bridge::sync_decoder_counters() {
  if (dec_.bad_header != c_.uart_bad_header) {
    c_.uart_bad_header = dec_.bad_header;
    io_.event(EV_UART_BAD_HEADER, c_.uart_bad_header, 0);
  }
  if (dec_.bad_crc != c_.uart_bad_crc) {
    c_.uart_bad_crc = dec_.bad_crc;
    io_.event(EV_UART_BAD_CRC, c_.uart_bad_crc, 0);
  }
  c_.uart_skipped = dec_.skipped;
}

void Bridge::on_uart_frame(const rtod::Message& m) {
  c_.uart_frames++;
  bool hello = m.type == rtod::MSG_TLM_HELLO;   // the Romeo (re)booted: its SEQ starts again
  uint8_t gap = romeo_seq_.check((uint8_t)m.seq, hello);
  c_.uart_seq_lost = romeo_seq_.lost;
  if (hello) io_.event(EV_ROMEO_HELLO, m.len > 0 ? m.payload[0] : 0, m.len > 1 ? m.payload[1] : 0);
  if (gap) io_.event(EV_UART_SEQ_GAP, gap, c_.uart_seq_lost);
  if (!have_session_) {
    c_.no_session++;   // no host session open yet: nobody to forward it to
    return;
  }
  send_datagram(m.type, m.payload, m.len);
  if (reset_ == RESET_ASKED && hello) {
    reset_ = RESET_HELLO_SEEN;
  } else if (reset_ == RESET_HELLO_SEEN && m.type == rtod::MSG_ROMEO_STATUS) {
    finish_reset();   // the Romeo's fresh state reached the host: now ours
  }
}

void Bridge::finish_reset() {
  // as after a boot, for everything the host can see: no session, counters
  // and sequences from zero, no spike pending, the line low
  uint32_t closed = (uint32_t)(session_ & 0xFFFFFFFFu);
  reset_ = RESET_NONE;
  resets_++;
  have_session_ = false;
  session_ = 0;
  challenge_ = 0;
  challenged_once_ = false;
  last_accept_ms_ = 0;
  host_seq_.reset();
  udp_seq_ = 0;
  uart_seq_ = 0;
  tx_failing_ = false;
  pending_ = 0;
  side_head_ = 0;
  if (phase_ == PH_HIGH) io_.spike_pin(false);
  if (side_level_ != 0) io_.side_pins(0);
  side_level_ = 0;
  phase_ = PH_IDLE;
  dec_ = rtod::FrameDecoder();   // between frames (the Romeo's status just ended); its counters too
  romeo_seq_ = rtod::FrameSeq();
  memset(&c_, 0, sizeof(c_));
  io_.event(EV_RESET, closed, resets_);
  boot();
}

void Bridge::uart_rx(uint8_t b, uint32_t now_ms) {
  last_rx_ms_ = now_ms;
  dec_.push(b);
  rtod::Message m;
  while (dec_.poll(&m)) {
    sync_decoder_counters();
    on_uart_frame(m);
  }
  sync_decoder_counters();
}

void Bridge::uart_check_timeout(uint32_t now_ms) {
  if (dec_.pending() && (uint32_t)(now_ms - last_rx_ms_) >= cfg_.uart_timeout_ms) {
    dec_.reset();
    c_.uart_truncated++;
    io_.event(EV_UART_TRUNCATED, c_.uart_truncated, 0);
  }
}

// ------------------------------------------------------------- UDP -> robot

bool Bridge::authentic(const uint8_t* data, size_t len, const rtod::Datagram& d) {
  bool tagged = (d.flags & rtod::FLAG_AUTH) != 0;
  if (cfg_.key.len == 0) {
    if (!tagged) return true;
    c_.udp_tagged++;   // the host has a key and this bridge has none: it cannot check it
    io_.event(EV_UDP_AUTH, 2, c_.udp_tagged);
    return false;
  }
  if (!tagged) {
    c_.udp_unauth++;
    io_.event(EV_UDP_AUTH, 0, c_.udp_unauth);
    return false;
  }
  if (!rtod::datagram_tag_ok(data, len, cfg_.key)) {
    c_.udp_bad_tag++;
    io_.event(EV_UDP_AUTH, 1, c_.udp_bad_tag);
    return false;
  }
  return true;
}

void Bridge::send_session_state(uint8_t state, uint64_t session, uint32_t seq_echo, bool tracked) {
  uint8_t p[rtod::LEN_SESSION_STATE];
  p[0] = state;
  rtod::put_u64(p + 1, state == rtod::SESSION_CHALLENGE ? challenge_ : 0);
  rtod::put_u32(p + 9, seq_echo);
  if (tracked) {
    send_datagram(rtod::MSG_SESSION_STATE, p, sizeof(p));
  } else {
    // a challenge is outside any session's sequence: SEQ 0, the asker's session
    send_raw(rtod::MSG_SESSION_STATE, session, 0, p, sizeof(p));
  }
}

void Bridge::open_session(const rtod::Datagram& d, uint32_t now_ms) {
  have_session_ = true;
  last_accept_ms_ = now_ms;
  session_ = d.session;
  host_seq_.reset();
  host_seq_.check(d.seq);
  c_.udp_accepted++;
  udp_seq_ = 0;
  challenge_ = 0;   // used up: a new one is drawn for the next challenge
  c_.sessions++;
  io_.event(EV_SESSION_OPEN, (uint32_t)(d.session & 0xFFFFFFFFu), c_.sessions);
  send_session_state(rtod::SESSION_ACCEPTED, session_, d.seq, true);
}

void Bridge::outside_session(const rtod::Datagram& d, uint32_t now_ms) {
  if (d.type == rtod::MSG_SESSION_OPEN && d.len == rtod::LEN_SESSION_OPEN && challenge_ != 0 &&
      rtod::get_u64(d.payload) == challenge_ && d.session != 0) {
    open_session(d, now_ms);
    return;
  }
  if (d.type == rtod::MSG_SESSION_OPEN) {
    // challenge 0: "I know none yet" (a host starting); any other: an old one
    // (replayed, or from before this bridge renewed it)
    if (d.len != rtod::LEN_SESSION_OPEN || rtod::get_u64(d.payload) != 0) {
      c_.session_rejected++;
      io_.event(EV_SESSION_REJECTED, (uint32_t)(d.session & 0xFFFFFFFFu), c_.session_rejected);
    } else {
      c_.udp_unopened++;
    }
  } else {
    c_.udp_old_session++;
    io_.event(EV_UDP_OLD_SESSION, (uint32_t)(d.session & 0xFFFFFFFFu), c_.udp_old_session);
  }
  send_challenge(d, now_ms);
}

bool Bridge::send_challenge(const rtod::Datagram& d, uint32_t now_ms) {
  // tell the host how to open a session here, at most once per interval
  if (challenged_once_ && (uint32_t)(now_ms - last_challenge_ms_) < cfg_.challenge_interval_ms) return false;
  challenged_once_ = true;
  last_challenge_ms_ = now_ms;
  while (challenge_ == 0) challenge_ = io_.random64();
  c_.challenges++;
  send_session_state(rtod::SESSION_CHALLENGE, d.session, d.seq, false);
  return true;
}

void Bridge::maybe_resync(const rtod::Datagram& d, uint32_t now_ms) {
  // Everything of the open session too far ahead for a while (a gap the
  // window cannot span, e.g. after a long WiFi outage): the host
  // gets a challenge for it and opens a new session. A single spoofed
  // datagram cannot do this while the genuine host's datagrams are accepted.
  if ((uint32_t)(now_ms - last_accept_ms_) < rtod::SEQ_RESYNC_MS) return;
  if (send_challenge(d, now_ms)) {
    c_.resyncs++;
    io_.event(EV_SESSION_RESYNC, (uint32_t)(d.session & 0xFFFFFFFFu), c_.resyncs);
  }
}

void Bridge::udp_rx(const uint8_t src_ip[4], uint16_t src_port, const uint8_t* data, size_t len,
                    uint32_t now_us) {
  c_.udp_rx++;
  if (memcmp(src_ip, cfg_.host_ip, 4) != 0 || src_port != cfg_.host_port) {
    c_.udp_foreign++;
    uint32_t ip = ((uint32_t)src_ip[0] << 24) | ((uint32_t)src_ip[1] << 16) |
                  ((uint32_t)src_ip[2] << 8) | (uint32_t)src_ip[3];
    io_.event(EV_UDP_FOREIGN, ip, src_port);
    return;
  }
  rtod::Datagram d;
  rtod::DgramStatus st = rtod::decode_datagram(data, len, &d);
  if (st != rtod::DGRAM_OK) {
    c_.udp_malformed++;
    io_.event(EV_UDP_MALFORMED, (uint32_t)st, (uint32_t)len);
    return;
  }
  if (!authentic(data, len, d)) return;
  if (!have_session_ || d.session != session_) {
    outside_session(d, now_us / 1000u);
    return;
  }
  uint32_t lost_before = host_seq_.lost;
  rtod::SeqVerdict v = host_seq_.check(d.seq);
  c_.udp_lost = host_seq_.lost;
  switch (v) {
    case rtod::SEQ_DUPLICATE:
      c_.udp_duplicate++;
      io_.event(EV_UDP_DUPLICATE, d.seq, 0);
      return;
    case rtod::SEQ_STALE:
      c_.udp_stale++;
      io_.event(EV_UDP_STALE, d.seq, 0);
      return;
    case rtod::SEQ_FAR:
      c_.udp_far++;
      io_.event(EV_UDP_FAR, d.seq, c_.udp_far);
      maybe_resync(d, now_us / 1000u);
      return;
    case rtod::SEQ_REORDERED:
      c_.udp_reordered++;
      io_.event(EV_UDP_REORDERED, d.seq, 0);
      break;
    case rtod::SEQ_NEW:
      if (host_seq_.lost > lost_before) io_.event(EV_UDP_LOST, host_seq_.lost - lost_before, d.seq);
      break;
  }
  c_.udp_accepted++;
  last_accept_ms_ = now_us / 1000u;
  dispatch(d, now_us);
}

void Bridge::write_frame(uint8_t type, const uint8_t* payload, uint8_t len) {
  uint8_t buf[rtod::FRAME_MAX];
  size_t n = rtod::encode_frame(type, uart_seq_, payload, len, buf, sizeof(buf));
  if (n == 0) return;   // cannot happen: payloads here are <= 16 bytes
  if (io_.uart_room() < n) {
    c_.uart_tx_full++;
    io_.event(EV_UART_TX_FULL, type, c_.uart_tx_full);
    return;
  }
  io_.uart_write(buf, n);
  uart_seq_++;
}

void Bridge::dispatch(const rtod::Datagram& d, uint32_t now_us) {
  if (d.type == rtod::MSG_SPIKE && d.len == rtod::LEN_SPIKE) {
    c_.spikes_in++;
    if (pending_ < cfg_.pulse_queue_max && pending_ < SIDE_QUEUE) {
      side_q_[(uint16_t)((side_head_ + pending_) % SIDE_QUEUE)] = (uint8_t)(d.payload[4] & rtod::SIDE_CODE_MASK);
      pending_++;
    } else {
      c_.pulse_queue_full++;
      io_.event(EV_PULSE_QUEUE_FULL, c_.pulse_queue_full, 0);
    }
    pulses(now_us);   // start it right away if the line is free
    return;
  }
  if (d.type == rtod::MSG_SESSION_OPEN && d.len == rtod::LEN_SESSION_OPEN) {
    // a retry of the open session's SESSION_OPEN (the ACCEPTED was lost): say so again
    send_session_state(rtod::SESSION_ACCEPTED, session_, d.seq, true);
    return;
  }
  if (rtod::is_cmd_type(d.type)) {
    if (d.type == rtod::MSG_CMD_HEARTBEAT) c_.heartbeats++;
    if (d.type == rtod::MSG_CMD_HELLO) send_ident();   // then forwarded: the Romeo answers too
    if (d.type == rtod::MSG_CMD_RESET && d.len == rtod::LEN_CMD_RESET) reset_ = RESET_ASKED;
    uint32_t full = c_.uart_tx_full;
    write_frame(d.type, d.payload, d.len);
    if (c_.uart_tx_full == full) c_.cmd_forwarded++;
    return;
  }
  c_.udp_bad_type++;
  io_.event(EV_UDP_BAD_TYPE, d.type, d.len);
}

// --------------------------------------------------------- pulse generator

void Bridge::pulses(uint32_t now_us) {
  // Strictly greater: two micros() readings can be up to 1 us short of the
  // true interval, so a difference of w + 1 guarantees at least w us.
  if (phase_ == PH_HIGH && (uint32_t)(now_us - phase_t_us_) > cfg_.pulse_width_us) {
    io_.spike_pin(false);
    phase_ = PH_GAP;
    phase_t_us_ = now_us;
  }
  if (phase_ == PH_GAP && (uint32_t)(now_us - phase_t_us_) > cfg_.pulse_gap_us) {
    phase_ = PH_IDLE;
  }
  if (phase_ == PH_IDLE && pending_ > 0) {
    uint8_t code = side_q_[side_head_];
    if (code != side_level_) {   // the side lines change: they settle before the rise
      io_.side_pins(code);
      side_level_ = code;
      phase_ = PH_SETUP;
      phase_t_us_ = now_us;
      return;
    }
    rise(now_us);
  }
  if (phase_ == PH_SETUP && (uint32_t)(now_us - phase_t_us_) > SIDE_SETUP_US) rise(now_us);
}

void Bridge::rise(uint32_t now_us) {
  pending_--;
  side_head_ = (uint16_t)((side_head_ + 1) % SIDE_QUEUE);
  io_.spike_pin(true);
  phase_ = PH_HIGH;
  phase_t_us_ = now_us;
  c_.spikes_out++;
}

// ------------------------------------------------------------------ status

uint16_t Bridge::status_uart_bad() const {
  return (uint16_t)(c_.uart_bad_header + c_.uart_bad_crc + c_.uart_truncated);
}

uint16_t Bridge::status_udp_bad() const {
  return (uint16_t)(c_.udp_malformed + c_.udp_bad_type + c_.udp_unauth + c_.udp_bad_tag + c_.udp_tagged);
}

uint16_t Bridge::status_udp_rejected() const {
  return (uint16_t)(c_.udp_duplicate + c_.udp_stale + c_.udp_far + c_.udp_old_session + c_.session_rejected);
}

uint16_t Bridge::status_not_sent() const { return (uint16_t)(c_.udp_tx_fail + c_.no_session); }

bool Bridge::send_ident() {
  uint8_t p[rtod::LEN_BRIDGE_IDENT];
  p[0] = rtod::PROTO_VERSION;
  p[1] = cfg_.wifi_mode;
  rtod::put_u32(p + 2, cfg_.firmware_id);
  bool ok = send_datagram(rtod::MSG_BRIDGE_IDENT, p, sizeof(p));
  if (ok) c_.ident_sent++;
  io_.event(EV_IDENT, cfg_.firmware_id, rtod::PROTO_VERSION);
  return ok;
}

bool Bridge::send_status() {
  uint8_t p[rtod::LEN_BRIDGE_STATUS];
  rtod::put_u16(p + 0, status_uart_bad());
  rtod::put_u16(p + 2, (uint16_t)c_.uart_seq_lost);
  rtod::put_u16(p + 4, status_udp_bad());
  rtod::put_u16(p + 6, (uint16_t)c_.udp_lost);
  rtod::put_u16(p + 8, status_udp_rejected());
  rtod::put_u16(p + 10, (uint16_t)c_.udp_foreign);
  rtod::put_u16(p + 12, (uint16_t)c_.spikes_out);
  rtod::put_u16(p + 14, status_not_sent());
  bool ok = send_datagram(rtod::MSG_BRIDGE_STATUS, p, sizeof(p));
  if (ok) c_.status_sent++;
  return ok;
}
