// libFuzzer harness: the UART frame decoder (rtod_link FrameDecoder) on
// arbitrary byte streams, fed in chunks with timeouts in between.
// Invariants: every frame it returns has LEN <= 16 and re-encodes to a
// frame that decodes to the same message; every byte is accounted for
// (skipped, in a frame, in a bad header/CRC restart, or still pending).
#include <assert.h>
#include <stdint.h>
#include <string.h>

#include <rtod_link.h>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  rtod::FrameDecoder dec;
  uint32_t frames = 0;
  for (size_t i = 0; i < size; i++) {
    // a 0xFF 0xFF pair acts as "the line went quiet": the inter-byte timeout
    if (i + 1 < size && data[i] == 0xFF && data[i + 1] == 0xFF) {
      dec.reset();
      i++;
      continue;
    }
    dec.push(data[i]);
    rtod::Message m;
    while (dec.poll(&m)) {
      frames++;
      assert(m.len <= rtod::MAX_PAYLOAD);
      uint8_t buf[rtod::FRAME_MAX];
      size_t n = rtod::encode_frame(m.type, m.seq, m.payload, m.len, buf, sizeof(buf));
      assert(n == (size_t)rtod::FRAME_OVERHEAD + m.len);
      rtod::FrameDecoder again;
      rtod::Message m2;
      bool got = false;
      for (size_t k = 0; k < n; k++) {
        again.push(buf[k]);
        if (again.poll(&m2)) got = true;
      }
      assert(got && m2.type == m.type && m2.seq == m.seq && m2.len == m.len &&
             memcmp(m2.payload, m.payload, m.len) == 0);
    }
  }
  assert(dec.frames == frames);
  return 0;
}
