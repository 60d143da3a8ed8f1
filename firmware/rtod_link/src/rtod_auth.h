// rtod_auth: HMAC-SHA256 for the link's datagram tags (docs/protocol.md,
// "Authentication").
//
// One interface, two implementations: on the ESP32 (the real HUZZAH32
// build) it is mbedTLS's HMAC, which ships with arduino-esp32; everywhere
// else (the rig's native boards, the firmware's native tests and fuzzers)
// it is the library's own SHA-256 (FIPS 180-4) and HMAC (RFC 2104), checked
// against the RFC 4231 test vectors (firmware/tests). The Romeo never uses
// it (its link is the UART); with -ffunction-sections and --gc-sections the
// AVR image carries none of it.
#ifndef RTOD_AUTH_H
#define RTOD_AUTH_H

#include <stddef.h>
#include <stdint.h>

// The real ESP32 build uses mbedTLS; the native builds (RTOD_NATIVE) and
// plain host compilers use the own SHA-256.
#if defined(ARDUINO_ARCH_ESP32) && !defined(RTOD_NATIVE)
#define RTOD_AUTH_MBEDTLS 1
#endif

namespace rtod {

static const uint8_t SHA256_LEN = 32;

// HMAC-SHA256(key, msg) into out[32].
void hmac_sha256(const uint8_t* key, size_t key_len, const uint8_t* msg, size_t msg_len, uint8_t out[32]);
// The datagram tag: the first 8 bytes of HMAC-SHA256(key, msg).
void hmac_tag(const uint8_t* key, size_t key_len, const uint8_t* msg, size_t msg_len, uint8_t tag[8]);
// Constant-time comparison of two 8-byte tags.
bool tags_equal(const uint8_t a[8], const uint8_t b[8]);

#if !defined(RTOD_AUTH_MBEDTLS)
// The own SHA-256 (not built on the ESP32, which uses mbedTLS).
class Sha256 {
 public:
  Sha256();
  void update(const uint8_t* data, size_t len);
  void finish(uint8_t out[32]);

 private:
  void block(const uint8_t* p);
  uint32_t h_[8];
  uint8_t buf_[64];
  uint8_t fill_;
  uint64_t bytes_;
};
#endif

}  // namespace rtod

#endif  // RTOD_AUTH_H
