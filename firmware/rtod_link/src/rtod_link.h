// rtod_link: the robot link protocol (docs/protocol.md), C++ side.
//
// Single source of truth for the firmware (both sketches) and the emulator's
// native build; firmware/rtod_link/python/rtod_link/protocol.py is the Python twin and
// firmware/rtod_link/test_vectors.json is checked by both.
//
// Plain C++: only <stdint.h>, <stddef.h>, <string.h>. No heap, no String,
// no Arduino.h, no floating point. Valid for avr-gcc 5.4 (-std=gnu++11).
#ifndef RTOD_LINK_H
#define RTOD_LINK_H

#include <stddef.h>
#include <stdint.h>

// The build's firmware id (firmware/build_id.py): the rig's builds (avr.mk,
// CMake, rtod flash) generate rtod_build_id.h; a build outside the rig (the
// Arduino IDE) has none and reports 0, "unknown".
#if defined(__has_include)
#if __has_include("rtod_build_id.h")
#include "rtod_build_id.h"
#endif
#endif
#ifndef RTOD_FIRMWARE_ID
#define RTOD_FIRMWARE_ID 0UL
#endif

namespace rtod {

// ------------------------------------------------------------------ constants
static const uint8_t PROTO_VERSION = 3;      // TLM_HELLO's proto version and the datagram VERSION
                                             // (3: TOF carries tof_seq, CMD_HEARTBEAT acknowledges it)
static const uint8_t FRAME_START = 0xA5;
static const uint8_t MAX_PAYLOAD = 16;
static const uint8_t FRAME_OVERHEAD = 6;     // start, len, type, seq, crc(2)
static const uint8_t FRAME_MAX = FRAME_OVERHEAD + MAX_PAYLOAD;   // 22
static const uint8_t MAGIC0 = 0x52;          // 'R'
static const uint8_t MAGIC1 = 0x54;          // 'T'
static const uint8_t DGRAM_HEADER = 17;      // magic(2), version, type, flags, session(8), seq(4)
static const uint8_t TAG_LEN = 8;            // truncated HMAC-SHA256 (FLAG_AUTH)
static const uint8_t DGRAM_OVERHEAD = DGRAM_HEADER + 2;                    // + crc(2): 19
static const uint8_t DGRAM_MAX = DGRAM_OVERHEAD + TAG_LEN + MAX_PAYLOAD;   // 43
static const uint8_t FLAG_AUTH = 0x01;       // an 8-byte tag follows the payload
static const uint16_t TOF_MAX_US = 5883;
static const uint8_t SEQ_WINDOW = 64;        // receive window of the u32 datagram sequence
// The largest forward jump of a datagram SEQ that is accepted: no further
// than the window, so that no single datagram (a spoofed one, without a key)
// can push the window past the genuine peer's next datagrams; a larger jump
// is `far`: dropped, counted, the window stays (docs/protocol.md).
static const uint32_t SEQ_JUMP_MAX = SEQ_WINDOW;
// A receiver that has accepted nothing for this long while datagrams of the
// open session keep arriving too far ahead resynchronises through a new session.
static const uint32_t SEQ_RESYNC_MS = 300;
static const uint32_t FIRMWARE_ID = (uint32_t)RTOD_FIRMWARE_ID;   // 0: built outside the rig

// Message types (docs/protocol.md, "Message types").
enum MsgType {
  MSG_TOF = 0x01,            // u16 tof_us, u16 tof_seq (the Romeo's ToF counter)
  MSG_SPIKE = 0x02,          // u32 t_ms, u8 neuron
  MSG_BRIDGE_STATUS = 0x03,  // u16 x 8: uart_bad, uart_lost, udp_bad, udp_lost, udp_rejected, udp_foreign,
                             //         spikes_out, not_sent
  MSG_ROMEO_STATUS = 0x04,   // u16 x 6: tx_dropped, rx_bad, cmd_ignored, stamps_lost, rx_lost, failsafe_stops
  MSG_BRIDGE_IDENT = 0x05,   // u8 proto version, u8 wifi mode, u32 firmware id (answer to CMD_HELLO)
  MSG_CMD_SYNTH = 0x10,      // u8 mode, u16 a, u16 b, u16 step          (test builds)
  MSG_CMD_TELEMETRY = 0x11,  // u8 mask                                   (test builds)
  MSG_CMD_HELLO = 0x12,      // (empty): who are you? -> BRIDGE_IDENT + TLM_IDENT (all builds)
  MSG_CMD_RESET = 0x13,      // (empty): back to the boot state; the bridge then closes the session (all builds)
  MSG_CMD_HEARTBEAT = 0x18,  // u16 tof_ack, u8 flags: the host is alive (every 100 ms) and the newest ToF it
                             // received (flags bit 0: tof_ack valid); the Romeo's fail-safe
  MSG_TLM_SPIKE = 0x20,      // u32 millis, u32 micros, u16 spike count   (test builds)
  MSG_TLM_MOTOR = 0x21,      // u8 state, u32 millis                      (test builds)
  MSG_TLM_SENT = 0x22,       // u16 tof_us, u32 millis                    (test builds)
  MSG_TLM_HELLO = 0x23,      // u8 build, u8 proto version                (once at boot)
  MSG_TLM_IDENT = 0x24,      // u8 build, u8 proto version, u32 firmware id (answer to CMD_HELLO)
  MSG_TLM_RAW = 0x25,        // u16 ping, u16 echo_us, u16 delay_us, u32 micros (test builds)
  MSG_SESSION_OPEN = 0x30,   // host -> bridge: u64 challenge (0 when none known yet)
  MSG_SESSION_STATE = 0x31,  // bridge -> host: u8 state, u64 challenge, u32 echoed host seq
  MSG_BRIDGE_HELLO = 0x32,   // bridge -> Romeo (UART, at boot): u8 proto version
  // the multi-sonar extension (docs/protocol.md "Several sonars"; a one-sonar Romeo never sends these)
  MSG_TLM_SONARS = 0x33,     // u8 extension version, u8 sonars (after TLM_HELLO, at boot and reset)
  MSG_TOF_SONAR = 0x34       // u16 tof_us, u16 tof_seq, u8 sonar index (0 centre, 1 left, 2 right)
};

// Payload sizes of the known types.
static const uint8_t LEN_TOF = 4;
static const uint8_t LEN_SPIKE = 5;
static const uint8_t LEN_BRIDGE_STATUS = 16;
static const uint8_t LEN_ROMEO_STATUS = 12;
static const uint8_t LEN_CMD_SYNTH = 7;
static const uint8_t LEN_CMD_TELEMETRY = 1;
static const uint8_t LEN_TLM_SPIKE = 10;
static const uint8_t LEN_TLM_MOTOR = 5;
static const uint8_t LEN_TLM_SENT = 6;
static const uint8_t LEN_TLM_HELLO = 2;
static const uint8_t LEN_BRIDGE_IDENT = 6;
static const uint8_t LEN_CMD_HELLO = 0;
static const uint8_t LEN_CMD_HEARTBEAT = 3;
static const uint8_t HEARTBEAT_ACK_VALID = 0x01;   // CMD_HEARTBEAT flags: tof_ack holds a received ToF's tof_seq
static const uint8_t LEN_CMD_RESET = 0;
static const uint8_t LEN_TLM_IDENT = 6;
static const uint8_t LEN_TLM_RAW = 10;
static const uint8_t LEN_SESSION_OPEN = 8;
static const uint8_t LEN_SESSION_STATE = 13;
static const uint8_t LEN_BRIDGE_HELLO = 1;
static const uint8_t LEN_TLM_SONARS = 2;
static const uint8_t LEN_TOF_SONAR = 5;

// The multi-sonar extension: its version (TLM_SONARS), the sonar indices of
// TOF_SONAR, and the spike's sonar as the bridge's side lines carry it (the
// SPIKE datagram's neuron field, its low two bits; 0: the one-sonar robot).
static const uint8_t SONAR_EXT_VERSION = 1;
static const uint8_t SONAR_CENTRE = 0;
static const uint8_t SONAR_LEFT = 1;
static const uint8_t SONAR_RIGHT = 2;
static const uint8_t SIDE_CODE_MASK = 0x03;

// SESSION_STATE states
static const uint8_t SESSION_CHALLENGE = 0;   // the datagram's session is not open here: open it with this challenge
static const uint8_t SESSION_ACCEPTED = 1;    // the datagram's session is open

// CMD_* types occupy 0x10..0x1F: the bridge re-frames any of them.
inline bool is_cmd_type(uint8_t t) { return (t & 0xF0) == 0x10; }

enum SynthMode { SYNTH_SENSOR = 0, SYNTH_FIXED = 1, SYNTH_TRIANGLE = 2, SYNTH_RAMP = 3 };
enum MotorState { MOTOR_FORWARD = 0, MOTOR_TURN_RIGHT = 1, MOTOR_STOPPED = 2, MOTOR_TURN_LEFT = 3 };

// CMD_TELEMETRY mask bits
static const uint8_t TLM_BIT_SPIKES = 0x01;
static const uint8_t TLM_BIT_MOTOR = 0x02;
static const uint8_t TLM_BIT_SENT = 0x04;
static const uint8_t TLM_BIT_RAW = 0x08;   // TLM_RAW: the raw echo of every ping (replay recordings)

// TLM_HELLO build byte
static const uint8_t BUILD_PRODUCTION = 0;
static const uint8_t BUILD_TEST = 1;

// ------------------------------------------------------- little-endian helpers
inline void put_u16(uint8_t* p, uint16_t v) {
  p[0] = (uint8_t)(v & 0xFF);
  p[1] = (uint8_t)(v >> 8);
}
inline void put_u32(uint8_t* p, uint32_t v) {
  p[0] = (uint8_t)(v & 0xFF);
  p[1] = (uint8_t)((v >> 8) & 0xFF);
  p[2] = (uint8_t)((v >> 16) & 0xFF);
  p[3] = (uint8_t)(v >> 24);
}
inline void put_u64(uint8_t* p, uint64_t v) {
  put_u32(p, (uint32_t)(v & 0xFFFFFFFFu));
  put_u32(p + 4, (uint32_t)(v >> 32));
}
inline uint16_t get_u16(const uint8_t* p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
inline uint32_t get_u32(const uint8_t* p) {
  return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
inline uint64_t get_u64(const uint8_t* p) { return (uint64_t)get_u32(p) | ((uint64_t)get_u32(p + 4) << 32); }

// ------------------------------------------------------------------------ CRC
// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final XOR.
uint16_t crc16_update(uint16_t crc, uint8_t byte);
uint16_t crc16(const uint8_t* data, size_t len, uint16_t crc = 0xFFFF);

// -------------------------------------------------------------------- message
// One decoded UART frame (seq is the sender's u8 counter).
struct Message {
  uint8_t type;
  uint8_t len;
  uint16_t seq;
  uint8_t payload[MAX_PAYLOAD];
};

// ----------------------------------------------------------------- UART frame
// Writes one frame into out. Returns its length (6 + len), or 0 when len > 16
// or out_size is too small (nothing written then).
size_t encode_frame(uint8_t type, uint8_t seq, const uint8_t* payload, uint8_t len,
                    uint8_t* out, size_t out_size);

// Byte-at-a-time receiver with resynchronisation; same semantics and counters
// as protocol.py's FrameDecoder:
//  - a byte that is not 0xA5 while hunting counts as `skipped`;
//  - LEN > 16: `bad_header`, hunt again from the byte after the marker;
//  - CRC failure: `bad_crc`, hunt again from the byte after the failed marker
//    (bytes already received are rescanned, so a frame hidden inside garbage
//    is still found).
// Usage (always drain after each byte):
//     dec.push(b);
//     while (dec.poll(&msg)) handle(msg);
// One push can complete more than one frame (only after a CRC failure, when
// the rescanned bytes hold complete frames), hence the poll loop.
class FrameDecoder {
 public:
  FrameDecoder();
  // Append one received byte. Returns false (byte dropped, `overflow`
  // counted) only if the caller did not drain poll() before.
  bool push(uint8_t b);
  // Scan the buffered bytes; true with *out filled when a frame is complete.
  bool poll(Message* out);
  // Abandon a partial frame (inter-byte timeout). Counters are kept.
  void reset();
  // True while a partial frame (a start marker and maybe more) is buffered:
  // a timeout now would abandon it.
  bool pending() const { return n_ != 0; }
  uint8_t buffered() const { return n_; }

  uint32_t frames;
  uint32_t bad_header;
  uint32_t bad_crc;
  uint32_t skipped;
  uint32_t overflow;

 private:
  void drop_front(uint8_t k);
  uint8_t buf_[FRAME_MAX];
  uint8_t n_;
};

// The u8 frame sequence of one UART sender, as its receiver follows it: a
// gap of d means d - 1 frames were lost. A sender's boot frame (TLM_HELLO
// from the Romeo, BRIDGE_HELLO from the bridge) restarts the count, so a
// board that resets is not mistaken for a loss. (A UART neither duplicates
// nor reorders; gaps of more than 255 frames cannot be told apart.)
class FrameSeq {
 public:
  FrameSeq() : lost(0), has_last_(false), last_(0) {}
  // One received frame; returns the frames lost just before it.
  uint8_t check(uint8_t seq, bool restart) {
    uint8_t gap = 0;
    if (has_last_ && !restart) {
      uint8_t d = (uint8_t)(seq - last_);
      if (d > 1) gap = (uint8_t)(d - 1);
    }
    has_last_ = true;
    last_ = seq;
    lost += gap;
    return gap;
  }
  uint32_t lost;

 private:
  bool has_last_;
  uint8_t last_;
};

// -------------------------------------------------------------- UDP datagram
// Link key for datagram authentication: HMAC-SHA256 over the datagram's
// header and payload, truncated to TAG_LEN bytes (rtod_auth.h). len 0 = no
// key: datagrams go untagged and a tagged one is refused.
struct LinkKey {
  const uint8_t* data;
  size_t len;
};

// One decoded datagram.
struct Datagram {
  uint8_t type;
  uint8_t flags;
  uint8_t len;
  uint32_t seq;
  uint64_t session;
  uint8_t payload[MAX_PAYLOAD];
};

enum DgramStatus {
  DGRAM_OK = 0,
  DGRAM_SHORT = 1,     // fewer bytes than its header, tag and CRC
  DGRAM_MAGIC = 2,     // not 'R' 'T'
  DGRAM_VERSION = 3,   // VERSION != 2
  DGRAM_TOO_LONG = 4,  // more than 16 payload bytes
  DGRAM_CRC = 5,       // checksum mismatch
  DGRAM_FLAGS = 6      // unknown flag bits
};
// Checks in this order: short (< 19), magic, version, flags, short (with the
// tag), too_long, crc (as protocol.py). The tag is not checked here: see
// datagram_tag_ok.
DgramStatus decode_datagram(const uint8_t* data, size_t len, Datagram* out);
// Writes one datagram into out, tagged when key.len > 0 (key may be null).
// Returns its length (19 + len, + 8 with a tag) or 0 when len > 16 or
// out_size is too small.
size_t encode_datagram(uint8_t type, uint64_t session, uint32_t seq, const uint8_t* payload, uint8_t len,
                       const LinkKey* key, uint8_t* out, size_t out_size);
// A datagram that decode_datagram accepted with FLAG_AUTH: does its tag
// verify under key (constant-time compare)?
bool datagram_tag_ok(const uint8_t* data, size_t len, const LinkKey& key);
// "ok", "short", "magic", "version", "too_long", "crc", "flags" (protocol.py's reasons).
const char* dgram_status_name(DgramStatus s);

// ------------------------------------------------------------ sequence check
enum SeqVerdict { SEQ_NEW = 0, SEQ_DUPLICATE = 1, SEQ_STALE = 2, SEQ_REORDERED = 3, SEQ_FAR = 4 };

// Receiver-side check of one peer's u32 datagram sequence within one
// session (docs/protocol.md, "Sequence rules"): d = (seq - last) mod 2^32;
// first: new; d == 0: duplicate; 1 <= d <= SEQ_JUMP_MAX: new (d - 1
// counted lost); SEQ_JUMP_MAX < d < 2^31: far (dropped, the window stays);
// behind by 1..63 and not yet seen: reordered (accepted; one fewer lost),
// seen: duplicate; further behind, or before the first: stale. Every
// replay of an accepted datagram is a duplicate or stale, at any age.
class SeqTracker {
 public:
  SeqTracker();
  SeqVerdict check(uint32_t seq);
  static bool accepted_verdict(SeqVerdict v) { return v == SEQ_NEW || v == SEQ_REORDERED; }
  void reset();           // forget the peer (next datagram is "first"); counters kept
  bool has_last;
  uint32_t first;
  uint32_t last;
  uint64_t window;        // bit i: seq last - i accepted
  uint32_t accepted;
  uint32_t duplicates;
  uint32_t stale;
  uint32_t reordered;
  uint32_t far;           // forward jumps beyond SEQ_JUMP_MAX (rejected)
  uint32_t lost;          // gaps not (yet) filled by a reordered datagram
};

}  // namespace rtod

#endif  // RTOD_LINK_H
