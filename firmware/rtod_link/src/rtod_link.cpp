// rtod_link: see rtod_link.h and docs/protocol.md.
#include "rtod_link.h"

#include "rtod_auth.h"

#include <string.h>

namespace rtod {

// CRC-16/CCITT-FALSE (poly 0x1021, MSB first). On the AVR one bit per step:
// no table in its 2 KB of RAM or its flash, and the Romeo's timing is that
// loop's (the simavr tier runs its cycles; the native tier's frame costs are
// calibrated on them). Elsewhere (the HUZZAH32, the native boards, the
// kernel's network and host) four bits per step from a 16-entry table of
// the polynomial's multiples: the CRC is linear, so shifting the top nibble
// n out of crc XORs in n's 4-step remainder, n * 0x1021 (carry-less, fits
// in 16 bits for n < 16). Same values (unit_tests.cpp crc16_table_matches_bitwise,
// every crc and byte); a quarter of the instructions (callgrind, e2_ramp).
// const: in read-only memory, outside what the fast-forward compares.
#if defined(__AVR__)
uint16_t crc16_update(uint16_t crc, uint8_t byte) {
  crc ^= (uint16_t)((uint16_t)byte << 8);
  for (uint8_t i = 0; i < 8; i++) {
    if (crc & 0x8000) {
      crc = (uint16_t)((crc << 1) ^ 0x1021);
    } else {
      crc = (uint16_t)(crc << 1);
    }
  }
  return crc;
}
#else
static const uint16_t kCrcNibble[16] = {
    0x0000, 0x1021, 0x2042, 0x3063, 0x4084, 0x50A5, 0x60C6, 0x70E7,
    0x8108, 0x9129, 0xA14A, 0xB16B, 0xC18C, 0xD1AD, 0xE1CE, 0xF1EF,
};

uint16_t crc16_update(uint16_t crc, uint8_t byte) {
  crc ^= (uint16_t)((uint16_t)byte << 8);
  crc = (uint16_t)((crc << 4) ^ kCrcNibble[crc >> 12]);
  crc = (uint16_t)((crc << 4) ^ kCrcNibble[crc >> 12]);
  return crc;
}
#endif

uint16_t crc16(const uint8_t* data, size_t len, uint16_t crc) {
  for (size_t i = 0; i < len; i++) crc = crc16_update(crc, data[i]);
  return crc;
}

// ---------------------------------------------------------------- UART frame

size_t encode_frame(uint8_t type, uint8_t seq, const uint8_t* payload, uint8_t len,
                    uint8_t* out, size_t out_size) {
  if (len > MAX_PAYLOAD) return 0;
  size_t total = (size_t)FRAME_OVERHEAD + len;
  if (out == 0 || out_size < total) return 0;
  out[0] = FRAME_START;
  out[1] = len;
  out[2] = type;
  out[3] = seq;
  if (len) memcpy(out + 4, payload, len);
  uint16_t crc = crc16(out + 1, (size_t)3 + len);
  put_u16(out + 4 + len, crc);
  return total;
}

FrameDecoder::FrameDecoder()
    : frames(0), bad_header(0), bad_crc(0), skipped(0), overflow(0), n_(0) {}

void FrameDecoder::reset() { n_ = 0; }

void FrameDecoder::drop_front(uint8_t k) {
  if (k >= n_) {
    n_ = 0;
    return;
  }
  memmove(buf_, buf_ + k, (size_t)(n_ - k));
  n_ = (uint8_t)(n_ - k);
}

bool FrameDecoder::push(uint8_t b) {
  if (n_ >= FRAME_MAX) {
    overflow++;
    return false;
  }
  buf_[n_++] = b;
  return true;
}

bool FrameDecoder::poll(Message* out) {
  // The same loop as protocol.py's FrameDecoder.feed over the buffered bytes.
  while (n_ > 0) {
    if (buf_[0] != FRAME_START) {
      // Skip every leading non-marker byte in one move.
      uint8_t k = 1;
      while (k < n_ && buf_[k] != FRAME_START) k++;
      skipped += k;
      drop_front(k);
      continue;
    }
    if (n_ < 2) return false;
    uint8_t len = buf_[1];
    if (len > MAX_PAYLOAD) {
      bad_header++;
      drop_front(1);
      continue;
    }
    uint8_t total = (uint8_t)(FRAME_OVERHEAD + len);
    if (n_ < total) return false;
    uint16_t crc = crc16(buf_ + 1, (size_t)3 + len);
    if (crc != get_u16(buf_ + 4 + len)) {
      bad_crc++;
      drop_front(1);
      continue;
    }
    if (out) {
      out->type = buf_[2];
      out->seq = buf_[3];
      out->len = len;
      if (len) memcpy(out->payload, buf_ + 4, len);
    }
    frames++;
    drop_front(total);
    return true;
  }
  return false;
}

// -------------------------------------------------------------- UDP datagram

size_t encode_datagram(uint8_t type, uint64_t session, uint32_t seq, const uint8_t* payload, uint8_t len,
                       const LinkKey* key, uint8_t* out, size_t out_size) {
  if (len > MAX_PAYLOAD) return 0;
  bool tagged = key != 0 && key->len > 0;
  size_t body = (size_t)DGRAM_HEADER + len;
  size_t total = body + (tagged ? TAG_LEN : 0) + 2;
  if (out == 0 || out_size < total) return 0;
  out[0] = MAGIC0;
  out[1] = MAGIC1;
  out[2] = PROTO_VERSION;
  out[3] = type;
  out[4] = tagged ? FLAG_AUTH : 0;
  put_u64(out + 5, session);
  put_u32(out + 13, seq);
  if (len) memcpy(out + DGRAM_HEADER, payload, len);
  if (tagged) hmac_tag(key->data, key->len, out, body, out + body);
  put_u16(out + total - 2, crc16(out, total - 2));
  return total;
}

DgramStatus decode_datagram(const uint8_t* data, size_t len, Datagram* out) {
  if (data == 0 || len < DGRAM_OVERHEAD) return DGRAM_SHORT;
  if (data[0] != MAGIC0 || data[1] != MAGIC1) return DGRAM_MAGIC;
  if (data[2] != PROTO_VERSION) return DGRAM_VERSION;
  uint8_t flags = data[4];
  if (flags & (uint8_t)~FLAG_AUTH) return DGRAM_FLAGS;
  size_t min = (size_t)DGRAM_OVERHEAD + ((flags & FLAG_AUTH) ? TAG_LEN : 0);
  if (len < min) return DGRAM_SHORT;
  if (len > min + MAX_PAYLOAD) return DGRAM_TOO_LONG;
  if (crc16(data, len - 2) != get_u16(data + len - 2)) return DGRAM_CRC;
  if (out) {
    uint8_t n = (uint8_t)(len - min);
    out->type = data[3];
    out->flags = flags;
    out->session = get_u64(data + 5);
    out->seq = get_u32(data + 13);
    out->len = n;
    if (n) memcpy(out->payload, data + DGRAM_HEADER, n);
  }
  return DGRAM_OK;
}

bool datagram_tag_ok(const uint8_t* data, size_t len, const LinkKey& key) {
  if (key.len == 0 || len < (size_t)DGRAM_OVERHEAD + TAG_LEN) return false;
  size_t body = len - 2 - TAG_LEN;
  uint8_t want[TAG_LEN];
  hmac_tag(key.data, key.len, data, body, want);
  return tags_equal(want, data + body);
}

const char* dgram_status_name(DgramStatus s) {
  switch (s) {
    case DGRAM_OK: return "ok";
    case DGRAM_SHORT: return "short";
    case DGRAM_MAGIC: return "magic";
    case DGRAM_VERSION: return "version";
    case DGRAM_TOO_LONG: return "too_long";
    case DGRAM_CRC: return "crc";
    case DGRAM_FLAGS: return "flags";
  }
  return "?";
}

// ------------------------------------------------------------ sequence check

SeqTracker::SeqTracker()
    : has_last(false), first(0), last(0), window(0), accepted(0), duplicates(0), stale(0), reordered(0),
      far(0), lost(0) {}

void SeqTracker::reset() {
  has_last = false;
  first = last = 0;
  window = 0;
}

SeqVerdict SeqTracker::check(uint32_t seq) {
  if (!has_last) {
    has_last = true;
    first = last = seq;
    window = 1;
    accepted++;
    return SEQ_NEW;
  }
  uint32_t d = seq - last;
  if (d == 0) {
    duplicates++;
    return SEQ_DUPLICATE;
  }
  if (d < 0x80000000UL) {
    if (d > SEQ_JUMP_MAX) {   // beyond the bound: never moves the window
      far++;
      return SEQ_FAR;
    }
    lost += d - 1;
    window = d >= SEQ_WINDOW ? 1 : ((window << d) | 1);
    last = seq;
    accepted++;
    return SEQ_NEW;
  }
  uint32_t back = last - seq;
  // behind the first datagram of the session: never counted as lost
  if (back < SEQ_WINDOW && (uint32_t)(seq - first) < 0x80000000UL) {
    uint64_t bit = (uint64_t)1 << back;
    if (window & bit) {
      duplicates++;
      return SEQ_DUPLICATE;
    }
    window |= bit;
    lost--;
    reordered++;
    accepted++;
    return SEQ_REORDERED;
  }
  stale++;
  return SEQ_STALE;
}

}  // namespace rtod
