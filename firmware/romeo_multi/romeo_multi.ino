// Romeo BLE firmware of the three-sonar robot (tri_sonar): the one-sonar
// robot's firmware (firmware/romeo_ble) with three HC-SR04s and a turn away
// from the side that sees the obstacle (the published system's future work).
//
// Wiring only: the filter, the drive, the link receiver, the UART link's
// frames out, hello, ident and status (romeo_uart.h) and the uplink
// acknowledgement are romeo_ble's units (maxhits.*, drive.*, link_rx.h,
// romeo_uart.h, uplink_ack.h, shared as a library folder: no copy);
// every pin and constant is in config.h (over romeo_ble's config.h).
//  - ranging: one ping at a time, round robin centre, left, right, at most
//    one every SONAR_PING_PERIOD_MS (so no sonar hears another's echo); one
//    maxHits filter per sonar; each accepted ToF -> one TOF_SONAR frame with
//    the sonar's index (the multi-sonar extension, docs/protocol.md);
//  - spike line on INT0 (RISING), as romeo_ble; the ISR also reads the two
//    side lines the bridge holds during the pulse (the spike's sonar): a spike
//    of the left or centre sonar turns the robot right, of the right sonar
//    left; forward again 500 ms after the last spike (side_drive.h);
//  - fail-safe, CMD_RESET, CMD_HELLO and ROMEO_STATUS as romeo_ble; at boot
//    and reset TLM_HELLO, and after CMD_HELLO's TLM_IDENT, comes TLM_SONARS
//    (the multi-sonar extension's version, the number of sonars).
// Production build only; serial writes never block (a frame that does not
// fit in the TX buffer is dropped and counted).
#include <Arduino.h>
#include <rtod_link.h>

#include "config.h"
#include "drive.h"
#include "link_rx.h"
#include "maxhits.h"
#include "observe.h"
#include "romeo_uart.h"
#include "side_drive.h"
#include "uplink_ack.h"

// ------------------------------------------------------------ declarations
void setup();
void loop();
static void onSpike();
static void applyMotors(uint8_t s);
static void serviceSpikes();
static void handleFrame(const rtod::Message& m);
static uint16_t ping(uint8_t sonar);
static void serviceRanging();
static void sendTof(uint8_t sonar, uint16_t tof);
static void serviceStatus();
static void sendStatus();
static void sendSonars();
static void restart();

// ------------------------------------------------------------------- state
static const uint8_t TRIG_PINS[SONARS] = {PIN_TRIG, PIN_TRIG_LEFT, PIN_TRIG_RIGHT};   // by sonar index
static const uint8_t ECHO_PINS[SONARS] = {PIN_ECHO, PIN_ECHO_LEFT, PIN_ECHO_RIGHT};
static MaxHits filters[SONARS] = {MaxHits(MAX_HITS, MAX_ERROR_US), MaxHits(MAX_HITS, MAX_ERROR_US),
                                  MaxHits(MAX_HITS, MAX_ERROR_US)};
static SideDrive drive(TURN_TIMEOUT_MS, HOST_SILENCE_STOP_MS);
static UplinkAck<UPLINK_ACK_RING> uplink(UPLINK_ACK_GRACE_MS, HOST_SILENCE_STOP_MS);

// The spike ISR's count, the newest edge's millis() and the side lines then.
// No ring of stamps: they only feed a test build's telemetry (romeo_ble), and
// draining one would lengthen every loop pass.
static volatile uint32_t spikeCount = 0;
static volatile uint32_t spikeLastMs = 0;
static volatile uint8_t lastSide = rtod::SONAR_CENTRE;
static uint32_t cmdIgnored = 0;
static uint32_t spikesSeen = 0;
static uint32_t lastPingUs = 0;
static bool pinged = false;
static uint8_t nextSonar = 0;
static bool resetAsked = false;

// --------------------------------------------------------------------- ISR
static void onSpike() {
  spikeLastMs = millis();
  lastSide = (uint8_t)((digitalRead(PIN_SIDE0) == HIGH ? 1 : 0) | (digitalRead(PIN_SIDE1) == HIGH ? 2 : 0));
  spikeCount++;
}

// ---------------------------------------------------------------- link out
static void sendTof(uint8_t sonar, uint16_t tof) {
  uint8_t p[rtod::LEN_TOF_SONAR];
  rtod::put_u16(p, tof);
  rtod::put_u16(p + 2, uplink.next_seq());   // one tof_seq for all sonars: the heartbeat acknowledges it
  p[4] = sonar;
  if (sendFrame(rtod::MSG_TOF_SONAR, p, rtod::LEN_TOF_SONAR)) uplink.sent(millis());
}

// ------------------------------------------------------------------ motors
static void applyMotors(uint8_t s) {
  MotorOutputs o = side_drive_outputs(s, FORWARD_PWM, TURN_PWM);
  digitalWrite(PIN_M1_DIR, o.m1_dir ? HIGH : LOW);
  digitalWrite(PIN_M2_DIR, o.m2_dir ? HIGH : LOW);
  analogWrite(PIN_M1_PWM, o.m1_pwm);
  analogWrite(PIN_M2_PWM, o.m2_pwm);
}

// ------------------------------------------------------------------ spikes
static void serviceSpikes() {
  noInterrupts();
  uint32_t count = spikeCount;
  uint32_t lastMs = spikeLastMs;
  uint8_t side = lastSide;
  interrupts();
  if (count != spikesSeen) {
    spikesSeen = count;
    // turn away from the side that fired: right sonar -> left; left or centre -> right
    if (drive.spike(lastMs, side == rtod::SONAR_RIGHT)) applyMotors(drive.state());
  }
  uint32_t now = millis();
  if (drive.update(now, uplink.late(now))) applyMotors(drive.state());
}

// ----------------------------------------------------------------- link in
static void handleFrame(const rtod::Message& m) {
  if (m.type == rtod::MSG_CMD_HEARTBEAT) {
    if (m.len != rtod::LEN_CMD_HEARTBEAT) {
      cmdIgnored++;
      return;
    }
    if (m.payload[2] & rtod::HEARTBEAT_ACK_VALID) uplink.acked(rtod::get_u16(m.payload));
    uint32_t now = millis();
    if (drive.host_heard(now, uplink.late(now))) applyMotors(drive.state());
    return;
  }
  if (m.type == rtod::MSG_CMD_HELLO) {   // who this board is: its identity, then its sonars
    sendIdent();
    sendSonars();
    return;
  }
  if (m.type == rtod::MSG_BRIDGE_HELLO) return;
  if (m.type == rtod::MSG_CMD_RESET) {
    resetAsked = true;
    return;
  }
  cmdIgnored++;   // production: test-mode commands (and anything else) are ignored
}

// ----------------------------------------------------------------- ranging
static uint16_t ping(uint8_t sonar) {
  uint8_t trig = TRIG_PINS[sonar];
  digitalWrite(trig, LOW);
  delayMicroseconds(TRIG_LOW_US);
  digitalWrite(trig, HIGH);
  delayMicroseconds(TRIG_HIGH_US);
  digitalWrite(trig, LOW);
  // Blocks at most PULSEIN_TIMEOUT_US; 0 (no echo / too far) reads as far.
  uint32_t echo = pulseIn(ECHO_PINS[sonar], HIGH, PULSEIN_TIMEOUT_US);
  return clamp_echo(echo, TOF_MAX_US);
}

static void serviceRanging() {
  uint32_t now = micros();
  if (pinged && (uint32_t)(now - lastPingUs) < (uint32_t)SONAR_PING_PERIOD_MS * 1000UL + MICROS_STEP_US) return;
  lastPingUs = now;
  pinged = true;
  uint8_t sonar = nextSonar;
  if (++nextSonar >= SONARS) nextSonar = 0;   // no modulo: a division is ~200 cycles on the AVR
  uint16_t tof = ping(sonar);
  uint16_t accepted;
  RTOD_OBSERVE(RTOD_OBS_MAXHITS, tof, filters[sonar].first(), filters[sonar].hits());   // nothing on the AVR
  if (filters[sonar].push(tof, &accepted)) sendTof(sonar, accepted);
}

// ------------------------------------------------------------------ status
static void sendStatus() {
  uint32_t lost = 0;   // no stamps kept (romeo_ble: its ring's overflow)
  sendStatusFrame(cmdIgnored, lost, drive);
}

static void serviceStatus() {
  if (statusDue()) sendStatus();
}

// ------------------------------------------------------------------- reset
static void afterHello() {   // TLM_HELLO's sequel: the sonars
  sendSonars();
}

static void sendSonars() {   // the multi-sonar extension's version and the number of sonars
  uint8_t ext[rtod::LEN_TLM_SONARS];
  ext[0] = rtod::SONAR_EXT_VERSION;
  ext[1] = SONARS;
  sendFrame(rtod::MSG_TLM_SONARS, ext, rtod::LEN_TLM_SONARS);
}

static void restart() {
  resetAsked = false;
  for (uint8_t i = 0; i < SONARS; i++) filters[i].reset();
  drive = SideDrive(TURN_TIMEOUT_MS, HOST_SILENCE_STOP_MS);
  uplink = UplinkAck<UPLINK_ACK_RING>(UPLINK_ACK_GRACE_MS, HOST_SILENCE_STOP_MS);
  drive.host_heard(millis(), false);
  applyMotors(drive.state());
  noInterrupts();
  spikeCount = 0;
  spikeLastMs = 0;
  lastSide = rtod::SONAR_CENTRE;
  interrupts();
  restartUart();
  cmdIgnored = 0;
  spikesSeen = 0;
  pinged = false;
  lastPingUs = 0;
  nextSonar = 0;
  sendHello();
  sendStatus();
  lastStatusMs = millis();
}

// ------------------------------------------------------------ setup / loop
void setup() {
  Serial.begin(UART_BAUD);
  for (uint8_t i = 0; i < SONARS; i++) {
    pinMode(TRIG_PINS[i], OUTPUT);
    digitalWrite(TRIG_PINS[i], LOW);
    pinMode(ECHO_PINS[i], INPUT);
  }
  pinMode(PIN_M1_DIR, OUTPUT);
  pinMode(PIN_M2_DIR, OUTPUT);
  pinMode(PIN_M1_PWM, OUTPUT);
  pinMode(PIN_M2_PWM, OUTPUT);
  applyMotors(drive.state());

  pinMode(PIN_SIDE0, INPUT);
  pinMode(PIN_SIDE1, INPUT);
  pinMode(PIN_SPIKE, INPUT);
  attachInterrupt(digitalPinToInterrupt(PIN_SPIKE), onSpike, RISING);

  sendHello();
}

// One serviceSpikes() a pass, right after the ranging (romeo_ble has one more
// before it): the idle pass is a third shorter (about 350 cycles, 22 us), so
// the turn and the 500 ms timeout come as soon after a spike or a millis()
// tick as romeo_ble's, though each pass does three sonars' bookkeeping.
void loop() {
  serviceUart();
  serviceRanging();   // may block up to PULSEIN_TIMEOUT_US; spikes are stamped by the ISR meanwhile
  serviceSpikes();
  serviceStatus();
  if (resetAsked) restart();
}
