// Native unit tests of the firmware's plain-C++ units: MaxHits, Drive (with the fail-safe),
// Synth, SpikeRing (romeo_ble/), Bridge and console (huzzah32/), plus
// FrameDecoder edge cases. Each TEST(name) is one pytest case
// (firmware/tests/test_units.py runs `unit_tests NAME`).
//   unit_tests            run all
//   unit_tests NAME...    run the named tests
//   unit_tests --list     print the names
//   unit_tests --console-samples   print sample console lines
#include <cstdio>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include <rtod_link.h>

#include "../../huzzah32/bridge.h"
#include "../../huzzah32/console.h"
#include "../../romeo_ble/drive.h"
#include "../../romeo_ble/link_rx.h"
#include "../../romeo_ble/uplink_ack.h"
#include "../../romeo_ble/maxhits.h"
#include "../../romeo_ble/spike_ring.h"
#include "../../romeo_ble/synth.h"
#include "../../romeo_multi/side_drive.h"

// ------------------------------------------------------------ tiny harness
typedef void (*TestFn)();
struct TestCase {
  const char* name;
  TestFn fn;
};
static std::vector<TestCase>& registry() {
  static std::vector<TestCase> r;
  return r;
}
struct Registrar {
  Registrar(const char* n, TestFn f) { registry().push_back(TestCase{n, f}); }
};
static int g_failures = 0;
#define TEST(name)                                  \
  static void test_##name();                        \
  static Registrar reg_##name(#name, test_##name);  \
  static void test_##name()
#define CHECK(cond)                                                          \
  do {                                                                       \
    if (!(cond)) {                                                           \
      std::printf("  %s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      g_failures++;                                                          \
    }                                                                        \
  } while (0)
#define CHECK_EQ(a, b)                                                                        \
  do {                                                                                        \
    long long va_ = (long long)(a), vb_ = (long long)(b);                                     \
    if (va_ != vb_) {                                                                         \
      std::printf("  %s:%d: CHECK_EQ failed: %s == %lld, %s == %lld\n", __FILE__, __LINE__, #a, \
                  va_, #b, vb_);                                                              \
      g_failures++;                                                                           \
    }                                                                                         \
  } while (0)

// ================================================================= MaxHits

// Push values; return the values sent.
static std::vector<uint16_t> feed(MaxHits& f, const std::vector<uint16_t>& vals) {
  std::vector<uint16_t> out;
  for (uint16_t v : vals) {
    uint16_t o = 0xFFFF;
    if (f.push(v, &o)) out.push_back(o);
  }
  return out;
}

TEST(maxhits_consistent_readings_send_first) {
  MaxHits f(4, 120);
  uint16_t o = 0;
  CHECK(!f.push(1000, &o));
  CHECK(!f.push(1010, &o));
  CHECK(!f.push(990, &o));
  CHECK(f.push(1050, &o));
  CHECK_EQ(o, 1000);   // `first` is sent, not the last or the mean
  CHECK_EQ(f.hits(), 0);
  std::vector<uint16_t> s = feed(f, {2000, 2001, 2002, 2003, 2004, 2005, 2006, 2007});
  CHECK_EQ(s.size(), 2u);
  CHECK_EQ(s[0], 2000);
  CHECK_EQ(s[1], 2004);   // the count starts from zero after each send
}

TEST(maxhits_single_outlier_restarts_from_outlier) {
  MaxHits f(4, 120);
  std::vector<uint16_t> s = feed(f, {1000, 1000, 1000, 3000});
  CHECK(s.empty());
  CHECK_EQ(f.first(), 3000);
  CHECK_EQ(f.hits(), 1);
  s = feed(f, {3000, 3000});
  CHECK(s.empty());
  s = feed(f, {3010});
  CHECK_EQ(s.size(), 1u);
  CHECK_EQ(s[0], 3000);
}

TEST(maxhits_outlier_then_back_restarts_again) {
  MaxHits f(4, 120);
  // 1000 x3, a 3000 outlier, then 1000 again: 1000 restarts the count too.
  std::vector<uint16_t> s = feed(f, {1000, 1000, 1000, 3000, 1000, 1000, 1000});
  CHECK(s.empty());
  s = feed(f, {1000});
  CHECK_EQ(s.size(), 1u);
  CHECK_EQ(s[0], 1000);
}

TEST(maxhits_alternating_values_never_send) {
  MaxHits f(4, 120);
  std::vector<uint16_t> v;
  for (int i = 0; i < 40; i++) v.push_back(i % 2 ? 1500 : 1000);
  CHECK(feed(f, v).empty());
  CHECK_EQ(f.hits(), 1);
}

TEST(maxhits_exactly_at_max_error_is_consistent) {
  MaxHits f(4, 120);
  std::vector<uint16_t> s = feed(f, {1000, 1120, 880, 1120});
  CHECK_EQ(s.size(), 1u);
  CHECK_EQ(s[0], 1000);
}

TEST(maxhits_one_past_max_error_restarts) {
  MaxHits f(4, 120);
  CHECK(feed(f, {1000, 1121}).empty());
  CHECK_EQ(f.first(), 1121);
  CHECK_EQ(f.hits(), 1);
  MaxHits g(4, 120);
  CHECK(feed(g, {1000, 1000, 879}).empty());
  CHECK_EQ(g.first(), 879);
  CHECK_EQ(g.hits(), 1);
  // comparisons are against `first`, not the previous reading
  MaxHits h(4, 120);
  CHECK(feed(h, {1000, 1100, 1200}).empty());
  CHECK_EQ(h.first(), 1200);
}

TEST(maxhits_no_echo_clamps_to_far_never_zero) {
  CHECK_EQ(clamp_echo(0, 5883), 5883);
  CHECK_EQ(clamp_echo(5884, 5883), 5883);
  CHECK_EQ(clamp_echo(38000, 5883), 5883);
  CHECK_EQ(clamp_echo(100000000UL, 5883), 5883);
  CHECK_EQ(clamp_echo(5883, 5883), 5883);
  CHECK_EQ(clamp_echo(1, 5883), 1);
  CHECK_EQ(clamp_echo(1470, 5883), 1470);
  MaxHits f(4, 120);
  std::vector<uint16_t> s = feed(f, {clamp_echo(0, 5883), clamp_echo(0, 5883), clamp_echo(40000, 5883),
                                     clamp_echo(0, 5883)});
  CHECK_EQ(s.size(), 1u);
  CHECK_EQ(s[0], 5883);
  // a real far echo and no echo are consistent with each other
  MaxHits g(4, 120);
  s = feed(g, {5800, clamp_echo(0, 5883), 5883, clamp_echo(7000, 5883)});
  CHECK_EQ(s.size(), 1u);
  CHECK_EQ(s[0], 5800);
}

TEST(maxhits_no_unsigned_underflow) {
  MaxHits f(4, 120);
  CHECK(feed(f, {50, 5883}).empty());   // |5883 - 50| is large, not a wrapped small number
  CHECK_EQ(f.first(), 5883);
  MaxHits g(4, 120);
  CHECK(feed(g, {5883, 50}).empty());
  CHECK_EQ(g.first(), 50);
}

TEST(maxhits_reset_clears_count) {
  MaxHits f(4, 120);
  feed(f, {1000, 1000, 1000});
  f.reset();
  CHECK(feed(f, {1000, 1000, 1000}).empty());
  CHECK_EQ(feed(f, {1000}).size(), 1u);
}

TEST(maxhits_fresh_filter_counts_small_readings_from_zero) {
  MaxHits f(4, 120);
  CHECK_EQ(f.hits(), 0);
  CHECK_EQ(f.first(), 0);
  // readings close to the sensor (< max_error): the first one is the
  // reference, not a comparison against an initial 0
  std::vector<uint16_t> s = feed(f, {100, 100, 100});
  CHECK(s.empty());
  s = feed(f, {100});
  CHECK_EQ(s.size(), 1u);
  CHECK_EQ(s[0], 100);
}

TEST(maxhits_zero_max_hits_sends_every_reading) {
  MaxHits f(0, 120);   // 0 is taken as 1: every reading is its own group
  std::vector<uint16_t> s = feed(f, {1000, 1000, 3000});
  CHECK_EQ(s.size(), 3u);
  CHECK_EQ(s[1], 1000);
  CHECK_EQ(s[2], 3000);
  CHECK_EQ(f.hits(), 0);
}

TEST(maxhits_send_without_out_pointer) {
  MaxHits f(4, 120);
  CHECK(!f.push(1000, nullptr));
  CHECK(!f.push(1000, nullptr));
  CHECK(!f.push(1000, nullptr));
  CHECK(f.push(1000, nullptr));   // still a send; nothing written
  CHECK_EQ(f.hits(), 0);
}

// =============================================================== UplinkAck

TEST(uplink_on_time_while_acknowledged) {
  UplinkAck<32> u(300, 1000);
  CHECK(!u.late(0));
  for (uint32_t t = 0; t < 10000; t += 240) {   // a ToF every 240 ms, acknowledged 100 ms later
    uint16_t seq = u.next_seq();
    u.sent(t);
    CHECK(!u.late(t + 99));
    u.acked(seq);
    CHECK_EQ(u.pending(), 0);
    CHECK(!u.late(t + 239));
  }
}

TEST(uplink_late_one_limit_after_the_last_acknowledged_tof) {
  UplinkAck<32> u(300, 1000);
  u.sent(1000);
  u.acked(0);                         // the ToF of 1000 got through
  for (uint32_t t = 1240; t < 5000; t += 240) u.sent(t);   // none of these
  CHECK(!u.late(1999));
  CHECK(u.late(2000));                // 1000 ms after the last one the host heard
  u.acked((uint16_t)(u.next_seq() - 1));   // the uplink is back: all acknowledged
  CHECK(!u.late(5000));
}

TEST(uplink_grace_after_a_quiet_spell_and_ignores_acks_from_before_a_reset) {
  UplinkAck<32> u(300, 1000);
  u.sent(0);
  u.acked(0);
  u.sent(5000);                       // the first ToF for 5 s: not late before the host could answer
  CHECK(!u.late(5299));
  CHECK(u.late(5300));
  u.acked(7);                         // ahead of anything sent (a host remembering an older boot): ignored
  CHECK_EQ(u.pending(), 1);
  u.acked(1);
  CHECK_EQ(u.pending(), 0);
}

TEST(uplink_more_than_the_ring_waiting_is_late_and_a_fresh_ack_clears_it) {
  UplinkAck<32> u(300, 1000);
  for (uint32_t k = 0; k < 40; k++) u.sent(k * 60);
  CHECK(u.late(40 * 60));
  u.acked(39);
  CHECK(!u.late(40 * 60));
  CHECK_EQ(u.acks(), 1u);
}

TEST(drive_stops_when_the_uplink_is_late_and_restarts_when_it_is_not) {
  Drive d(500, 1000);
  d.host_heard(0);
  CHECK(!d.update(100, false));
  CHECK(d.update(200, true));                 // heartbeats fine, uplink late: stop
  CHECK_EQ(d.state(), DRIVE_STOPPED);
  CHECK(!d.host_heard(300, true));            // a heartbeat, uplink still late: stays stopped
  CHECK(d.host_heard(400, false));            // fresh acknowledgement: forward again
  CHECK_EQ(d.state(), DRIVE_FORWARD);
  CHECK_EQ(d.failsafe_stops(), 1u);
}

// =================================================================== Drive

static const uint32_t NEVER_SILENT = 0xFFFFFFFFUL;   // fail-safe out of the way of these tests

TEST(drive_starts_forward_and_turns_on_spike) {
  Drive d(500, NEVER_SILENT);
  CHECK_EQ(d.state(), DRIVE_FORWARD);
  CHECK(!d.update(100000));
  CHECK(d.spike(1000));
  CHECK_EQ(d.state(), DRIVE_TURN_RIGHT);
  MotorOutputs o = drive_outputs(d.state(), 150, 120);
  CHECK_EQ(o.m1_dir, 1);   // M1 forward
  CHECK_EQ(o.m2_dir, 0);   // M2 backward
  CHECK_EQ(o.m1_pwm, 120);
  CHECK_EQ(o.m2_pwm, 120);
  o = drive_outputs(DRIVE_FORWARD, 150, 120);
  CHECK_EQ(o.m1_dir, 1);
  CHECK_EQ(o.m2_dir, 1);
  CHECK_EQ(o.m1_pwm, 150);
  CHECK_EQ(o.m2_pwm, 150);
  o = drive_outputs(DRIVE_STOPPED, 150, 120);
  CHECK_EQ(o.m1_pwm, 0);
  CHECK_EQ(o.m2_pwm, 0);
}

TEST(drive_forward_exactly_at_last_plus_timeout) {
  Drive d(500, NEVER_SILENT);
  d.spike(1000);
  CHECK(!d.update(1000));
  CHECK(!d.update(1499));
  CHECK_EQ(d.state(), DRIVE_TURN_RIGHT);
  CHECK(d.update(1500));
  CHECK_EQ(d.state(), DRIVE_FORWARD);
  CHECK(!d.update(1501));
}

TEST(drive_timeout_restarts_at_every_spike) {
  Drive d(500, NEVER_SILENT);
  CHECK(d.spike(1000));
  CHECK(!d.spike(1400));   // still turning: no state change, timeout restarted
  CHECK(!d.update(1500));
  CHECK(!d.spike(1800));
  CHECK(!d.update(2299));
  CHECK_EQ(d.state(), DRIVE_TURN_RIGHT);
  CHECK(d.update(2300));
  CHECK_EQ(d.state(), DRIVE_FORWARD);
  CHECK_EQ(d.spikes(), 3u);
  CHECK(d.spike(2400));   // a new spike after going forward turns again
  CHECK_EQ(d.state(), DRIVE_TURN_RIGHT);
  CHECK(d.update(2900));
}

TEST(drive_spike_stamp_used_not_handling_time) {
  Drive d(500, NEVER_SILENT);
  d.spike(1000);   // edge at 1000, handled later (e.g. after a 10 ms pulseIn)
  CHECK(d.update(1500));
}

TEST(drive_older_stamp_does_not_move_timeout_back) {
  Drive d(500, NEVER_SILENT);
  d.spike(1000);
  d.spike(1300);
  d.spike(1200);   // handled late, older than the newest
  CHECK_EQ(d.last_spike_ms(), 1300u);
  CHECK(!d.update(1799));
  CHECK(d.update(1800));
}

TEST(drive_millis_wraparound) {
  Drive d(500, NEVER_SILENT);
  uint32_t t = 0xFFFFFF00UL;   // 256 ms before millis() wraps
  d.host_heard(t);
  CHECK(d.spike(t));
  CHECK(!d.update(0xFFFFFFFFUL));
  CHECK(!d.update(243));   // t + 499 after the wrap
  CHECK_EQ(d.state(), DRIVE_TURN_RIGHT);
  CHECK(d.update(244));    // t + 500
  CHECK_EQ(d.state(), DRIVE_FORWARD);
  // a spike just before the wrap restarting a timeout across it
  Drive e(500, NEVER_SILENT);
  e.host_heard(0xFFFFFE00UL);
  e.spike(0xFFFFFE00UL);
  e.spike(0xFFFFFFF0UL);
  CHECK(!e.update(0x000001E3UL));   // 0xFFFFFFF0 + 499
  CHECK(e.update(0x000001E4UL));    // 0xFFFFFFF0 + 500
}

TEST(drive_failsafe_stops_after_silence_and_resumes_on_heartbeat) {
  Drive d(500, 1000);   // silence counts from power-on (t = 0)
  CHECK(!d.update(999));
  CHECK_EQ(d.state(), DRIVE_FORWARD);
  CHECK(d.update(1000));
  CHECK_EQ(d.state(), DRIVE_STOPPED);
  CHECK_EQ(d.failsafe_stops(), 1u);
  CHECK(!d.update(5000));            // stays stopped, counted once
  CHECK(!d.spike(5001));             // spikes do not move a stopped robot
  CHECK_EQ(d.state(), DRIVE_STOPPED);
  CHECK(d.host_heard(6000));         // the next heartbeat: forward again
  CHECK_EQ(d.state(), DRIVE_FORWARD);
  CHECK(!d.host_heard(6100));        // heartbeats while driving change nothing
  CHECK(!d.update(7099));
  CHECK(d.update(7100));             // 1000 ms after the last heartbeat
  CHECK_EQ(d.failsafe_stops(), 2u);
}

TEST(drive_failsafe_overrides_a_turn_and_heartbeats_keep_it_off) {
  Drive d(500, 1000);
  for (uint32_t t = 0; t <= 3000; t += 100) {
    d.host_heard(t);
    CHECK(!d.update(t + 50) || d.state() != DRIVE_STOPPED);
  }
  CHECK_EQ(d.failsafe_stops(), 0u);
  CHECK(d.spike(3000));
  CHECK_EQ(d.state(), DRIVE_TURN_RIGHT);
  CHECK(d.update(4000));             // the host went silent mid-turn
  CHECK_EQ(d.state(), DRIVE_STOPPED);
  CHECK(d.host_heard(4200));
  CHECK_EQ(d.state(), DRIVE_FORWARD);   // resumes forward, not the old turn
}

TEST(drive_failsafe_millis_wraparound) {
  Drive d(500, 1000);
  d.host_heard(0xFFFFFE00UL);
  CHECK(!d.update(0x000001E7UL));    // 999 ms later, across the wrap
  CHECK(d.update(0x000001E8UL));     // 1000 ms later
}

TEST(drive_fresh_state_and_counters) {
  Drive d(500, NEVER_SILENT);
  CHECK_EQ(d.state(), DRIVE_FORWARD);
  CHECK_EQ(d.spikes(), 0u);
  CHECK_EQ(d.last_spike_ms(), 0u);
  CHECK_EQ(d.failsafe_stops(), 0u);
  CHECK(!d.host_heard(100));   // a heartbeat only restarts a stopped drive
  CHECK_EQ(d.state(), DRIVE_FORWARD);
  CHECK(d.spike(700));
  CHECK_EQ(d.spikes(), 1u);
  CHECK_EQ(d.last_spike_ms(), 700u);
  CHECK(!d.host_heard(800));
  CHECK_EQ(d.state(), DRIVE_TURN_RIGHT);
}

TEST(drive_late_stamp_while_turning_reports_no_change) {
  Drive d(500, NEVER_SILENT);
  CHECK(d.spike(1000));
  CHECK(!d.spike(1300));
  CHECK(!d.spike(1200));   // older than the newest: ignored, no state change
  CHECK(!d.spike(1300));   // the same stamp again: nothing changes
  CHECK_EQ(d.last_spike_ms(), 1300u);
  CHECK_EQ(d.spikes(), 4u);
  CHECK_EQ(d.state(), DRIVE_TURN_RIGHT);
}

TEST(drive_stopped_spikes_are_counted_not_stamped) {
  Drive d(500, 1000);
  CHECK(d.update(1000));      // silent since power-on: the fail-safe stops
  CHECK_EQ(d.failsafe_stops(), 1u);
  CHECK(!d.spike(1050));      // counted, but a stopped drive does not turn
  CHECK(!d.update(10000));    // no timeout and no second stop while stopped
  CHECK_EQ(d.state(), DRIVE_STOPPED);
  CHECK_EQ(d.spikes(), 1u);
  CHECK_EQ(d.last_spike_ms(), 0u);
  CHECK_EQ(d.failsafe_stops(), 1u);
}

TEST(drive_outputs_every_state_exactly) {
  // forward: both directions HIGH; right turn: M1 forward, M2 backward;
  // stopped: PWM 0 with the directions left forward (no H-bridge toggling)
  MotorOutputs o = drive_outputs(DRIVE_FORWARD, 150, 120);
  CHECK_EQ(o.m1_dir, 1); CHECK_EQ(o.m2_dir, 1); CHECK_EQ(o.m1_pwm, 150); CHECK_EQ(o.m2_pwm, 150);
  o = drive_outputs(DRIVE_TURN_RIGHT, 150, 120);
  CHECK_EQ(o.m1_dir, 1); CHECK_EQ(o.m2_dir, 0); CHECK_EQ(o.m1_pwm, 120); CHECK_EQ(o.m2_pwm, 120);
  o = drive_outputs(DRIVE_STOPPED, 150, 120);
  CHECK_EQ(o.m1_dir, 1); CHECK_EQ(o.m2_dir, 1); CHECK_EQ(o.m1_pwm, 0); CHECK_EQ(o.m2_pwm, 0);
}

// =================================================================== Synth

static std::vector<uint16_t> take(Synth& s, int n) {
  std::vector<uint16_t> v;
  for (int i = 0; i < n; i++) v.push_back(s.next());
  return v;
}

TEST(synth_fixed) {
  Synth s;
  CHECK(!s.active());
  s.set(1, 1470, 0, 0);
  CHECK(s.active());
  std::vector<uint16_t> v = take(s, 5);
  for (uint16_t x : v) CHECK_EQ(x, 1470);
}

TEST(synth_triangle_repeats) {
  Synth s;
  s.set(2, 100, 400, 100);
  std::vector<uint16_t> want = {100, 200, 300, 400, 300, 200, 100, 200, 300, 400, 300};
  CHECK(take(s, (int)want.size()) == want);
  Synth t;
  t.set(2, 100, 350, 100);   // step does not divide the span: ends are still hit
  want = {100, 200, 300, 350, 250, 150, 100, 200};
  CHECK(take(t, (int)want.size()) == want);
  Synth u;
  u.set(2, 400, 100, 150);   // a > b: starts downwards
  want = {400, 250, 100, 250, 400, 250};
  CHECK(take(u, (int)want.size()) == want);
}

TEST(synth_ramp_then_hold) {
  Synth s;
  s.set(3, 60, 300, 100);
  std::vector<uint16_t> want = {60, 160, 260, 300, 300, 300};
  CHECK(take(s, (int)want.size()) == want);
  Synth t;
  t.set(3, 3000, 60, 1000);
  want = {3000, 2000, 1000, 60, 60};
  CHECK(take(t, (int)want.size()) == want);
}

TEST(synth_command_payload) {
  Synth s;
  const uint8_t p[7] = {0x01, 0xbe, 0x05, 0x00, 0x00, 0x00, 0x00};   // test vector: mode 1, a = 1470
  CHECK(s.apply_command(p, 7));
  CHECK_EQ(s.mode(), 1);
  CHECK_EQ(s.next(), 1470);
  CHECK(!s.apply_command(p, 6));   // wrong length: ignored
  CHECK_EQ(s.mode(), 1);
  const uint8_t bad[7] = {0x09, 0, 0, 0, 0, 0, 0};
  CHECK(!s.apply_command(bad, 7));   // unknown mode: ignored
  const uint8_t off[7] = {0, 0, 0, 0, 0, 0, 0};
  CHECK(s.apply_command(off, 7));
  CHECK(!s.active());
}

TEST(synth_degenerate_settings) {
  Synth s;
  s.set(3, 60, 900, 0);   // ramp with no step: the first reading is a, then b for good
  std::vector<uint16_t> want = {60, 900, 900, 900};
  CHECK(take(s, (int)want.size()) == want);
  Synth t;
  t.set(2, 500, 800, 0);   // triangle with no step: a for good
  want = {500, 500, 500};
  CHECK(take(t, (int)want.size()) == want);
  Synth u;
  u.set(2, 700, 700, 50);   // triangle with a == b: a for good
  want = {700, 700, 700};
  CHECK(take(u, (int)want.size()) == want);
  Synth r;
  r.set(3, 250, 250, 10);   // ramp already at its end: holds
  want = {250, 250, 250};
  CHECK(take(r, (int)want.size()) == want);
  Synth off;
  off.set(0, 1234, 0, 0);   // mode 0 (the sensor) still reports the value set, unchanged
  want = {1234, 1234};
  CHECK(take(off, (int)want.size()) == want);
  CHECK(!off.active());
}

// =============================================================== SpikeRing

TEST(spike_ring_order_and_overflow) {
  SpikeRing<8> r;
  SpikeStamp s;
  CHECK(!r.pop(&s));
  for (uint32_t i = 0; i < 10; i++) r.push(100 + i, 100000 + i);
  CHECK_EQ(r.count(), 10u);
  CHECK_EQ(r.overflow(), 2u);   // holds 8
  CHECK_EQ(r.pending(), 8);
  CHECK_EQ(r.last_ms(), 109u);   // newest edge even though its stamp was dropped
  for (uint32_t i = 0; i < 8; i++) {
    CHECK(r.pop(&s));
    CHECK_EQ(s.ms, 100 + i);
    CHECK_EQ(s.us, 100000 + i);
  }
  CHECK(!r.pop(&s));
  for (uint32_t i = 0; i < 20; i++) {   // wraps around the storage
    r.push(i, i);
    CHECK(r.pop(&s));
    CHECK_EQ(s.ms, i);
  }
  CHECK_EQ(r.overflow(), 2u);
}

// ==================================================================== CRC16
// the AVR's bitwise loop, as rtod_link.cpp has it under __AVR__: the
// reference the table-driven crc16_update of every other target must equal
static uint16_t crc16_bitwise(uint16_t crc, uint8_t byte) {
  crc ^= (uint16_t)((uint16_t)byte << 8);
  for (int i = 0; i < 8; i++) crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
  return crc;
}

TEST(crc16_table_matches_bitwise) {
  long long differ = 0;
  for (uint32_t crc = 0; crc <= 0xFFFF; crc++)   // every state and every byte: 2^24 pairs
    for (uint32_t b = 0; b <= 0xFF; b++)
      if (rtod::crc16_update((uint16_t)crc, (uint8_t)b) != crc16_bitwise((uint16_t)crc, (uint8_t)b)) differ++;
  CHECK_EQ(differ, 0);
  const uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  CHECK_EQ(rtod::crc16(check, sizeof check), 0x29B1);   // CRC-16/CCITT-FALSE's check value
}

// ======================================================= FrameDecoder extra

TEST(frame_decoder_reset_and_pending) {
  rtod::FrameDecoder d;
  uint8_t f[rtod::FRAME_MAX];
  const uint8_t p[2] = {0xfb, 0x16};
  size_t n = rtod::encode_frame(rtod::MSG_TOF, 3, p, 2, f, sizeof f);
  CHECK_EQ(n, 8u);
  rtod::Message m;
  for (size_t i = 0; i < 5; i++) {
    d.push(f[i]);
    CHECK(!d.poll(&m));
  }
  CHECK(d.pending());
  d.reset();   // inter-byte timeout
  CHECK(!d.pending());
  for (size_t i = 0; i < n; i++) d.push(f[i]);   // pushes without draining: fits (<= 22)
  CHECK(d.poll(&m));
  CHECK_EQ(m.type, 1);
  CHECK_EQ(m.seq, 3);
  CHECK_EQ(m.len, 2);
  CHECK_EQ(d.frames, 1u);
  CHECK_EQ(d.skipped, 0u);
  CHECK(!d.pending());
}

TEST(frame_decoder_overflow_without_drain) {
  rtod::FrameDecoder d;
  for (int i = 0; i < rtod::FRAME_MAX; i++) CHECK(d.push(0xA5));
  CHECK(!d.push(0xA5));
  CHECK_EQ(d.overflow, 1u);
  rtod::Message m;
  while (d.poll(&m)) {
  }
  CHECK_EQ(d.bad_header, 22u - 1u);   // every marker followed by LEN 0xA5 is a bad header
  CHECK(d.pending());                 // the last marker waits for its LEN
}

TEST(frame_decoder_several_frames_from_one_byte) {
  // A start marker + LEN 14 whose 20-byte span hides two complete empty
  // frames: its CRC fails on the last byte and the rescan finds both.
  uint8_t a[6], b[6];
  rtod::encode_frame(0x7f, 1, nullptr, 0, a, sizeof a);
  rtod::encode_frame(0x7f, 2, nullptr, 0, b, sizeof b);
  std::vector<uint8_t> s = {0xA5, 14, 0x01, 0x02};
  s.insert(s.end(), a, a + 6);
  s.insert(s.end(), b, b + 6);
  for (int i = 0; i < 4; i++) s.push_back(0x00);
  CHECK_EQ(s.size(), 20u);
  rtod::FrameDecoder d;
  int got = 0;
  for (size_t i = 0; i < s.size(); i++) {
    d.push(s[i]);
    rtod::Message m;
    int here = 0;
    while (d.poll(&m)) here++;
    if (i + 1 < s.size()) CHECK_EQ(here, 0);
    got += here;
  }
  CHECK_EQ(got, 2);
  CHECK_EQ(d.bad_crc, 1u);
  CHECK_EQ(d.frames, 2u);
  CHECK_EQ(d.skipped, 7u);   // 14, 01, 02 and the four trailing 00
}

TEST(encode_rejects_long_payload_and_small_buffer) {
  uint8_t p[17] = {0};
  uint8_t out[64];
  const uint8_t kb[] = "0123456789abcdef";
  rtod::LinkKey key = {kb, 16};
  CHECK_EQ(rtod::encode_frame(1, 0, p, 17, out, sizeof out), 0u);
  CHECK_EQ(rtod::encode_datagram(1, 7, 0, p, 17, nullptr, out, sizeof out), 0u);
  CHECK_EQ(rtod::encode_frame(1, 0, p, 16, out, 21), 0u);
  CHECK_EQ(rtod::encode_frame(1, 0, p, 16, out, 22), 22u);
  CHECK_EQ(rtod::encode_datagram(1, 7, 0, p, 16, nullptr, out, 34), 0u);
  CHECK_EQ(rtod::encode_datagram(1, 7, 0, p, 16, nullptr, out, 35), 35u);
  rtod::Datagram m;
  CHECK_EQ(rtod::decode_datagram(out, 35, &m), rtod::DGRAM_OK);
  CHECK_EQ(m.len, 16);
  CHECK_EQ(rtod::encode_datagram(1, 7, 0, p, 16, &key, out, 42), 0u);
  CHECK_EQ(rtod::encode_datagram(1, 7, 0, p, 16, &key, out, 43), 43u);   // DGRAM_MAX
  CHECK_EQ(rtod::decode_datagram(out, 43, &m), rtod::DGRAM_OK);
  CHECK(rtod::datagram_tag_ok(out, 43, key));
  CHECK_EQ(rtod::decode_datagram(nullptr, 0, &m), rtod::DGRAM_SHORT);
}

TEST(le_helpers) {
  uint8_t b[4];
  rtod::put_u32(b, 0x12345678UL);
  CHECK_EQ(b[0], 0x78);
  CHECK_EQ(b[3], 0x12);
  CHECK_EQ(rtod::get_u32(b), 0x12345678UL);
  rtod::put_u16(b, 0xBEEF);
  CHECK_EQ(b[0], 0xEF);
  CHECK_EQ(rtod::get_u16(b), 0xBEEF);
  CHECK(rtod::is_cmd_type(0x10));
  CHECK(rtod::is_cmd_type(0x11));
  CHECK(!rtod::is_cmd_type(0x02));
  CHECK(!rtod::is_cmd_type(0x20));
}

// =========================================================== LinkRx, FrameSeq

TEST(frame_seq_gaps_and_restart) {
  rtod::FrameSeq q;
  CHECK_EQ(q.check(10, false), 0);
  CHECK_EQ(q.check(11, false), 0);
  CHECK_EQ(q.check(14, false), 2);
  CHECK_EQ(q.check(1, false), 242);    // 14 -> 1 across the wrap: 242 missing
  CHECK_EQ(q.check(0, true), 0);       // the sender booted: no gap
  CHECK_EQ(q.check(1, false), 0);
  CHECK_EQ(q.lost, 244u);
}

TEST(link_rx_frames_gaps_timeout_and_bridge_hello) {
  LinkRx rx(10);
  uint8_t f[rtod::FRAME_MAX];
  rtod::Message m;
  int got = 0;
  const uint8_t seqs[] = {0, 1, 4};
  for (uint8_t s : seqs) {
    size_t n = rtod::encode_frame(rtod::MSG_CMD_HEARTBEAT, s, nullptr, 0, f, sizeof f);
    for (size_t i = 0; i < n; i++) {
      rx.push(f[i], 100);
      while (rx.poll(&m)) got++;
    }
  }
  CHECK_EQ(got, 3);
  CHECK_EQ(rx.lost(), 2u);
  uint8_t p = rtod::PROTO_VERSION;
  size_t n = rtod::encode_frame(rtod::MSG_BRIDGE_HELLO, 0, &p, 1, f, sizeof f);   // bridge rebooted: SEQ 0
  for (size_t i = 0; i < n; i++) {
    rx.push(f[i], 200);
    while (rx.poll(&m)) got++;
  }
  CHECK_EQ(rx.lost(), 2u);
  n = rtod::encode_frame(rtod::MSG_CMD_HEARTBEAT, 1, nullptr, 0, f, sizeof f);
  for (size_t i = 0; i < 3; i++) rx.push(f[i], 300);   // a frame cut short
  rx.check_timeout(309);
  CHECK_EQ(rx.truncated, 0u);
  rx.check_timeout(310);
  CHECK_EQ(rx.truncated, 1u);
  CHECK_EQ(rx.bad(), 1u);
  CHECK_EQ(rx.frames(), 4u);
}

// ================================================================== Bridge

struct FakeIO : BridgeIO {
  struct Edge {
    uint32_t t;
    bool level;
  };
  std::vector<std::vector<uint8_t> > sent;
  std::vector<uint8_t> uart;
  std::vector<Edge> edges;
  std::vector<std::string> events;
  std::vector<std::pair<uint32_t, uint32_t> > args;   // each event's a, b
  size_t room = 128;
  bool udp_ok = true;
  uint32_t now_us = 0;
  bool udp_send(const uint8_t* d, size_t n) override {
    if (!udp_ok) return false;
    sent.push_back(std::vector<uint8_t>(d, d + n));
    return true;
  }
  size_t uart_room() override { return room; }
  void uart_write(const uint8_t* d, size_t n) override {
    CHECK(n <= room);
    uart.insert(uart.end(), d, d + n);
    room -= n;
  }
  void spike_pin(bool high) override { edges.push_back(Edge{now_us, high}); }
  std::vector<std::pair<uint32_t, uint8_t> > sides;   // (t, code) of each side_pins() call
  void side_pins(uint8_t code) override { sides.push_back(std::make_pair(now_us, code)); }
  uint64_t rng = 0x123456789ULL;
  uint64_t random64() override { return rng = rng * 6364136223846793005ULL + 1442695040888963407ULL; }
  void event(BridgeEvent ev, uint32_t a, uint32_t b) override {
    events.push_back(event_name(ev));
    args.push_back(std::make_pair(a, b));
  }
  int count_event(const char* name) const {
    int n = 0;
    for (const std::string& e : events) n += (e == name);
    return n;
  }
};

static const uint8_t HOST_IP[4] = {192, 168, 4, 2};
static const uint8_t OTHER_IP[4] = {192, 168, 4, 3};
static const uint64_t S1 = 0x1111222233334444ULL;   // the test host's session
static const uint8_t KEY[] = "a-test-link-key-16+";

static BridgeConfig test_config(bool keyed = false) {
  BridgeConfig c;
  std::memcpy(c.host_ip, HOST_IP, 4);
  c.host_port = 8889;
  c.pulse_width_us = 50;
  c.pulse_gap_us = 50;
  c.uart_timeout_ms = 10;
  c.pulse_queue_max = 16;
  c.firmware_id = 0x12345678;
  c.wifi_mode = 0;
  c.challenge_interval_ms = 50;
  c.key.data = KEY;
  c.key.len = keyed ? sizeof(KEY) - 1 : 0;
  return c;
}

static std::vector<uint8_t> dgram(uint8_t type, uint32_t seq, const std::vector<uint8_t>& p, uint64_t session = S1,
                                  bool keyed = false) {
  uint8_t out[rtod::DGRAM_MAX];
  rtod::LinkKey k = {KEY, keyed ? sizeof(KEY) - 1 : 0};
  size_t n = rtod::encode_datagram(type, session, seq, p.data(), (uint8_t)p.size(), &k, out, sizeof out);
  return std::vector<uint8_t>(out, out + n);
}
static std::vector<uint8_t> frame(uint8_t type, uint8_t seq, const std::vector<uint8_t>& p) {
  uint8_t out[rtod::FRAME_MAX];
  size_t n = rtod::encode_frame(type, seq, p.data(), (uint8_t)p.size(), out, sizeof out);
  return std::vector<uint8_t>(out, out + n);
}
static std::vector<uint8_t> u64le(uint64_t v) {
  std::vector<uint8_t> p(8);
  rtod::put_u64(p.data(), v);
  return p;
}
static const std::vector<uint8_t> SPIKE_P = {0x40, 0xe2, 0x01, 0x00, 0x00};

static void rx(Bridge& b, FakeIO& io, const std::vector<uint8_t>& d, uint32_t t_us,
               const uint8_t* ip = HOST_IP, uint16_t port = 8889) {
  io.now_us = t_us;
  b.udp_rx(ip, port, d.data(), d.size(), t_us);
}
static void at(Bridge& b, FakeIO& io, uint32_t t_us) {
  io.now_us = t_us;
  b.pulses(t_us);
}
static void uart_feed(Bridge& b, const std::vector<uint8_t>& bytes, uint32_t t_ms) {
  for (uint8_t x : bytes) b.uart_rx(x, t_ms);
}
static rtod::Datagram decoded(const std::vector<uint8_t>& d) {
  rtod::Datagram m;
  std::memset(&m, 0, sizeof m);
  CHECK_EQ(rtod::decode_datagram(d.data(), d.size(), &m), rtod::DGRAM_OK);
  return m;
}

// The host's handshake (docs/protocol.md, "Sessions"): SESSION_OPEN with no
// challenge (seq first_seq), the bridge's challenge, SESSION_OPEN with it
// (first_seq + 1): returns the challenge used. Clears what the bridge sent.
static uint64_t open_session(Bridge& b, FakeIO& io, uint64_t session, uint32_t first_seq = 0, bool keyed = false,
                             uint32_t t_us = 0) {
  size_t sent0 = io.sent.size();
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, first_seq, u64le(0), session, keyed), t_us);
  CHECK_EQ(io.sent.size(), sent0 + 1);
  rtod::Datagram ch = decoded(io.sent.back());
  CHECK_EQ(ch.type, rtod::MSG_SESSION_STATE);
  CHECK_EQ(ch.payload[0], rtod::SESSION_CHALLENGE);
  CHECK(ch.session == session);                        // addressed to the asker's session
  CHECK_EQ(rtod::get_u32(ch.payload + 9), first_seq);  // echoes the datagram that asked
  uint64_t challenge = rtod::get_u64(ch.payload + 1);
  CHECK(challenge != 0);
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, first_seq + 1, u64le(challenge), session, keyed), t_us);
  CHECK(b.session_open());
  CHECK(b.session() == session);
  rtod::Datagram ok = decoded(io.sent.back());
  CHECK_EQ(ok.payload[0], rtod::SESSION_ACCEPTED);
  CHECK_EQ(ok.seq, 0u);                                // the bridge's counter restarts per session
  io.sent.clear();
  return challenge;
}

TEST(bridge_uart_frames_become_datagrams_once_a_session_is_open) {
  FakeIO io;
  Bridge b(test_config(), io);
  uart_feed(b, frame(rtod::MSG_TLM_HELLO, 0, {1, 2}), 0);   // before any session: nobody to send to
  CHECK(io.sent.empty());
  CHECK_EQ(b.counters().no_session, 1u);
  open_session(b, io, S1);
  uart_feed(b, frame(rtod::MSG_TOF, 1, {0xfb, 0x16}), 5);
  uart_feed(b, frame(rtod::MSG_TLM_SPIKE, 2, {0xe8, 3, 0, 0, 0x44, 0x42, 0x0f, 0}), 6);
  CHECK_EQ(io.sent.size(), 2u);
  rtod::Datagram m = decoded(io.sent[0]);
  CHECK_EQ(m.type, rtod::MSG_TOF);
  CHECK_EQ(m.seq, 1u);   // the bridge's own u32 sequence (0 was SESSION_STATE accepted)
  CHECK(m.session == S1);
  CHECK_EQ(m.len, 2);
  CHECK_EQ(m.payload[0], 0xfb);
  CHECK(io.sent[0] == dgram(rtod::MSG_TOF, 1, {0xfb, 0x16}));
  CHECK(io.sent[1] == dgram(rtod::MSG_TLM_SPIKE, 2, {0xe8, 3, 0, 0, 0x44, 0x42, 0x0f, 0}));
  CHECK_EQ(b.counters().uart_frames, 3u);
  CHECK_EQ(io.count_event("romeo_hello"), 1);
  CHECK_EQ(io.count_event("session_open"), 1);
  CHECK(io.uart.empty());
  CHECK(io.edges.empty());
}

TEST(bridge_boot_frame_to_the_romeo) {
  FakeIO io;
  Bridge b(test_config(), io);
  b.boot();
  CHECK(io.uart == frame(rtod::MSG_BRIDGE_HELLO, 0, {rtod::PROTO_VERSION}));
}

TEST(bridge_romeo_hello_reported_whatever_its_length) {
  // build and protocol version from the payload, 0 for the bytes it lacks
  FakeIO io;
  Bridge b(test_config(), io);
  uart_feed(b, frame(rtod::MSG_TLM_HELLO, 0, {}), 0);
  uart_feed(b, frame(rtod::MSG_TLM_HELLO, 0, {7}), 0);
  uart_feed(b, frame(rtod::MSG_TLM_HELLO, 0, {7, 2}), 0);
  CHECK_EQ(io.count_event("romeo_hello"), 3);
  CHECK_EQ(io.events.size(), 3u);   // a hello restarts the SEQ: no gap
  CHECK(io.args[0] == std::make_pair(0u, 0u));
  CHECK(io.args[1] == std::make_pair(7u, 0u));
  CHECK(io.args[2] == std::make_pair(7u, 2u));
  CHECK_EQ(b.counters().no_session, 3u);
}

TEST(bridge_uart_garbage_and_bad_crc_counted) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  std::vector<uint8_t> bad = frame(rtod::MSG_TOF, 1, {0xe8, 0x03});
  bad[4] ^= 0x10;   // corrupt the payload
  std::vector<uint8_t> s = {0x00, 0xff, 0xA5, 0x40};   // garbage, a bad header
  s.insert(s.end(), bad.begin(), bad.end());
  std::vector<uint8_t> good = frame(rtod::MSG_TOF, 2, {0xd0, 0x07});
  s.insert(s.end(), good.begin(), good.end());
  uart_feed(b, s, 0);
  CHECK_EQ(io.sent.size(), 1u);
  CHECK_EQ(b.counters().uart_bad_header, 1u);
  CHECK_EQ(b.counters().uart_bad_crc, 1u);
  CHECK_EQ(io.count_event("uart_bad_header"), 1);
  CHECK_EQ(io.count_event("uart_bad_crc"), 1);
  CHECK_EQ(b.status_uart_bad(), 2);
}

TEST(bridge_uart_interbyte_timeout_truncates) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  std::vector<uint8_t> f = frame(rtod::MSG_TOF, 1, {0xe8, 0x03});
  uart_feed(b, std::vector<uint8_t>(f.begin(), f.begin() + 4), 100);
  b.uart_check_timeout(109);
  CHECK_EQ(b.counters().uart_truncated, 0u);
  b.uart_check_timeout(110);
  CHECK_EQ(b.counters().uart_truncated, 1u);
  CHECK_EQ(io.count_event("uart_truncated"), 1);
  b.uart_check_timeout(500);   // nothing pending: no second count
  CHECK_EQ(b.counters().uart_truncated, 1u);
  uart_feed(b, f, 600);   // the next whole frame decodes
  CHECK_EQ(io.sent.size(), 1u);
  // the timeout is wrap-safe
  uart_feed(b, std::vector<uint8_t>(f.begin(), f.begin() + 3), 0xFFFFFFFBUL);
  b.uart_check_timeout(3);   // 8 ms later
  CHECK_EQ(b.counters().uart_truncated, 1u);
  b.uart_check_timeout(5);   // 10 ms later
  CHECK_EQ(b.counters().uart_truncated, 2u);
}

TEST(bridge_uart_seq_gap_counted) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  uart_feed(b, frame(rtod::MSG_TOF, 1, {1, 0}), 0);
  uart_feed(b, frame(rtod::MSG_TOF, 2, {1, 0}), 0);
  uart_feed(b, frame(rtod::MSG_TOF, 5, {1, 0}), 0);
  CHECK_EQ(b.counters().uart_seq_lost, 2u);
  uart_feed(b, frame(rtod::MSG_TLM_HELLO, 0, {0, 1}), 0);   // reboot: restart
  uart_feed(b, frame(rtod::MSG_TOF, 1, {1, 0}), 0);
  CHECK_EQ(b.counters().uart_seq_lost, 2u);
  CHECK_EQ(io.sent.size(), 5u);
  CHECK(b.send_status());
  CHECK_EQ(rtod::get_u16(decoded(io.sent.back()).payload + 2), 2);   // uart_lost reaches the host
}

// romeo_multi's drive (side_drive.h): the spike that starts a turn picks its
// direction; the timeout and the fail-safe are Drive's.
TEST(side_drive_turns_away_from_the_sonar_that_fired) {
  SideDrive d(500, 1000);
  d.host_heard(0, false);
  CHECK(d.spike(100, true));   // the right sonar: turn left
  CHECK_EQ(d.state(), DRIVE_TURN_LEFT);
  MotorOutputs o = side_drive_outputs(d.state(), 150, 120);
  CHECK_EQ(o.m1_dir, 0);
  CHECK_EQ(o.m2_dir, 1);
  CHECK_EQ(o.m1_pwm, 120);
  CHECK(!d.spike(300, false));   // the left sonar during the turn: the direction stays, the timeout restarts
  CHECK_EQ(d.state(), DRIVE_TURN_LEFT);
  CHECK(!d.update(799, false));
  CHECK(d.update(800, false));
  CHECK_EQ(d.state(), DRIVE_FORWARD);
  d.host_heard(800, false);
  CHECK(d.spike(900, false));   // left or centre: right, as the one-sonar robot
  CHECK_EQ(d.state(), DRIVE_TURN_RIGHT);
  o = side_drive_outputs(d.state(), 150, 120);
  CHECK_EQ(o.m1_dir, 1);
  CHECK_EQ(o.m2_dir, 0);
}

TEST(bridge_spike_becomes_one_pulse) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  rx(b, io, dgram(rtod::MSG_SPIKE, 2, SPIKE_P), 1000);
  CHECK_EQ(io.edges.size(), 1u);   // started at once
  CHECK_EQ(io.edges[0].t, 1000u);
  CHECK(io.edges[0].level);
  at(b, io, 1050);   // a micros() difference of 50 may be 49.x us of real time
  CHECK_EQ(io.edges.size(), 1u);
  at(b, io, 1051);
  CHECK_EQ(io.edges.size(), 2u);
  CHECK(!io.edges[1].level);
  CHECK_EQ(b.counters().spikes_in, 1u);
  CHECK_EQ(b.counters().spikes_out, 1u);
  CHECK(io.sent.empty());   // SPIKE is never forwarded
  CHECK(io.uart.empty());
}

// The side lines (docs/protocol.md "Several sonars"): a SPIKE's neuron is
// the sonar; a pulse whose code differs from the lines' levels sets them and
// rises SIDE_SETUP_US later; neuron 0 never touches them.
TEST(bridge_side_lines_carry_the_spikes_sonar) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  std::vector<uint8_t> left = SPIKE_P, right = SPIKE_P;
  left[4] = rtod::SONAR_LEFT;
  right[4] = rtod::SONAR_RIGHT;
  rx(b, io, dgram(rtod::MSG_SPIKE, 2, SPIKE_P), 1000);   // centre: as the one-sonar robot's, no side change
  CHECK(io.sides.empty());
  CHECK_EQ(io.edges.size(), 1u);
  CHECK_EQ(io.edges[0].t, 1000u);
  rx(b, io, dgram(rtod::MSG_SPIKE, 3, left), 1010);
  rx(b, io, dgram(rtod::MSG_SPIKE, 4, left), 1010);
  rx(b, io, dgram(rtod::MSG_SPIKE, 5, right), 1010);
  for (uint32_t t = 1010; t <= 2000; t += 1) at(b, io, t);
  CHECK_EQ(b.counters().spikes_out, 4u);
  CHECK_EQ(io.edges.size(), 8u);
  CHECK_EQ(io.sides.size(), 2u);   // left once (two pulses), then right
  CHECK_EQ(io.sides[0].second, rtod::SONAR_LEFT);
  CHECK_EQ(io.sides[1].second, rtod::SONAR_RIGHT);
  // the first left pulse: the lines set after the centre pulse's gap, the rise 21 us later
  CHECK_EQ(io.sides[0].first, 1102u);
  CHECK_EQ(io.edges[2].t, 1102u + SIDE_SETUP_US + 1);
  CHECK(io.edges[2].level);
  CHECK_EQ(io.edges[4].t - io.edges[3].t, 51u);   // the second left pulse: no setup, the plain gap
  CHECK_EQ(io.edges[6].t - io.sides[1].first, SIDE_SETUP_US + 1);
}

TEST(bridge_close_spikes_are_queued_not_lost) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  rx(b, io, dgram(rtod::MSG_SPIKE, 2, SPIKE_P), 1000);
  rx(b, io, dgram(rtod::MSG_SPIKE, 3, SPIKE_P), 1010);   // during the first pulse
  rx(b, io, dgram(rtod::MSG_SPIKE, 4, SPIKE_P), 1010);   // same instant
  CHECK_EQ(b.pulses_pending(), 2);
  for (uint32_t t = 1010; t <= 1400; t += 1) at(b, io, t);
  CHECK_EQ(b.counters().spikes_out, 3u);
  CHECK_EQ(b.pulses_pending(), 0);
  CHECK_EQ(io.edges.size(), 6u);
  // widths and low gaps: a micros() difference of 51, so >= 50 us of real time
  for (size_t i = 1; i < io.edges.size(); i++) CHECK_EQ(io.edges[i].t - io.edges[i - 1].t, 51u);
  for (size_t i = 0; i < io.edges.size(); i++) CHECK_EQ(io.edges[i].level, i % 2 == 0);
}

TEST(bridge_pulse_width_configurable_and_wrap_safe) {
  FakeIO io;
  BridgeConfig c = test_config();
  c.pulse_width_us = 200;
  Bridge b(c, io);
  open_session(b, io, S1);
  uint32_t t0 = 0xFFFFFFF0UL;
  rx(b, io, dgram(rtod::MSG_SPIKE, 2, SPIKE_P), t0);
  at(b, io, t0 + 200);   // wraps
  CHECK_EQ(io.edges.size(), 1u);
  at(b, io, t0 + 201);
  CHECK_EQ(io.edges.size(), 2u);
  CHECK_EQ(io.edges[1].t, (uint32_t)(t0 + 201));
}

TEST(bridge_pulse_queue_limit_counted) {
  FakeIO io;
  Bridge b(test_config(), io);   // queue max 16
  open_session(b, io, S1);
  for (uint32_t s = 2; s < 22; s++) rx(b, io, dgram(rtod::MSG_SPIKE, s, SPIKE_P), 1000);
  CHECK_EQ(b.counters().spikes_in, 20u);
  CHECK_EQ(b.pulses_pending(), 16);   // one is already on the line
  CHECK_EQ(b.counters().pulse_queue_full, 3u);
  CHECK_EQ(io.count_event("pulse_queue_full"), 3);
}

TEST(bridge_foreign_sources_dropped) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  rx(b, io, dgram(rtod::MSG_SPIKE, 2, SPIKE_P), 1000, OTHER_IP, 8889);
  rx(b, io, dgram(rtod::MSG_SPIKE, 3, SPIKE_P), 1000, HOST_IP, 9999);
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 0, u64le(0), 0x77), 1000, OTHER_IP, 8889);
  CHECK(io.edges.empty());
  CHECK(io.uart.empty());
  CHECK(io.sent.empty());   // no challenge for strangers
  CHECK_EQ(b.counters().udp_foreign, 3u);
  CHECK_EQ(io.count_event("udp_foreign"), 3);
  // the foreign datagrams did not touch the host's sequence state
  rx(b, io, dgram(rtod::MSG_SPIKE, 2, SPIKE_P), 2000);
  CHECK_EQ(b.counters().spikes_out, 1u);
  CHECK_EQ(b.counters().udp_duplicate, 0u);
}

TEST(bridge_malformed_dropped) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  std::vector<uint8_t> d = dgram(rtod::MSG_SPIKE, 2, SPIKE_P);
  std::vector<uint8_t> crc = d;
  crc.back() ^= 1;
  rx(b, io, crc, 0);
  rx(b, io, std::vector<uint8_t>(d.begin(), d.begin() + 5), 0);   // short
  std::vector<uint8_t> ver = d;
  ver[2] = 1;   // the previous protocol version
  rx(b, io, ver, 0);
  std::vector<uint8_t> mag = d;
  mag[0] = 'X';
  rx(b, io, mag, 0);
  std::vector<uint8_t> lng(64, 0);
  lng[0] = 'R';
  lng[1] = 'T';
  lng[2] = rtod::PROTO_VERSION;
  rx(b, io, lng, 0);
  rx(b, io, std::vector<uint8_t>(), 0);
  CHECK_EQ(b.counters().udp_malformed, 6u);
  CHECK(io.edges.empty());
  CHECK_EQ(b.status_udp_bad(), 6);
  rx(b, io, d, 0);   // the sequence state was not touched
  CHECK_EQ(b.counters().spikes_out, 1u);
}

TEST(bridge_one_spoofed_datagram_2_31_ahead_locks_nobody_out) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1, 98);   // handshake at 98, 99
  rx(b, io, dgram(rtod::MSG_SPIKE, 99u + 0x80000000u - 16u, SPIKE_P), 0);   // spoofed, no key: far
  rx(b, io, dgram(rtod::MSG_SPIKE, 99u + 0x80000000u, SPIKE_P), 0);        // 2^31 ahead: behind, stale
  CHECK_EQ(b.counters().udp_far, 1u);
  CHECK_EQ(b.counters().udp_stale, 1u);
  for (uint32_t s = 100; s < 120; s++) rx(b, io, dgram(rtod::MSG_SPIKE, s, SPIKE_P), 1000 + 1000 * s);
  CHECK_EQ(b.counters().spikes_in, 20u);   // 20/20 genuine spikes
  CHECK_EQ(b.counters().udp_lost, 0u);
  CHECK_EQ(b.counters().resyncs, 0u);      // the genuine host kept the session
}

TEST(bridge_resyncs_when_everything_is_far_for_a_while) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1, 98);
  uint32_t challenges = b.counters().challenges;
  // a long outage: the host's next datagrams are 500 ahead
  rx(b, io, dgram(rtod::MSG_CMD_HEARTBEAT, 600, {0, 0, 0}), 100000);     // 100 ms after the last accepted
  CHECK_EQ(b.counters().resyncs, 0u);
  rx(b, io, dgram(rtod::MSG_CMD_HEARTBEAT, 601, {0, 0, 0}), 400000);     // 400 ms: a challenge to the host
  CHECK_EQ(b.counters().resyncs, 1u);
  CHECK_EQ(b.counters().challenges, challenges + 1);
  CHECK_EQ(io.count_event("session_resync"), 1);
  CHECK_EQ(b.counters().udp_far, 2u);
}

TEST(bridge_duplicate_reordered_and_stale) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1, 98);   // handshake at 98, 99
  rx(b, io, dgram(rtod::MSG_SPIKE, 100, SPIKE_P), 0);
  rx(b, io, dgram(rtod::MSG_SPIKE, 100, SPIKE_P), 0);   // duplicate
  rx(b, io, dgram(rtod::MSG_SPIKE, 103, SPIKE_P), 0);   // 2 lost...
  rx(b, io, dgram(rtod::MSG_SPIKE, 101, SPIKE_P), 0);   // ...one of them only late: reordered, accepted
  rx(b, io, dgram(rtod::MSG_SPIKE, 101, SPIKE_P), 0);   // and only once
  rx(b, io, dgram(rtod::MSG_SPIKE, 40, SPIKE_P), 0);    // before the session's first: stale
  CHECK_EQ(b.counters().udp_duplicate, 2u);
  CHECK_EQ(b.counters().udp_reordered, 1u);
  CHECK_EQ(b.counters().udp_stale, 1u);
  CHECK_EQ(b.counters().udp_lost, 1u);
  CHECK_EQ(b.counters().spikes_in, 3u);
  for (uint32_t s = 104; s < 300; s++) rx(b, io, dgram(rtod::MSG_CMD_HEARTBEAT, s, {}), 0);
  rx(b, io, dgram(rtod::MSG_SPIKE, 103, SPIKE_P), 0);   // replayed, far behind: stale
  CHECK_EQ(b.counters().udp_stale, 2u);
  CHECK_EQ(b.counters().spikes_in, 3u);
  CHECK_EQ(io.count_event("udp_duplicate"), 2);
  CHECK_EQ(io.count_event("udp_reordered"), 1);
  CHECK_EQ(io.count_event("udp_lost"), 1);
  CHECK_EQ(b.status_udp_rejected(), 4);
  // the u32 sequence wraps within a session
  FakeIO io2;
  Bridge c(test_config(), io2);
  open_session(c, io2, S1, 0xFFFFFFFDUL);
  rx(c, io2, dgram(rtod::MSG_SPIKE, 0xFFFFFFFFUL, SPIKE_P), 0);
  rx(c, io2, dgram(rtod::MSG_SPIKE, 0, SPIKE_P), 0);
  CHECK_EQ(c.counters().spikes_in, 2u);
  CHECK_EQ(c.counters().udp_lost, 0u);
}

TEST(bridge_host_restart_new_session_first_spike_delivered) {
  // D1: a restarted host's counter starts at 0 again; its new session
  // restarts the bridge's tracking, so its very first spike is delivered
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1, 0);
  for (uint32_t s = 2; s < 500; s++) rx(b, io, dgram(rtod::MSG_CMD_HEARTBEAT, s, {}), 0);
  io.uart.clear();
  io.room = 1u << 20;
  const uint64_t S2 = 0x5555666677778888ULL;
  rx(b, io, dgram(rtod::MSG_SPIKE, 0, SPIKE_P, S2), 1000);   // a new host's spike before its session: no
  CHECK_EQ(b.counters().spikes_in, 0u);
  CHECK_EQ(b.counters().udp_old_session, 1u);
  io.sent.clear();
  open_session(b, io, S2, 1, false, 100000);
  rx(b, io, dgram(rtod::MSG_SPIKE, 3, SPIKE_P, S2), 100000);
  CHECK_EQ(b.counters().spikes_in, 1u);
  CHECK_EQ(b.counters().spikes_out, 1u);
  rx(b, io, dgram(rtod::MSG_SPIKE, 600, SPIKE_P, S1), 100100);   // the old host's, still in flight
  CHECK_EQ(b.counters().udp_old_session, 2u);
  CHECK_EQ(b.counters().spikes_in, 1u);
  CHECK_EQ(b.counters().sessions, 2u);
}

TEST(bridge_session_open_needs_the_current_challenge) {
  FakeIO io;
  Bridge b(test_config(), io);
  uint64_t c1 = open_session(b, io, S1);
  const uint64_t S2 = 0x9999ULL;
  // a replayed (or guessed) SESSION_OPEN with the used challenge does not open S2
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 1, u64le(c1), S2), 100000);
  CHECK(b.session() == S1);
  CHECK_EQ(b.counters().session_rejected, 1u);
  CHECK_EQ(io.sent.size(), 1u);   // a challenge for S2 instead: a fresh one
  uint64_t c2 = rtod::get_u64(decoded(io.sent[0]).payload + 1);
  CHECK(c2 != c1);
  // challenges are rate-limited: 50 ms
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 2, u64le(0), S2), 120000);
  CHECK_EQ(io.sent.size(), 1u);
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 3, u64le(0), S2), 150000);
  CHECK_EQ(io.sent.size(), 2u);
  CHECK(rtod::get_u64(decoded(io.sent[1]).payload + 1) == c2);   // the same one until used
  // the open session keeps working meanwhile
  rx(b, io, dgram(rtod::MSG_SPIKE, 2, SPIKE_P), 160000);
  CHECK_EQ(b.counters().spikes_in, 1u);
  // a retry of the open session's SESSION_OPEN is re-acknowledged, not reopened
  io.sent.clear();
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 3, u64le(c1), S1), 170000);
  CHECK_EQ(decoded(io.sent[0]).payload[0], rtod::SESSION_ACCEPTED);
  CHECK_EQ(b.counters().sessions, 1u);
}

TEST(bridge_session_open_with_session_0_or_the_wrong_length_opens_nothing) {
  FakeIO io;
  Bridge b(test_config(), io);
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 0, u64le(0), S1), 0);   // "no challenge yet"
  CHECK_EQ(b.counters().udp_unopened, 1u);
  uint64_t ch = rtod::get_u64(decoded(io.sent.at(0)).payload + 1);
  // the current challenge, but session id 0 ("no session"): not opened
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 1, u64le(ch), 0), 1000);
  CHECK(!b.session_open());
  CHECK(b.session() == 0u);
  CHECK_EQ(b.counters().session_rejected, 1u);
  // 4 bytes instead of 8: rejected whatever they hold
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 2, {0, 0, 0, 0}, S1), 2000);
  CHECK(!b.session_open());
  CHECK_EQ(b.counters().session_rejected, 2u);
  CHECK_EQ(io.count_event("session_rejected"), 2);
  CHECK_EQ(b.counters().udp_unopened, 1u);
  // the challenge was not used up by them
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 3, u64le(ch), S1), 3000);
  CHECK(b.session_open());
  // inside the session a short SESSION_OPEN is no retry to re-acknowledge: a bad datagram
  io.sent.clear();
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 4, {0, 0, 0, 0}, S1), 4000);
  CHECK(io.sent.empty());
  CHECK_EQ(b.counters().udp_bad_type, 1u);
  CHECK_EQ(io.count_event("udp_bad_type"), 1);
  CHECK_EQ(b.counters().sessions, 1u);
  CHECK(b.session() == S1);
}

TEST(bridge_keyed_rejects_forged_unauthenticated_replayed_and_old_session) {
  FakeIO io;
  Bridge b(test_config(true), io);
  CHECK(b.authenticated());
  // unauthenticated: even the handshake is refused
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 0, u64le(0), S1, false), 0);
  CHECK(io.sent.empty());
  CHECK_EQ(b.counters().udp_unauth, 1u);
  open_session(b, io, S1, 1, true);
  // the bridge's own datagrams are tagged
  uart_feed(b, frame(rtod::MSG_TOF, 1, {1, 2}), 0);
  rtod::LinkKey k = {KEY, sizeof(KEY) - 1};
  CHECK(rtod::datagram_tag_ok(io.sent.back().data(), io.sent.back().size(), k));
  std::vector<uint8_t> good = dgram(rtod::MSG_SPIKE, 3, SPIKE_P, S1, true);
  rx(b, io, good, 1000);
  CHECK_EQ(b.counters().spikes_in, 1u);
  // forged: the tag of a changed payload, and a datagram without the key's tag
  std::vector<uint8_t> forged = dgram(rtod::MSG_SPIKE, 4, SPIKE_P, S1, true);
  forged[rtod::DGRAM_HEADER] ^= 1;
  uint16_t crc = rtod::crc16(forged.data(), forged.size() - 2);
  rtod::put_u16(forged.data() + forged.size() - 2, crc);   // a forger recomputes the CRC
  rx(b, io, forged, 2000);
  rx(b, io, dgram(rtod::MSG_SPIKE, 5, SPIKE_P, S1, false), 2000);
  // replayed: the good one again, now and much later
  rx(b, io, good, 3000);
  for (uint32_t s = 6; s < 200; s++) rx(b, io, dgram(rtod::MSG_CMD_HEARTBEAT, s, {}, S1, true), 3000);
  rx(b, io, good, 4000);
  // an old session's datagram (authentic, but not this session)
  rx(b, io, dgram(rtod::MSG_SPIKE, 500, SPIKE_P, 0x4242, true), 5000);
  CHECK_EQ(b.counters().spikes_in, 1u);
  CHECK_EQ(b.counters().udp_bad_tag, 1u);
  CHECK_EQ(b.counters().udp_unauth, 2u);
  CHECK_EQ(b.counters().udp_duplicate, 1u);
  CHECK_EQ(b.counters().udp_stale, 1u);
  CHECK_EQ(b.counters().udp_old_session, 1u);
  CHECK_EQ(io.edges.size(), 1u);   // one pulse started: only the good spike
  CHECK_EQ(b.counters().spikes_out, 1u);
}

TEST(bridge_unkeyed_refuses_tagged) {
  FakeIO io;
  Bridge b(test_config(false), io);
  rx(b, io, dgram(rtod::MSG_SESSION_OPEN, 0, u64le(0), S1, true), 0);
  CHECK(io.sent.empty());
  CHECK_EQ(b.counters().udp_tagged, 1u);
}

TEST(bridge_heartbeat_forwarded_to_the_romeo) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  rx(b, io, dgram(rtod::MSG_CMD_HEARTBEAT, 2, {}), 0);
  rx(b, io, dgram(rtod::MSG_CMD_HEARTBEAT, 3, {}), 100000);
  std::vector<uint8_t> want = frame(rtod::MSG_CMD_HEARTBEAT, 0, {});
  std::vector<uint8_t> w2 = frame(rtod::MSG_CMD_HEARTBEAT, 1, {});
  want.insert(want.end(), w2.begin(), w2.end());
  CHECK(io.uart == want);
  CHECK_EQ(b.counters().heartbeats, 2u);
  CHECK_EQ(b.counters().cmd_forwarded, 2u);
}

TEST(bridge_rebooted_bridge_challenges_the_hosts_heartbeats) {
  // the bridge lost the session (it rebooted): the host's heartbeats get a
  // challenge back, rate-limited, echoing the heartbeat's seq
  FakeIO io;
  Bridge b(test_config(), io);
  rx(b, io, dgram(rtod::MSG_CMD_HEARTBEAT, 700, {}), 0);
  rx(b, io, dgram(rtod::MSG_CMD_HEARTBEAT, 701, {}), 10000);
  CHECK_EQ(io.sent.size(), 1u);
  rtod::Datagram ch = decoded(io.sent[0]);
  CHECK_EQ(ch.payload[0], rtod::SESSION_CHALLENGE);
  CHECK_EQ(rtod::get_u32(ch.payload + 9), 700u);
  CHECK(ch.session == S1);
  CHECK_EQ(b.counters().udp_old_session, 2u);
  CHECK(io.uart.empty());
}

TEST(bridge_cmd_reframed_to_uart) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  std::vector<uint8_t> p = {0x01, 0xbe, 0x05, 0x00, 0x00, 0x00, 0x00};
  rx(b, io, dgram(rtod::MSG_CMD_SYNTH, 3, p), 0);
  rx(b, io, dgram(rtod::MSG_CMD_TELEMETRY, 4, {0x07}), 0);
  std::vector<uint8_t> want = frame(rtod::MSG_CMD_SYNTH, 0, p);   // the bridge's own u8 SEQ
  std::vector<uint8_t> w2 = frame(rtod::MSG_CMD_TELEMETRY, 1, {0x07});
  want.insert(want.end(), w2.begin(), w2.end());
  CHECK(io.uart == want);
  CHECK_EQ(b.counters().cmd_forwarded, 2u);
  CHECK(io.sent.empty());
  CHECK(io.edges.empty());
}

TEST(bridge_cmd_dropped_when_uart_tx_full) {
  FakeIO io;
  io.room = 12;   // a CMD_SYNTH frame is 13 bytes
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  std::vector<uint8_t> p = {0x01, 0xbe, 0x05, 0x00, 0x00, 0x00, 0x00};
  rx(b, io, dgram(rtod::MSG_CMD_SYNTH, 2, p), 0);
  CHECK(io.uart.empty());
  CHECK_EQ(b.counters().uart_tx_full, 1u);
  CHECK_EQ(b.counters().cmd_forwarded, 0u);
  CHECK_EQ(io.count_event("uart_tx_full"), 1);
  rx(b, io, dgram(rtod::MSG_CMD_TELEMETRY, 3, {0x01}), 0);   // 7 bytes: fits
  CHECK_EQ(io.uart.size(), 7u);
  CHECK(io.uart == frame(rtod::MSG_CMD_TELEMETRY, 0, {0x01}));   // SEQ not consumed by the drop
}

TEST(bridge_unexpected_type_or_length_dropped) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  rx(b, io, dgram(rtod::MSG_TOF, 2, {1, 2}), 0);           // host must not send TOF
  rx(b, io, dgram(rtod::MSG_SPIKE, 3, {1, 2, 3}), 0);      // SPIKE with a wrong payload
  rx(b, io, dgram(rtod::MSG_TLM_HELLO, 4, {1, 1}), 0);
  CHECK_EQ(b.counters().udp_bad_type, 3u);
  CHECK(io.edges.empty());
  CHECK(io.uart.empty());
  CHECK(io.sent.empty());
  CHECK_EQ(b.status_udp_bad(), 3);
}

TEST(bridge_status_datagram) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  std::vector<uint8_t> bad = frame(rtod::MSG_TOF, 1, {0xe8, 0x03});
  bad[5] ^= 1;
  uart_feed(b, bad, 0);
  uart_feed(b, frame(rtod::MSG_TOF, 1, {1, 0}), 0);
  uart_feed(b, frame(rtod::MSG_TOF, 4, {1, 0}), 0);                 // 2 frames lost
  rx(b, io, dgram(rtod::MSG_SPIKE, 2, SPIKE_P), 0, OTHER_IP, 8889);
  rx(b, io, dgram(rtod::MSG_SPIKE, 2, SPIKE_P), 0);
  rx(b, io, dgram(rtod::MSG_SPIKE, 2, SPIKE_P), 0);                 // duplicate
  rx(b, io, dgram(rtod::MSG_SPIKE, 5, SPIKE_P), 0);                 // 2 lost
  rx(b, io, dgram(rtod::MSG_TOF, 6, {1, 2}), 0);                    // bad type
  io.sent.clear();
  CHECK(b.send_status());
  CHECK_EQ(io.sent.size(), 1u);
  rtod::Datagram m = decoded(io.sent[0]);
  CHECK_EQ(m.type, rtod::MSG_BRIDGE_STATUS);
  CHECK_EQ(m.len, rtod::LEN_BRIDGE_STATUS);
  CHECK_EQ(rtod::get_u16(m.payload + 0), 1);    // uart_bad
  CHECK_EQ(rtod::get_u16(m.payload + 2), 2);    // uart_lost
  CHECK_EQ(rtod::get_u16(m.payload + 4), 1);    // udp_bad
  CHECK_EQ(rtod::get_u16(m.payload + 6), 2);    // udp_lost
  CHECK_EQ(rtod::get_u16(m.payload + 8), 1);    // udp_rejected
  CHECK_EQ(rtod::get_u16(m.payload + 10), 1);   // udp_foreign
  CHECK_EQ(rtod::get_u16(m.payload + 12), 1);   // spikes_out (the second one waits for the line)
  CHECK_EQ(rtod::get_u16(m.payload + 14), 0);   // not_sent
  CHECK_EQ(b.counters().status_sent, 1u);
}

TEST(bridge_udp_send_failure_counted_once_per_run) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  io.udp_ok = false;
  for (uint8_t s = 0; s < 3; s++) uart_feed(b, frame(rtod::MSG_TOF, s, {1, 0}), 0);
  CHECK_EQ(b.counters().udp_tx_fail, 3u);
  CHECK_EQ(io.count_event("udp_tx_fail"), 1);
  io.udp_ok = true;
  uart_feed(b, frame(rtod::MSG_TOF, 3, {1, 0}), 0);
  CHECK_EQ(io.sent.size(), 1u);
  CHECK_EQ(decoded(io.sent[0]).seq, 4u);   // failed sends still used their sequence numbers
  io.udp_ok = false;
  uart_feed(b, frame(rtod::MSG_TOF, 4, {1, 0}), 0);
  CHECK_EQ(io.count_event("udp_tx_fail"), 2);
  CHECK_EQ(b.status_not_sent(), 4);
}

TEST(bridge_hello_forwarded_and_logged_when_its_ident_cannot_be_sent) {
  FakeIO io;
  Bridge b(test_config(), io);
  open_session(b, io, S1);
  rx(b, io, dgram(rtod::MSG_CMD_HELLO, 2, {}), 0);
  CHECK_EQ(io.sent.size(), 1u);
  CHECK_EQ(decoded(io.sent[0]).type, rtod::MSG_BRIDGE_IDENT);
  CHECK_EQ(b.counters().ident_sent, 1u);
  io.udp_ok = false;
  rx(b, io, dgram(rtod::MSG_CMD_HELLO, 3, {}), 1000);
  CHECK_EQ(b.counters().ident_sent, 1u);   // not sent: not counted
  CHECK_EQ(b.counters().udp_tx_fail, 1u);
  CHECK_EQ(io.count_event("ident"), 2);    // the console still says who it is
  std::vector<uint8_t> want = frame(rtod::MSG_CMD_HELLO, 0, {});   // the Romeo is asked both times
  std::vector<uint8_t> w2 = frame(rtod::MSG_CMD_HELLO, 1, {});
  want.insert(want.end(), w2.begin(), w2.end());
  CHECK(io.uart == want);
  CHECK_EQ(b.counters().cmd_forwarded, 2u);
}

// ================================================================= console

TEST(console_queue_whole_lines_and_wrap) {
  char store[32];
  LineQueue q(store, sizeof store);
  CHECK(q.push_line("0123456789", 10));   // 12 bytes with CRLF
  CHECK(q.push_line("abcdefghij", 10));
  CHECK(!q.push_line("ABCDEFGHIJ", 10));   // 36 > 32: skipped whole
  CHECK_EQ(q.skipped, 1u);
  std::string out;
  const char* p;
  size_t n = q.peek(&p, 5);   // the serial port takes 5 bytes
  CHECK_EQ(n, 5u);
  out.append(p, n);
  q.consume(n);
  CHECK(q.push_line("xyz", 3));   // now fits, wraps around the end
  while ((n = q.peek(&p, 64)) > 0) {
    out.append(p, n);
    q.consume(n);
  }
  CHECK(out == "0123456789\r\nabcdefghij\r\nxyz\r\n");
  CHECK_EQ(q.lines, 3u);
}

TEST(console_line_formats) {
  char buf[CONSOLE_LINE_MAX];
  size_t n = format_event_line(buf, sizeof buf, 1234, EV_UDP_FOREIGN, (192u << 24) | (168u << 16) | (4u << 8) | 9u, 5555);
  CHECK(std::string(buf, n) == "EVENT t=1234 ev=udp_foreign ip=192.168.4.9 port=5555");
  n = format_event_line(buf, sizeof buf, 7, EV_UDP_MALFORMED, rtod::DGRAM_CRC, 13);
  CHECK(std::string(buf, n) == "EVENT t=7 ev=udp_malformed reason=crc len=13");
  const uint8_t ip[4] = {192, 168, 4, 1};
  n = format_wifi_line(buf, sizeof buf, 9, true, ip);
  CHECK(std::string(buf, n) == "EVENT t=9 ev=wifi_up ip=192.168.4.1");
  FakeIO io;
  Bridge b(test_config(), io);
  ConsoleLinkInfo li;
  li.wifi_up = true;
  std::memcpy(li.ip, ip, 4);
  li.console_skipped = 0xFFFFFFFFUL;
  n = format_status_line(buf, sizeof buf, 0xFFFFFFFFUL, b, li);
  CHECK(n < sizeof buf - 1);   // fits even with 10-digit counters
  CHECK(std::string(buf, n).find("STATUS t=4294967295 wifi=up ip=192.168.4.1 uart_frames=0 ") == 0);
  CHECK(std::string(buf, n).find(" console_skipped=4294967295") != std::string::npos);
}

// Sample lines for test_units.py, which parses them as the README documents.
static void console_samples() {
  char buf[CONSOLE_LINE_MAX];
  const uint8_t ip[4] = {192, 168, 4, 1};
  const uint8_t host[4] = {192, 168, 4, 2};
  std::printf("%.*s\n",
              (int)format_boot_line(buf, sizeof buf, 0, true, "robot_control", ip, host, 8889, 8888, true, false), buf);
  for (int ev = 0; ev < EV_COUNT; ev++)
    std::printf("%.*s\n", (int)format_event_line(buf, sizeof buf, 100 + ev, (BridgeEvent)ev, 3, 4), buf);
  std::printf("%.*s\n", (int)format_wifi_line(buf, sizeof buf, 200, true, ip), buf);
  std::printf("%.*s\n", (int)format_wifi_line(buf, sizeof buf, 201, false, ip), buf);
  std::printf("%.*s\n", (int)format_wifi_retry_line(buf, sizeof buf, 202, 3, true), buf);
  FakeIO io;
  Bridge b(test_config(), io);
  ConsoleLinkInfo li;
  li.wifi_up = false;
  std::memcpy(li.ip, ip, 4);
  li.console_skipped = 2;
  std::printf("%.*s\n", (int)format_status_line(buf, sizeof buf, 5000, b, li), buf);
}

// ==================================================================== main
int main(int argc, char** argv) {
  if (argc > 1 && std::strcmp(argv[1], "--list") == 0) {
    for (const TestCase& t : registry()) std::printf("%s\n", t.name);
    return 0;
  }
  if (argc > 1 && std::strcmp(argv[1], "--console-samples") == 0) {
    console_samples();
    return 0;
  }
  int ran = 0, failed = 0;
  for (const TestCase& t : registry()) {
    bool wanted = argc <= 1;
    for (int i = 1; i < argc; i++) wanted = wanted || std::strcmp(argv[i], t.name) == 0;
    if (!wanted) continue;
    int before = g_failures;
    t.fn();
    ran++;
    bool ok = g_failures == before;
    failed += !ok;
    std::printf("%s %s\n", ok ? "ok" : "FAIL", t.name);
  }
  if (ran == 0) {
    std::printf("no such test\n");
    return 2;
  }
  std::printf("%d tests, %d failed\n", ran, failed);
  return failed ? 1 : 0;
}
