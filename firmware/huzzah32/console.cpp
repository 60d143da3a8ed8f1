#include "console.h"

#include <stdio.h>
#include <string.h>

bool LineQueue::push_line(const char* text, size_t len) {
  if (len + 2 > size_ - fill_) {
    skipped++;
    return false;
  }
  for (size_t i = 0; i < len + 2; i++) {
    char ch = i < len ? text[i] : (i == len ? '\r' : '\n');
    buf_[(head_ + fill_) % size_] = ch;
    fill_++;
  }
  lines++;
  return true;
}

size_t LineQueue::peek(const char** data, size_t max) const {
  if (fill_ == 0) return 0;
  size_t run = size_ - head_;
  if (run > fill_) run = fill_;
  if (run > max) run = max;
  *data = buf_ + head_;
  return run;
}

void LineQueue::consume(size_t n) {
  if (n > fill_) n = fill_;
  head_ = (head_ + n) % size_;
  fill_ -= n;
}

static const char* const kEventNames[EV_COUNT] = {
    "uart_bad_header", "uart_bad_crc",    "uart_truncated", "uart_seq_gap",     "romeo_hello",
    "udp_foreign",     "udp_malformed",   "udp_duplicate",  "udp_stale",        "udp_reordered",
    "udp_lost",        "udp_bad_type",    "uart_tx_full",   "udp_tx_fail",      "pulse_queue_full",
    "ident",           "udp_auth",        "udp_old_session", "session_open",    "session_rejected",
    "reset",           "udp_far",         "session_resync",
};
static const char* const kAuthReasons[3] = {"unauthenticated", "bad_tag", "no_key"};

const char* event_name(BridgeEvent ev) {
  return (ev >= 0 && ev < EV_COUNT) ? kEventNames[ev] : "unknown";
}

static size_t fix_len(int r, size_t n) {
  if (r < 0) return 0;
  return ((size_t)r >= n) ? n - 1 : (size_t)r;
}

size_t format_event_line(char* out, size_t n, uint32_t now_ms, BridgeEvent ev, uint32_t a, uint32_t b) {
  unsigned long t = (unsigned long)now_ms, ua = (unsigned long)a, ub = (unsigned long)b;
  const char* name = event_name(ev);
  int r;
  switch (ev) {
    case EV_UART_BAD_HEADER:
    case EV_UART_BAD_CRC:
    case EV_UART_TRUNCATED:
    case EV_PULSE_QUEUE_FULL:
      r = snprintf(out, n, "EVENT t=%lu ev=%s total=%lu", t, name, ua);
      break;
    case EV_UART_SEQ_GAP:
      r = snprintf(out, n, "EVENT t=%lu ev=%s lost=%lu total=%lu", t, name, ua, ub);
      break;
    case EV_ROMEO_HELLO:
      r = snprintf(out, n, "EVENT t=%lu ev=%s build=%lu proto=%lu", t, name, ua, ub);
      break;
    case EV_IDENT:
      r = snprintf(out, n, "EVENT t=%lu ev=%s fw=huzzah32 id=%08lx proto=%lu", t, name, ua, ub);
      break;
    case EV_UDP_FOREIGN:
      r = snprintf(out, n, "EVENT t=%lu ev=%s ip=%lu.%lu.%lu.%lu port=%lu", t, name, (ua >> 24) & 0xFF,
                   (ua >> 16) & 0xFF, (ua >> 8) & 0xFF, ua & 0xFF, ub);
      break;
    case EV_UDP_MALFORMED:
      r = snprintf(out, n, "EVENT t=%lu ev=%s reason=%s len=%lu", t, name,
                   rtod::dgram_status_name((rtod::DgramStatus)a), ub);
      break;
    case EV_UDP_DUPLICATE:
    case EV_UDP_STALE:
    case EV_UDP_REORDERED:
      r = snprintf(out, n, "EVENT t=%lu ev=%s seq=%lu", t, name, ua);
      break;
    case EV_UDP_AUTH:
      r = snprintf(out, n, "EVENT t=%lu ev=%s reason=%s total=%lu", t, name, kAuthReasons[ua < 3 ? ua : 0], ub);
      break;
    case EV_UDP_FAR:
      r = snprintf(out, n, "EVENT t=%lu ev=%s seq=%lu total=%lu", t, name, ua, ub);
      break;
    case EV_UDP_OLD_SESSION:
    case EV_RESET:
    case EV_SESSION_RESYNC:
    case EV_SESSION_OPEN:
    case EV_SESSION_REJECTED:
      r = snprintf(out, n, "EVENT t=%lu ev=%s session=%08lx total=%lu", t, name, ua, ub);
      break;
    case EV_UDP_LOST:
      r = snprintf(out, n, "EVENT t=%lu ev=%s lost=%lu seq=%lu", t, name, ua, ub);
      break;
    case EV_UDP_BAD_TYPE:
      r = snprintf(out, n, "EVENT t=%lu ev=%s type=%lu len=%lu", t, name, ua, ub);
      break;
    case EV_UART_TX_FULL:
    case EV_UDP_TX_FAIL:
      r = snprintf(out, n, "EVENT t=%lu ev=%s type=%lu total=%lu", t, name, ua, ub);
      break;
    default:
      r = snprintf(out, n, "EVENT t=%lu ev=%s a=%lu b=%lu", t, name, ua, ub);
      break;
  }
  return fix_len(r, n);
}

size_t format_wifi_line(char* out, size_t n, uint32_t now_ms, bool up, const uint8_t ip[4]) {
  int r;
  if (up) {
    r = snprintf(out, n, "EVENT t=%lu ev=wifi_up ip=%u.%u.%u.%u", (unsigned long)now_ms, ip[0], ip[1], ip[2], ip[3]);
  } else {
    r = snprintf(out, n, "EVENT t=%lu ev=wifi_down", (unsigned long)now_ms);
  }
  return fix_len(r, n);
}

size_t format_wifi_retry_line(char* out, size_t n, uint32_t now_ms, uint32_t attempt, bool full_begin) {
  int r = snprintf(out, n, "EVENT t=%lu ev=wifi_retry attempt=%lu call=%s", (unsigned long)now_ms,
                   (unsigned long)attempt, full_begin ? "begin" : "reconnect");
  return fix_len(r, n);
}

size_t format_boot_line(char* out, size_t n, uint32_t now_ms, bool ap_mode, const char* ssid,
                        const uint8_t ip[4], const uint8_t host_ip[4], uint16_t host_port,
                        uint16_t listen_port, bool open_ap, bool auth) {
  int r = snprintf(out, n,
                   "BOOT t=%lu fw=huzzah32 proto=%u mode=%s ssid=%s ip=%u.%u.%u.%u host=%u.%u.%u.%u:%u "
                   "listen=%u open_ap=%u auth=%u",
                   (unsigned long)now_ms, (unsigned)rtod::PROTO_VERSION, ap_mode ? "ap" : "sta", ssid, ip[0],
                   ip[1], ip[2], ip[3], host_ip[0], host_ip[1], host_ip[2], host_ip[3], (unsigned)host_port,
                   (unsigned)listen_port, open_ap ? 1u : 0u, auth ? 1u : 0u);
  return fix_len(r, n);
}

size_t format_status_line(char* out, size_t n, uint32_t now_ms, const Bridge& br, const ConsoleLinkInfo& li) {
  const BridgeCounters& c = br.counters();
#define U(x) ((unsigned long)(x))
  int r = snprintf(
      out, n,
      "STATUS t=%lu wifi=%s ip=%u.%u.%u.%u uart_frames=%lu uart_bad_header=%lu uart_bad_crc=%lu "
      "uart_truncated=%lu uart_skipped=%lu uart_seq_lost=%lu udp_tx=%lu udp_tx_fail=%lu no_session=%lu "
      "udp_rx=%lu udp_foreign=%lu udp_malformed=%lu udp_unauth=%lu udp_bad_tag=%lu udp_tagged=%lu "
      "udp_old_session=%lu udp_unopened=%lu udp_duplicate=%lu udp_stale=%lu udp_far=%lu udp_reordered=%lu udp_lost=%lu "
      "udp_accepted=%lu udp_bad_type=%lu resyncs=%lu "
      "sessions=%lu session_rejected=%lu challenges=%lu spikes_in=%lu spikes_out=%lu pulses_pending=%lu "
      "pulse_queue_full=%lu heartbeats=%lu cmd_forwarded=%lu uart_tx_full=%lu status_sent=%lu "
      "console_skipped=%lu",
      U(now_ms), li.wifi_up ? "up" : "down", li.ip[0], li.ip[1], li.ip[2], li.ip[3], U(c.uart_frames),
      U(c.uart_bad_header), U(c.uart_bad_crc), U(c.uart_truncated), U(c.uart_skipped), U(c.uart_seq_lost),
      U(c.udp_tx), U(c.udp_tx_fail), U(c.no_session), U(c.udp_rx), U(c.udp_foreign), U(c.udp_malformed),
      U(c.udp_unauth), U(c.udp_bad_tag), U(c.udp_tagged), U(c.udp_old_session), U(c.udp_unopened),
      U(c.udp_duplicate), U(c.udp_stale), U(c.udp_far), U(c.udp_reordered), U(c.udp_lost), U(c.udp_accepted),
      U(c.udp_bad_type), U(c.resyncs),
      U(c.sessions),
      U(c.session_rejected), U(c.challenges), U(c.spikes_in), U(c.spikes_out), U(br.pulses_pending()),
      U(c.pulse_queue_full), U(c.heartbeats), U(c.cmd_forwarded), U(c.uart_tx_full), U(c.status_sent),
      U(li.console_skipped));
#undef U
  return fix_len(r, n);
}
