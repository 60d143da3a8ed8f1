// HUZZAH32 (ESP32 Feather) bridge: every pin, port, speed and timing
// constant. WiFi settings come from secrets.h when present (copy
// secrets.h.template; secrets.h is git-ignored), else the defaults below,
// which are the template's.
#ifndef HUZZAH_CONFIG_H
#define HUZZAH_CONFIG_H

#include <stdint.h>

#define RTOD_WIFI_AP 0
#define RTOD_WIFI_STA 1

#if defined(__has_include)
#if __has_include("secrets.h")
#include "secrets.h"
#define RTOD_HAVE_SECRETS 1
#endif
#endif
#ifndef RTOD_HAVE_SECRETS
#define RTOD_HAVE_SECRETS 0
#endif

// ---- defaults (= secrets.h.template)
#ifndef RTOD_WIFI_MODE
#define RTOD_WIFI_MODE RTOD_WIFI_AP
#endif
#ifndef RTOD_WIFI_SSID
#define RTOD_WIFI_SSID "robot_control"
#endif
#ifndef RTOD_WIFI_PASS
#define RTOD_WIFI_PASS ""
#endif
#ifndef RTOD_HOST_IP
#define RTOD_HOST_IP 192, 168, 4, 2
#endif
#ifndef RTOD_AP_IP
#define RTOD_AP_IP 192, 168, 4, 1
#endif
// Datagram authentication key (docs/protocol.md, "Authentication"): the same
// string as the host's [link] key_file. "" = datagrams are not authenticated.
#ifndef RTOD_LINK_KEY
#define RTOD_LINK_KEY ""
#endif

// Say loudly when the link is open: anyone who can reach the access point
// (or the network, in station mode) can then drive the robot.
#if !defined(RTOD_NATIVE) || defined(RTOD_WARN_OPEN_LINK)
#if !RTOD_HAVE_SECRETS
#warning "rtod huzzah32: no secrets.h - OPEN access point and UNAUTHENTICATED link (copy secrets.h.template to secrets.h)"
#endif
#endif

// ---- link UART to the Romeo BLE (Serial2)
static const uint8_t PIN_LINK_RX = 16;             // from the Romeo's TX (through a 5 V -> 3.3 V divider)
static const uint8_t PIN_LINK_TX = 17;             // to the Romeo's RX
static const uint32_t LINK_BAUD = 38400;
static const uint32_t UART_INTERBYTE_TIMEOUT_MS = 10;
static const uint16_t UART_RX_BUDGET = 64;         // bytes handled per loop() pass

// ---- spike line to the Romeo's D2 (INT0)
static const uint8_t PIN_SPIKE = 27;
static const uint32_t SPIKE_PULSE_WIDTH_US = 50;   // HIGH time of one pulse
static const uint32_t SPIKE_PULSE_GAP_US = 50;     // minimum LOW time between two pulses
static const uint16_t SPIKE_QUEUE_MAX = 1024;      // pending pulses kept at most
// ---- side lines to the Romeo's A0 / A1 (the three-sonar robot, firmware/romeo_multi):
// the spike's sonar, bit 0 / bit 1, held from before the pulse's rise (bridge.h)
static const uint8_t PIN_SIDE0 = 25;
static const uint8_t PIN_SIDE1 = 26;

// ---- UDP
static const uint16_t UDP_LISTEN_PORT = 8888;      // the bridge listens here
static const uint16_t UDP_HOST_PORT = 8889;        // the host's port (destination and accepted source)
static const uint8_t UDP_RX_BUDGET = 4;            // datagrams handled per loop() pass
static const uint8_t UDP_RX_BUF = 64;              // > 43 B (DGRAM_MAX): a longer datagram reads as too_long
static const uint32_t CHALLENGE_INTERVAL_MS = 50;  // at most one session challenge this often (rig choice)

// ---- WiFi supervision
static const uint32_t WIFI_CHECK_MS = 1000;        // status check period
static const uint32_t WIFI_RETRY_MS = 5000;        // down this long -> reconnect()/begin() again

// ---- console (Serial = USB, CP2104)
static const uint32_t CONSOLE_BAUD = 115200;
static const uint32_t STATUS_PERIOD_MS = 5000;     // BRIDGE_STATUS datagram + STATUS line
static const uint16_t CONSOLE_QUEUE_BYTES = 2048;

#endif
