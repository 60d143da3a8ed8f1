// USB console lines of the HUZZAH32 (format: README.md, "Console lines"),
// plain C++. Lines are formatted into a buffer and queued; the sketch drains
// the queue into Serial as far as Serial.availableForWrite() allows, so a
// print never blocks the bridge. A line that does not fit in the queue is
// skipped whole and counted.
#ifndef HUZZAH_CONSOLE_H
#define HUZZAH_CONSOLE_H

#include <stddef.h>
#include <stdint.h>

#include "bridge.h"

static const size_t CONSOLE_LINE_MAX = 1024;

class LineQueue {
 public:
  LineQueue(char* storage, size_t size) : skipped(0), lines(0), buf_(storage), size_(size), head_(0), fill_(0) {}
  // Queue a whole line (text without the newline; "\r\n" is added).
  // False (and `skipped` counted) if it does not fit.
  bool push_line(const char* text, size_t len);
  // Next contiguous run of queued bytes (at most max); 0 when empty.
  size_t peek(const char** data, size_t max) const;
  void consume(size_t n);
  size_t queued() const { return fill_; }
  size_t space() const { return size_ - fill_; }
  uint32_t skipped;
  uint32_t lines;

 private:
  char* buf_;
  size_t size_;
  size_t head_;
  size_t fill_;
};

struct ConsoleLinkInfo {
  bool wifi_up;
  uint8_t ip[4];
  uint32_t console_skipped;
};

// Each returns the line length (no newline), truncated to n - 1.
size_t format_event_line(char* out, size_t n, uint32_t now_ms, BridgeEvent ev, uint32_t a, uint32_t b);
size_t format_status_line(char* out, size_t n, uint32_t now_ms, const Bridge& br, const ConsoleLinkInfo& li);
size_t format_wifi_line(char* out, size_t n, uint32_t now_ms, bool up, const uint8_t ip[4]);
size_t format_wifi_retry_line(char* out, size_t n, uint32_t now_ms, uint32_t attempt, bool full_begin);
size_t format_boot_line(char* out, size_t n, uint32_t now_ms, bool ap_mode, const char* ssid,
                        const uint8_t ip[4], const uint8_t host_ip[4], uint16_t host_port,
                        uint16_t listen_port, bool open_ap, bool auth);
const char* event_name(BridgeEvent ev);

#endif
