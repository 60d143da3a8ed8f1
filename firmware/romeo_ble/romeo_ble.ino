// Romeo BLE firmware of the spiking obstacle-detection robot.
//
// Wiring only: the logic lives in maxhits.*, drive.*, synth.*, spike_ring.h,
// link_rx.h, romeo_uart.h (the UART link's frames out, hello, ident,
// status, RX drain: shared with romeo_multi) and the rtod_link library;
// every pin and constant is in config.h.
//  - ranging: one HC-SR04 ping at most every PING_PERIOD_MS, maxHits filter,
//    each accepted ToF -> one TOF frame on Serial (the link to the HUZZAH32);
//  - spike line on INT0 (RISING): the ISR stamps each edge into a ring; the
//    loop drains it into the drive state machine (forward / turn right);
//  - fail-safe (all builds): the host's heartbeats arrive as CMD_HEARTBEAT
//    frames, each acknowledging the newest ToF the host received; none for
//    HOST_SILENCE_STOP_MS, or a ToF unacknowledged that long, stops both
//    motors until a heartbeat finds the uplink fresh again;
//  - CMD_RESET (all builds): back to the boot state without a reboot (the
//    rig's known state before a test): TLM_HELLO and a ROMEO_STATUS of zeros;
//  - test build (-DRTOD_TEST_BUILD=1): CMD_SYNTH / CMD_TELEMETRY handled,
//    TLM_SPIKE / TLM_MOTOR / TLM_SENT / TLM_RAW sent when enabled. A
//    production build counts and ignores CMD frames.
// Serial writes never block: a frame that does not fit in the TX buffer is
// dropped and counted.
#include <Arduino.h>
#include <rtod_link.h>

#include "config.h"
#include "drive.h"
#include "link_rx.h"
#include "maxhits.h"
#include "observe.h"
#include "romeo_uart.h"
#include "spike_ring.h"
#include "uplink_ack.h"
#if RTOD_TEST_BUILD
#include "synth.h"
#endif

// ------------------------------------------------------------ declarations
void setup();
void loop();
static void onSpike();
static void applyMotors(DriveState s);
static void motorChanged();
static void serviceSpikes();
static void handleFrame(const rtod::Message& m);
static uint16_t ping();
static void serviceRanging();
static void sendTof(uint16_t tof);
static void serviceStatus();
static void sendStatus();
static void restart();
#if RTOD_TEST_BUILD
static void sendRaw(uint32_t trigUs, uint32_t doneUs, uint32_t echo);
#endif

// ------------------------------------------------------------------- state
static MaxHits filter(MAX_HITS, MAX_ERROR_US);
static Drive drive(TURN_TIMEOUT_MS, HOST_SILENCE_STOP_MS);
static SpikeRing<SPIKE_RING_SIZE> spikeRing;
static UplinkAck<UPLINK_ACK_RING> uplink(UPLINK_ACK_GRACE_MS, HOST_SILENCE_STOP_MS);   // send times of the ToFs the host has not acknowledged yet

static uint32_t cmdIgnored = 0;       // CMD frames a production build ignores / unknown frames
static uint32_t spikesSeen = 0;          // ISR count already given to the drive
static uint32_t lastPingUs = 0;
static bool pinged = false;
static bool resetAsked = false;       // CMD_RESET seen: restart() at the end of this loop pass

#if RTOD_TEST_BUILD
static Synth synth;
static uint8_t tlmMask = 0;           // CMD_TELEMETRY bits; off after boot
static uint32_t cmdBad = 0;           // CMD frames with a bad payload
static uint16_t pingCount = 0;        // pings since boot (TLM_RAW's index; wraps)
#endif

// --------------------------------------------------------------------- ISR
static void onSpike() {
  // Interrupts are disabled inside the ISR: millis()/micros() are safe here.
  uint32_t ms = millis();
  uint32_t us = micros();
  spikeRing.push(ms, us);
}

// ---------------------------------------------------------------- link out
static void sendTof(uint16_t tof) {
  uint8_t p[rtod::LEN_TLM_SENT > rtod::LEN_TOF ? rtod::LEN_TLM_SENT : rtod::LEN_TOF];
  rtod::put_u16(p, tof);
  rtod::put_u16(p + 2, uplink.next_seq());
  bool sent = sendFrame(rtod::MSG_TOF, p, rtod::LEN_TOF);
  if (sent) uplink.sent(millis());   // only a ToF on the wire waits for its acknowledgement
#if RTOD_TEST_BUILD
  if (sent && (tlmMask & rtod::TLM_BIT_SENT)) {
    rtod::put_u32(p + 2, millis());
    sendFrame(rtod::MSG_TLM_SENT, p, rtod::LEN_TLM_SENT);
  }
#else
  (void)sent;
#endif
}

// ------------------------------------------------------------------ motors
static void applyMotors(DriveState s) {
  MotorOutputs o = drive_outputs(s, FORWARD_PWM, TURN_PWM);
  digitalWrite(PIN_M1_DIR, o.m1_dir ? HIGH : LOW);
  digitalWrite(PIN_M2_DIR, o.m2_dir ? HIGH : LOW);
  analogWrite(PIN_M1_PWM, o.m1_pwm);
  analogWrite(PIN_M2_PWM, o.m2_pwm);
}

static void motorChanged() {
  applyMotors(drive.state());
#if RTOD_TEST_BUILD
  if (tlmMask & rtod::TLM_BIT_MOTOR) {
    uint8_t p[rtod::LEN_TLM_MOTOR];
    p[0] = (uint8_t)drive.state();
    rtod::put_u32(p + 1, millis());
    sendFrame(rtod::MSG_TLM_MOTOR, p, rtod::LEN_TLM_MOTOR);
  }
#endif
}

// ------------------------------------------------------------------ spikes
static void serviceSpikes() {
  // The drive reacts to every edge at once, from the ISR's count and the
  // newest edge's stamp (the turn timeout runs from the LAST spike).
  noInterrupts();
  uint32_t count = spikeRing.count();
  uint32_t lastMs = spikeRing.last_ms();
  interrupts();
  if (count != spikesSeen) {
    spikesSeen = count;
    if (drive.spike(lastMs)) motorChanged();
  }
  // The stamps in the ring only feed telemetry: one TLM_SPIKE each, popped
  // only when the UART has room for its frame, so none is dropped while the
  // TX buffer drains (a full ring counts its overflow; the host sees the gap
  // in TLM_SPIKE's count field).
  for (;;) {
#if RTOD_TEST_BUILD
    bool report = (tlmMask & rtod::TLM_BIT_SPIKES) != 0;
    if (report && Serial.availableForWrite() < (int)(rtod::FRAME_OVERHEAD + rtod::LEN_TLM_SPIKE)) break;
#endif
    SpikeStamp s;
    noInterrupts();
    bool have = spikeRing.pop(&s);
    interrupts();
    if (!have) break;
#if RTOD_TEST_BUILD
    if (report) {
      uint8_t p[rtod::LEN_TLM_SPIKE];
      rtod::put_u32(p, s.ms);
      rtod::put_u32(p + 4, s.us);
      rtod::put_u16(p + 8, (uint16_t)s.n);
      sendFrame(rtod::MSG_TLM_SPIKE, p, rtod::LEN_TLM_SPIKE);
    }
#endif
  }
  uint32_t now = millis();
  if (drive.update(now, uplink.late(now))) motorChanged();
}

// ----------------------------------------------------------------- link in
static void handleFrame(const rtod::Message& m) {
  if (m.type == rtod::MSG_CMD_HEARTBEAT) {   // the fail-safe, every build
    if (m.len != rtod::LEN_CMD_HEARTBEAT) {   // not this protocol's heartbeat: no sign of life
      cmdIgnored++;
      return;
    }
    if (m.payload[2] & rtod::HEARTBEAT_ACK_VALID) uplink.acked(rtod::get_u16(m.payload));
    uint32_t now = millis();
    if (drive.host_heard(now, uplink.late(now))) motorChanged();
    return;
  }
  if (m.type == rtod::MSG_CMD_HELLO) {   // identification, not a test command: every build answers
    sendIdent();
    return;
  }
  if (m.type == rtod::MSG_BRIDGE_HELLO) return;   // the bridge booted (LinkRx restarts its sequence)
  if (m.type == rtod::MSG_CMD_RESET) {   // every build: the rig's known state before a test
    resetAsked = true;
    return;
  }
#if RTOD_TEST_BUILD
  switch (m.type) {
    case rtod::MSG_CMD_SYNTH:
      if (synth.apply_command(m.payload, m.len)) {
        filter.reset();   // the new source starts a fresh maxHits count
      } else {
        cmdBad++;
      }
      break;
    case rtod::MSG_CMD_TELEMETRY:
      if (m.len == rtod::LEN_CMD_TELEMETRY) {
        tlmMask = (uint8_t)(m.payload[0] & (rtod::TLM_BIT_SPIKES | rtod::TLM_BIT_MOTOR | rtod::TLM_BIT_SENT |
                                            rtod::TLM_BIT_RAW));
      } else {
        cmdBad++;
      }
      break;
    default:
      cmdIgnored++;
      break;
  }
#else
  (void)m;
  cmdIgnored++;   // production: test-mode commands (and anything else) are ignored
#endif
}

// ----------------------------------------------------------------- ranging
#if RTOD_TEST_BUILD
// TLM_RAW: what this ping's echo looked like to the firmware, before the
// clamp and the filter (the accepted ToF alone loses the rejected readings):
// a replay of a bench run drives its ECHO pin from these (docs/replay.md).
// The delay is the time from the TRIG fall to the echo's rise as the
// firmware sees it: both micros() readings in 4 us steps, plus the time of
// the calls between them.
static void sendRaw(uint32_t trigUs, uint32_t doneUs, uint32_t echo) {
  uint8_t p[rtod::LEN_TLM_RAW];
  uint32_t delayUs = echo ? (uint32_t)(doneUs - trigUs) - echo : 0;
  rtod::put_u16(p, pingCount);
  rtod::put_u16(p + 2, (uint16_t)(echo > 0xFFFFUL ? 0xFFFFUL : echo));
  rtod::put_u16(p + 4, (uint16_t)(delayUs > 0xFFFFUL ? 0xFFFFUL : delayUs));
  rtod::put_u32(p + 6, trigUs);
  sendFrame(rtod::MSG_TLM_RAW, p, rtod::LEN_TLM_RAW);
}
#endif

static uint16_t ping() {
  digitalWrite(PIN_TRIG, LOW);
  delayMicroseconds(TRIG_LOW_US);
  digitalWrite(PIN_TRIG, HIGH);
  delayMicroseconds(TRIG_HIGH_US);
  digitalWrite(PIN_TRIG, LOW);
#if RTOD_TEST_BUILD
  // only when asked for: with TLM_RAW off the ping's timing is the
  // production build's (no extra micros() calls)
  bool raw = (tlmMask & rtod::TLM_BIT_RAW) != 0;
  uint32_t trigUs = raw ? micros() : 0;
#endif
  // Blocks at most PULSEIN_TIMEOUT_US; 0 (no echo / too far) reads as far.
  uint32_t echo = pulseIn(PIN_ECHO, HIGH, PULSEIN_TIMEOUT_US);
#if RTOD_TEST_BUILD
  if (raw) sendRaw(trigUs, micros(), echo);
  pingCount++;
#endif
  return clamp_echo(echo, TOF_MAX_US);
}

static void serviceRanging() {
  uint32_t now = micros();
  // two micros() readings can be one step short of the true interval: wait one more step
  if (pinged && (uint32_t)(now - lastPingUs) < (uint32_t)PING_PERIOD_MS * 1000UL + MICROS_STEP_US) return;
  lastPingUs = now;
  pinged = true;
  uint16_t tof;
#if RTOD_TEST_BUILD
  if (synth.active()) {
    tof = clamp_echo(synth.next(), TOF_MAX_US);   // replaces the reading; no trigger pulse
  } else {
    tof = ping();
  }
#else
  tof = ping();
#endif
  uint16_t accepted;
  RTOD_OBSERVE(RTOD_OBS_MAXHITS, tof, filter.first(), filter.hits());   // nothing on the AVR
  if (filter.push(tof, &accepted)) sendTof(accepted);
}

// ------------------------------------------------------------------ status
// The Romeo's own drop counters, so that none of its losses is silent: a
// ROMEO_STATUS frame every STATUS_PERIOD_MS (running totals, u16, wrap).
static void sendStatus() {
  noInterrupts();
  uint32_t lost = spikeRing.overflow();
  interrupts();
  uint32_t ignored = cmdIgnored;
#if RTOD_TEST_BUILD
  ignored += cmdBad;
#endif
  sendStatusFrame(ignored, lost, drive);
}

static void serviceStatus() {
  if (statusDue()) sendStatus();
}

// ------------------------------------------------------------------- reset
static void afterHello() {}   // one sonar: no multi-sonar extension to announce

// CMD_RESET: every piece of state the link can observe back to its boot
// value (no watchdog reboot: the same path on the chip, simavr and the
// native core), then the boot hello and a status of zeros, so the rig can
// tell that the state is fresh. The reset came from the host: it was heard.
static void restart() {
  resetAsked = false;
  filter.reset();
  drive = Drive(TURN_TIMEOUT_MS, HOST_SILENCE_STOP_MS);
  uplink = UplinkAck<UPLINK_ACK_RING>(UPLINK_ACK_GRACE_MS, HOST_SILENCE_STOP_MS);
  drive.host_heard(millis(), false);
  applyMotors(drive.state());
  noInterrupts();
  spikeRing.clear();
  interrupts();
  restartUart();
  cmdIgnored = 0;
  spikesSeen = 0;
  pinged = false;
  lastPingUs = 0;
#if RTOD_TEST_BUILD
  synth = Synth();
  tlmMask = 0;
  cmdBad = 0;
  pingCount = 0;
#endif
  sendHello();
  sendStatus();
  lastStatusMs = millis();
}

// ------------------------------------------------------------ setup / loop
void setup() {
  Serial.begin(UART_BAUD);

  pinMode(PIN_TRIG, OUTPUT);
  digitalWrite(PIN_TRIG, LOW);
  pinMode(PIN_ECHO, INPUT);

  pinMode(PIN_M1_DIR, OUTPUT);
  pinMode(PIN_M2_DIR, OUTPUT);
  pinMode(PIN_M1_PWM, OUTPUT);
  pinMode(PIN_M2_PWM, OUTPUT);
  applyMotors(drive.state());

  pinMode(PIN_SPIKE, INPUT);
  attachInterrupt(digitalPinToInterrupt(PIN_SPIKE), onSpike, RISING);

  sendHello();
}

void loop() {
  serviceSpikes();
  serviceUart();
  serviceRanging();   // may block up to PULSEIN_TIMEOUT_US; spikes are stamped by the ISR meanwhile
  serviceSpikes();    // react to spikes that arrived during the ping right away
  serviceStatus();
  if (resetAsked) restart();
}
