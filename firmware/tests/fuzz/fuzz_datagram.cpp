// libFuzzer harness: decode_datagram and the tag check on arbitrary bytes,
// with and without a key, and the u32 sequence tracker on the sequence
// numbers the input spells.
// Invariants: a datagram that decodes re-encodes to the same bytes (an
// untagged one; a tagged one when its tag verifies under the key); the
// tracker's counts add up (accepted + duplicates + stale = checks) and its
// window always holds the last accepted number.
#include <assert.h>
#include <stdint.h>
#include <string.h>

#include <rtod_link.h>

static const uint8_t KEY[] = "rtod-fuzz-key-0123456789";

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const rtod::LinkKey key = {KEY, sizeof(KEY) - 1};
  // half of the inputs get their CRC fixed up, so the checks after it
  // (flags, length with the tag, the tag itself) are explored too
  uint8_t fixed[64];
  if (size >= 3 && size <= sizeof(fixed) && (data[size - 1] & 1)) {
    memcpy(fixed, data, size);
    uint16_t crc = rtod::crc16(fixed, size - 2);
    fixed[size - 2] = (uint8_t)(crc & 0xFF);
    fixed[size - 1] = (uint8_t)(crc >> 8);
    data = fixed;
  }
  rtod::Datagram d;
  if (rtod::decode_datagram(data, size, &d) == rtod::DGRAM_OK) {
    assert(d.len <= rtod::MAX_PAYLOAD);
    bool tagged = (d.flags & rtod::FLAG_AUTH) != 0;
    bool ok = tagged ? rtod::datagram_tag_ok(data, size, key) : true;
    if (ok) {
      uint8_t buf[rtod::DGRAM_MAX];
      size_t n = rtod::encode_datagram(d.type, d.session, d.seq, d.payload, d.len, tagged ? &key : nullptr, buf,
                                       sizeof(buf));
      assert(n == size && memcmp(buf, data, n) == 0);
    }
  }
  // the sequence tracker on u32 numbers spelled by the input (4 bytes each)
  rtod::SeqTracker t;
  uint32_t checks = 0, accepted = 0, reordered = 0;
  for (size_t i = 0; i + 4 <= size; i += 4) {
    uint32_t s = rtod::get_u32(data + i);
    // small steps are the interesting ones: most numbers land near the last
    if (t.has_last && (data[i + 3] & 0x80) == 0) s = t.last + (uint32_t)(int32_t)(int8_t)data[i];
    uint32_t last = t.last, window = (uint32_t)t.window;
    bool had = t.has_last;
    rtod::SeqVerdict v = t.check(s);
    checks++;
    // a jump beyond SEQ_JUMP_MAX never moves the window (no single datagram locks the peer out)
    if (v == rtod::SEQ_FAR) assert(had && t.last == last && (uint32_t)t.window == window);
    if (v == rtod::SEQ_NEW && had) assert((uint32_t)(s - last) <= rtod::SEQ_JUMP_MAX);
    if (rtod::SeqTracker::accepted_verdict(v)) accepted++;
    if (v == rtod::SEQ_REORDERED) reordered++;
    assert(!t.has_last || (t.window & 1));   // the last accepted is always in the window
  }
  assert(t.accepted + t.duplicates + t.stale + t.far == checks);
  assert(t.accepted == accepted && t.reordered == reordered);
  return 0;
}
