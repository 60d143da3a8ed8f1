// rtod_link: see rtod_link.h and docs/protocol.md.
#include "rtod_link.h"

#include <string.h>

namespace rtod {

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

size_t encode_datagram(uint8_t type, uint16_t seq, const uint8_t* payload, uint8_t len,
                       uint8_t* out, size_t out_size) {
  if (len > MAX_PAYLOAD) return 0;
  size_t total = (size_t)DGRAM_OVERHEAD + len;
  if (out == 0 || out_size < total) return 0;
  out[0] = MAGIC0;
  out[1] = MAGIC1;
  out[2] = PROTO_VERSION;
  out[3] = type;
  put_u16(out + 4, seq);
  if (len) memcpy(out + 6, payload, len);
  put_u16(out + 6 + len, crc16(out, (size_t)6 + len));
  return total;
}

DgramStatus decode_datagram(const uint8_t* data, size_t len, Message* out) {
  if (data == 0 || len < DGRAM_OVERHEAD) return DGRAM_SHORT;
  if (data[0] != MAGIC0 || data[1] != MAGIC1) return DGRAM_MAGIC;
  if (data[2] != PROTO_VERSION) return DGRAM_VERSION;
  if (len > DGRAM_MAX) return DGRAM_TOO_LONG;
  if (crc16(data, len - 2) != get_u16(data + len - 2)) return DGRAM_CRC;
  if (out) {
    uint8_t n = (uint8_t)(len - DGRAM_OVERHEAD);
    out->type = data[3];
    out->seq = get_u16(data + 4);
    out->len = n;
    if (n) memcpy(out->payload, data + 6, n);
  }
  return DGRAM_OK;
}

const char* dgram_status_name(DgramStatus s) {
  switch (s) {
    case DGRAM_OK: return "ok";
    case DGRAM_SHORT: return "short";
    case DGRAM_MAGIC: return "magic";
    case DGRAM_VERSION: return "version";
    case DGRAM_TOO_LONG: return "too_long";
    case DGRAM_CRC: return "crc";
  }
  return "?";
}

// ------------------------------------------------------------ sequence check

SeqTracker::SeqTracker()
    : has_last(false), last(0), accepted(0), duplicates(0), stale(0), resyncs(0), lost(0) {}

void SeqTracker::reset() {
  has_last = false;
  last = 0;
}

SeqVerdict SeqTracker::check(uint16_t seq) {
  if (!has_last) {
    has_last = true;
    last = seq;
    accepted++;
    return SEQ_NEW;
  }
  uint16_t d = (uint16_t)(seq - last);
  if (d == 0) {
    duplicates++;
    return SEQ_DUPLICATE;
  }
  if (d < 0x8000u) {
    lost += (uint32_t)(d - 1u);
    last = seq;
    accepted++;
    return SEQ_NEW;
  }
  if ((uint32_t)(0x10000UL - d) <= STALE_WINDOW) {
    stale++;
    return SEQ_STALE;
  }
  resyncs++;
  last = seq;
  accepted++;
  return SEQ_RESYNC;
}

}  // namespace rtod
