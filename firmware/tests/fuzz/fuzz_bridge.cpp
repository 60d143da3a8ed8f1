// libFuzzer harness: the HUZZAH32 bridge logic (firmware/huzzah32/bridge.*)
// driven by an op stream: Romeo UART bytes, raw datagrams, well-formed
// datagrams of the open / an old / a new session (tagged or not, some with
// a flipped bit), the handshake with the bridge's own challenge, time
// passing (pulses, timeouts), a full UART TX buffer.
// Invariants, after every op: every datagram received is counted under
// exactly one outcome; every spike is a pulse, pending, or counted as a
// full queue; the spike line goes high only from low; nothing it sends is
// longer than DGRAM_MAX.
#include <assert.h>
#include <stdint.h>
#include <string.h>

#include <rtod_link.h>

#include "bridge.h"

namespace {

const uint8_t HOST_IP[4] = {192, 168, 4, 2};
const uint8_t KEY[] = "rtod-fuzz-key-0123456789";

struct FuzzIO : BridgeIO {
  bool pin = false;
  size_t room = 64;
  uint64_t rnd = 0x9E3779B97F4A7C15ull;
  uint64_t challenge = 0;   // the last SESSION_STATE challenge the bridge sent
  uint32_t sent = 0;
  const rtod::LinkKey* key = nullptr;
  bool udp_send(const uint8_t* data, size_t len) override {
    assert(len <= rtod::DGRAM_MAX);
    rtod::Datagram d;
    assert(rtod::decode_datagram(data, len, &d) == rtod::DGRAM_OK);   // it never sends a malformed one
    if (key) assert(rtod::datagram_tag_ok(data, len, *key));
    if (d.type == rtod::MSG_SESSION_STATE && d.len == rtod::LEN_SESSION_STATE && d.payload[0] == rtod::SESSION_CHALLENGE)
      challenge = rtod::get_u64(d.payload + 1);
    sent++;
    return true;
  }
  size_t uart_room() override { return room; }
  void uart_write(const uint8_t*, size_t len) override { assert(len <= room); }
  void spike_pin(bool high) override {
    assert(high != pin);
    pin = high;
  }
  uint64_t random64() override {
    rnd = rnd * 6364136223846793005ull + 1442695040888963407ull;
    return rnd;
  }
  void event(BridgeEvent ev, uint32_t, uint32_t) override { assert(ev < EV_COUNT); }
};

struct Reader {
  const uint8_t* p;
  size_t n;
  uint8_t u8() { return n ? (n--, *p++) : 0; }
  uint32_t u32() { return (uint32_t)u8() | ((uint32_t)u8() << 8) | ((uint32_t)u8() << 16) | ((uint32_t)u8() << 24); }
};

void check(const Bridge& b, const BridgeConfig& cfg) {
  const BridgeCounters& c = b.counters();
  assert(c.udp_rx == c.udp_foreign + c.udp_malformed + c.udp_unauth + c.udp_bad_tag + c.udp_tagged +
                         c.udp_old_session + c.session_rejected + c.udp_unopened + c.udp_duplicate + c.udp_stale +
                         c.udp_far + c.udp_accepted);
  assert(c.spikes_in == c.spikes_out + b.pulses_pending() + c.pulse_queue_full);
  assert(b.pulses_pending() <= cfg.pulse_queue_max);
  assert(c.udp_lost == b.host_seq().lost);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Reader r{data, size};
  const bool with_key = r.u8() & 1;
  const rtod::LinkKey key = {with_key ? KEY : nullptr, with_key ? sizeof(KEY) - 1 : 0};
  BridgeConfig cfg = {{192, 168, 4, 2}, 8889, 50, 50, 10, 8, 0x12345678u, 0, 50, key};
  FuzzIO io;
  io.key = with_key ? &key : nullptr;
  Bridge b(cfg, io);
  b.boot();
  uint32_t now_us = 0;
  uint64_t sessions[3] = {0x1111, 0x2222, 0x3333};
  uint32_t seqs[3] = {0, 0, 0};
  while (r.n) {
    uint8_t op = r.u8();
    switch (op % 7) {
      case 0:   // bytes from the Romeo
        for (uint8_t k = r.u8() % 24; k; k--) b.uart_rx(r.u8(), now_us / 1000u);
        break;
      case 1: {  // a raw datagram, from the host or a foreign peer
        uint8_t buf[64];
        size_t n = r.u8() % sizeof(buf);
        for (size_t k = 0; k < n; k++) buf[k] = r.u8();
        uint8_t ip[4] = {192, 168, 4, (uint8_t)((op & 0x80) ? 3 : 2)};
        b.udp_rx(ip, 8889, buf, n, now_us);
        break;
      }
      case 2:
      case 3: {  // a well-formed datagram of one of three sessions
        uint8_t which = r.u8() % 3;
        uint8_t type = r.u8();
        if (op & 0x10) type = rtod::MSG_SPIKE;
        if (op & 0x20) type = rtod::MSG_CMD_HEARTBEAT;
        uint8_t len = r.u8() % (rtod::MAX_PAYLOAD + 1);
        if (type == rtod::MSG_SPIKE && (op & 0x40)) len = rtod::LEN_SPIKE;
        uint8_t payload[rtod::MAX_PAYLOAD];
        for (uint8_t k = 0; k < len; k++) payload[k] = r.u8();
        uint32_t seq = (op & 0x08) ? r.u32() : seqs[which]++;
        uint8_t buf[rtod::DGRAM_MAX];
        bool tag = with_key ? !(op & 0x04) : (op & 0x04 && (r.u8() & 1));
        size_t n = rtod::encode_datagram(type, sessions[which], seq, payload, len, tag ? &key : nullptr, buf,
                                         sizeof(buf));
        if (n && (op & 0x80)) buf[r.u8() % n] ^= (uint8_t)(1u << (r.u8() & 7));   // a flipped bit
        if (n) b.udp_rx(HOST_IP, 8889, buf, n, now_us);
        break;
      }
      case 4: {  // the handshake: SESSION_OPEN with the bridge's last challenge (or 0)
        uint8_t which = r.u8() % 3;
        uint8_t p[rtod::LEN_SESSION_OPEN];
        rtod::put_u64(p, (op & 0x80) ? 0 : io.challenge);
        uint8_t buf[rtod::DGRAM_MAX];
        size_t n = rtod::encode_datagram(rtod::MSG_SESSION_OPEN, sessions[which], seqs[which]++, p, sizeof(p),
                                         with_key ? &key : nullptr, buf, sizeof(buf));
        b.udp_rx(HOST_IP, 8889, buf, n, now_us);
        break;
      }
      case 5:   // time passes
        now_us += (uint32_t)r.u8() * ((op & 0x80) ? 1000u : 7u);
        b.pulses(now_us);
        b.uart_check_timeout(now_us / 1000u);
        if (op & 0x40) b.send_status();
        break;
      case 6:   // the UART TX buffer fills or drains; a host restarts its session
        io.room = r.u8() % 64;
        if (op & 0x80) sessions[r.u8() % 3] += 0x10000;
        break;
    }
    check(b, cfg);
  }
  return 0;
}
