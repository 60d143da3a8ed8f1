// Romeo BLE of the three-sonar robot (tri_sonar): the one-sonar robot's pins
// and constants (firmware/romeo_ble/config.h: UART, maxHits, drive, fail-safe,
// motors, spike line), plus the two side sonars, the side lines that carry a
// spike's sonar and the ping schedule. The centre sonar is the one-sonar
// robot's (TRIG D8, ECHO D9).
#ifndef ROMEO_MULTI_CONFIG_H
#define ROMEO_MULTI_CONFIG_H

#include <stdint.h>

#include "../romeo_ble/config.h"

#if RTOD_TEST_BUILD
#error "romeo_multi has a production build only (no CMD_SYNTH / telemetry)"
#endif

// ---- sonars, by index (the TOF_SONAR index, docs/protocol.md "Several sonars")
static const uint8_t SONARS = 3;
// TRIG on pins without PWM: the AVR core's digitalWrite() turns a timer's PWM
// off first on a PWM pin (D3, D5, D6, D9-D11), which would put a pin-dependent
// delay into one sonar's trigger
static const uint8_t PIN_TRIG_LEFT = 12;      // left HC-SR04 (index 1)
static const uint8_t PIN_ECHO_LEFT = 13;
static const uint8_t PIN_TRIG_RIGHT = 16;     // right HC-SR04 (index 2): A2
static const uint8_t PIN_ECHO_RIGHT = 17;     // A3
// One ping at a time, round robin centre, left, right, no two triggers of
// any sonars closer than this: each sonar pings every 60 ms (SONARS x 20),
// the one-sonar robot's PING_PERIOD_MS, so its maxHits filter sees the same
// motion between readings (at 60 ms the robot's 8.8 cm/s move a wall 1.6 cm,
// 93 us of ToF, over four readings: within MAX_ERROR_US; at 120 ms they do
// not, and a wall approached head-on is never reported). No sonar hears
// another's echo: the next sonar listens (at most pulseIn's 8 ms) from 20 ms
// after the previous trigger, when an echo of that ping has travelled 6.8 m,
// from an obstacle 3.4 m away near the module's 4 m limit, and would have to
// come from inside the previous sonar's cone, 30 degrees away from its own.
static const uint16_t SONAR_PING_PERIOD_MS = 20;

// ---- side lines from the HUZZAH32: the sonar of the spike on the spike line,
// held by the bridge from before the pulse's rise (docs/protocol.md): bit 0
// on A0, bit 1 on A1; 0 = centre (and the one-sonar robot), 1 = left, 2 = right
static const uint8_t PIN_SIDE0 = 14;          // A0
static const uint8_t PIN_SIDE1 = 15;          // A1

// The uplink acknowledgement ring must span the fail-safe limit (uplink_ack.h):
// a sonar's ToF takes MAX_HITS of its pings, so (RING - SONARS) ToFs span at
// least that many times MAX_HITS pings of the round robin.
static_assert((uint32_t)(UPLINK_ACK_RING - SONARS) * MAX_HITS * SONAR_PING_PERIOD_MS > HOST_SILENCE_STOP_MS,
              "UPLINK_ACK_RING must span HOST_SILENCE_STOP_MS of ToFs");

#endif  // ROMEO_MULTI_CONFIG_H
