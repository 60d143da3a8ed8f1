// Romeo BLE (ATmega328P, 16 MHz): every pin, speed and timing constant.
// Wiring follows the original robot (docs/../shared/spec/system.md,
// "Conventions of the original group's robot").
#ifndef ROMEO_CONFIG_H
#define ROMEO_CONFIG_H

#include <stdint.h>

#ifndef RTOD_TEST_BUILD
#define RTOD_TEST_BUILD 0   // -DRTOD_TEST_BUILD=1 builds the test image
#endif

// ---- pins
static const uint8_t PIN_TRIG = 8;        // HC-SR04 trigger (D8)
static const uint8_t PIN_ECHO = 9;        // HC-SR04 echo (D9)
static const uint8_t PIN_M1_DIR = 4;      // motor 1 (left) direction
static const uint8_t PIN_M1_PWM = 5;      // motor 1 PWM
static const uint8_t PIN_M2_DIR = 7;      // motor 2 (right) direction
static const uint8_t PIN_M2_PWM = 6;      // motor 2 PWM
static const uint8_t PIN_SPIKE = 2;       // spike line from the HUZZAH32 (D2 = INT0), RISING edge

// ---- link UART (Serial: the Romeo's only UART)
static const uint32_t UART_BAUD = 38400;          // 0.2 % error at 16 MHz
static const uint16_t UART_INTERBYTE_TIMEOUT_MS = 10;

// ---- ranging
static const uint16_t PING_PERIOD_MS = 60;        // no two triggers closer than this
static const uint8_t MICROS_STEP_US = 4;          // micros() advances in 4 us steps at 16 MHz
static const uint16_t TRIG_LOW_US = 2;            // settle LOW before the trigger pulse
static const uint16_t TRIG_HIGH_US = 10;          // HC-SR04 trigger pulse width
// pulseIn timeout: the maximum useful echo (TOF_MAX_US = 5883 us) plus about
// 2 ms for the HC-SR04's delay between trigger and echo rise. Anything longer
// (or no echo at all, which holds ECHO high ~38 ms) reads as "far".
static const uint32_t PULSEIN_TIMEOUT_US = 8000;
static const uint16_t TOF_MAX_US = 5883;          // ~100 cm; no-echo and over-range clamp here

// ---- maxHits filter
static const uint8_t MAX_HITS = 4;
static const uint16_t MAX_ERROR_US = 120;

// ---- drive
static const uint32_t TURN_TIMEOUT_MS = 500;      // forward again 500 ms after the LAST spike
// Fail-safe: both motors stop when no host heartbeat (CMD_HEARTBEAT, sent
// every 100 ms) has arrived for this long; the next one restarts them. Rig
// choice: 10 heartbeats, well above the UDP/UART latency and the 800 ms
// WiFi stalls of a station in power save (docs/emulator-models.md 3a).
static const uint32_t HOST_SILENCE_STOP_MS = 1000;
// The same limit for the uplink: the motors stop when a ToF has waited
// UPLINK_ACK_GRACE_MS for the host's acknowledgement (in its heartbeats) and
// the newest ToF the host did acknowledge was sent HOST_SILENCE_STOP_MS ago
// (uplink_ack.h). The grace is 3 heartbeat periods: an acknowledgement
// normally takes one plus the link's latency. The ring of send times must
// span the limit: (ring - 1) pings, at least PING_PERIOD_MS apart; 32 x 4
// bytes of RAM.
static const uint32_t UPLINK_ACK_GRACE_MS = 300;
static const uint8_t UPLINK_ACK_RING = 32;
static_assert((uint32_t)(UPLINK_ACK_RING - 1) * PING_PERIOD_MS > HOST_SILENCE_STOP_MS,
              "UPLINK_ACK_RING must span HOST_SILENCE_STOP_MS of pings");
static const uint8_t FORWARD_PWM = 150;
static const uint8_t TURN_PWM = 150;

// ---- status
static const uint32_t STATUS_PERIOD_MS = 5000;    // ROMEO_STATUS frame (drop counters) every 5 s

// ---- spike ISR ring
static const uint8_t SPIKE_RING_SIZE = 8;         // power of two

#endif  // ROMEO_CONFIG_H
