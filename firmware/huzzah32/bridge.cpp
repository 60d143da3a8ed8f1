#include "bridge.h"

#include <string.h>

Bridge::Bridge(const BridgeConfig& cfg, BridgeIO& io)
    : cfg_(cfg), io_(io), last_rx_ms_(0), udp_seq_(0), uart_seq_(0), have_romeo_seq_(false),
      romeo_seq_(0), tx_failing_(false), pending_(0), phase_(PH_IDLE), phase_t_us_(0) {
  memset(&c_, 0, sizeof(c_));
}

bool Bridge::send_datagram(uint8_t type, const uint8_t* payload, uint8_t len) {
  uint8_t buf[rtod::DGRAM_MAX];
  size_t n = rtod::encode_datagram(type, udp_seq_, payload, len, buf, sizeof(buf));
  if (n == 0) return false;
  udp_seq_++;   // advanced even on a failed send: the host sees the gap as loss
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
  uint8_t seq = (uint8_t)m.seq;
  if (m.type == rtod::MSG_TLM_HELLO) {
    // The Romeo (re)booted: its SEQ starts again.
    have_romeo_seq_ = true;
    romeo_seq_ = seq;
    io_.event(EV_ROMEO_HELLO, m.len > 0 ? m.payload[0] : 0, m.len > 1 ? m.payload[1] : 0);
  } else if (!have_romeo_seq_) {
    have_romeo_seq_ = true;
    romeo_seq_ = seq;
  } else {
    uint8_t d = (uint8_t)(seq - romeo_seq_);
    romeo_seq_ = seq;
    if (d > 1) {
      c_.uart_seq_lost += (uint32_t)(d - 1);
      io_.event(EV_UART_SEQ_GAP, (uint32_t)(d - 1), c_.uart_seq_lost);
    }
  }
  send_datagram(m.type, m.payload, m.len);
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
  rtod::Message m;
  rtod::DgramStatus st = rtod::decode_datagram(data, len, &m);
  if (st != rtod::DGRAM_OK) {
    c_.udp_malformed++;
    io_.event(EV_UDP_MALFORMED, (uint32_t)st, (uint32_t)len);
    return;
  }
  uint32_t lost_before = host_seq_.lost;
  rtod::SeqVerdict v = host_seq_.check(m.seq);
  switch (v) {
    case rtod::SEQ_DUPLICATE:
      c_.udp_duplicate++;
      io_.event(EV_UDP_DUPLICATE, m.seq, 0);
      return;
    case rtod::SEQ_STALE:
      c_.udp_stale++;
      io_.event(EV_UDP_STALE, m.seq, 0);
      return;
    case rtod::SEQ_RESYNC:
      c_.udp_resync++;
      io_.event(EV_UDP_RESYNC, m.seq, 0);
      break;
    case rtod::SEQ_NEW:
      if (host_seq_.lost != lost_before) {
        c_.udp_lost = host_seq_.lost;
        io_.event(EV_UDP_LOST, host_seq_.lost - lost_before, m.seq);
      }
      break;
  }

  if (m.type == rtod::MSG_SPIKE && m.len == rtod::LEN_SPIKE) {
    c_.spikes_in++;
    if (pending_ < cfg_.pulse_queue_max) {
      pending_++;
    } else {
      c_.pulse_queue_full++;
      io_.event(EV_PULSE_QUEUE_FULL, c_.pulse_queue_full, 0);
    }
    pulses(now_us);   // start it right away if the line is free
    return;
  }
  if (rtod::is_cmd_type(m.type)) {
    if (m.type == rtod::MSG_CMD_HELLO) send_ident();   // then forwarded: the Romeo answers too
    uint8_t buf[rtod::FRAME_MAX];
    size_t n = rtod::encode_frame(m.type, uart_seq_, m.payload, m.len, buf, sizeof(buf));
    if (n == 0) return;   // cannot happen: a decoded payload is <= 16 bytes
    if (io_.uart_room() < n) {
      c_.uart_tx_full++;
      io_.event(EV_UART_TX_FULL, m.type, c_.uart_tx_full);
      return;
    }
    io_.uart_write(buf, n);
    uart_seq_++;
    c_.cmd_forwarded++;
    return;
  }
  c_.udp_bad_type++;
  io_.event(EV_UDP_BAD_TYPE, m.type, m.len);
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
    pending_--;
    io_.spike_pin(true);
    phase_ = PH_HIGH;
    phase_t_us_ = now_us;
    c_.spikes_out++;
  }
}

// ------------------------------------------------------------------ status

uint16_t Bridge::status_uart_bad() const {
  return (uint16_t)(c_.uart_bad_header + c_.uart_bad_crc + c_.uart_truncated);
}

uint16_t Bridge::status_udp_bad() const {
  return (uint16_t)(c_.udp_malformed + c_.udp_duplicate + c_.udp_stale + c_.udp_bad_type);
}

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
  rtod::put_u16(p + 2, status_udp_bad());
  rtod::put_u16(p + 4, (uint16_t)c_.udp_foreign);
  rtod::put_u16(p + 6, (uint16_t)c_.spikes_out);
  bool ok = send_datagram(rtod::MSG_BRIDGE_STATUS, p, sizeof(p));
  if (ok) c_.status_sent++;
  return ok;
}
