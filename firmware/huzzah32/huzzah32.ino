// HUZZAH32 (ESP32 Feather) firmware: the WiFi <-> UART bridge of the robot.
//
// Wiring only: the logic is bridge.* (plain C++) and console.* (console line
// format, see README.md); every pin and constant is in config.h, WiFi
// settings in secrets.h (copy secrets.h.template) or the defaults.
//  - Serial2 (RX 16 / TX 17, 38400 8N1): frames from/to the Romeo BLE;
//  - WiFiUDP on 8888: datagrams from the host (only RTOD_HOST_IP:8889
//    accepted), datagrams to the host's 8889;
//  - GPIO 27: one pulse per SPIKE datagram, generated from loop() with micros();
//  - Serial (USB, 115200): BOOT/STATUS/EVENT lines, queued and written only
//    as far as availableForWrite() allows.
// Nothing here waits: no delay(), no loops on WiFi state.
#include <Arduino.h>
#include <WiFi.h>
#include <WiFiUdp.h>
#include <esp_random.h>
#include <rtod_link.h>

#include "bridge.h"
#include "config.h"
#include "console.h"

// ------------------------------------------------------------ declarations
void setup();
void loop();
static void consoleLine(const char* text, size_t len);
static void consoleDrain();
static bool wifiStart();
static void serviceWifi(uint32_t now_ms);
static void serviceUart();
static void serviceUdp();
static void serviceStatus(uint32_t now_ms);
static void currentIp(uint8_t out[4]);
static BridgeConfig makeConfig();

// ------------------------------------------------------------------- state
static const uint8_t kHostIp[4] = {RTOD_HOST_IP};
static const uint8_t kApIp[4] = {RTOD_AP_IP};
static const bool kApMode = (RTOD_WIFI_MODE == RTOD_WIFI_AP);
static const bool kOpenAp = (sizeof(RTOD_WIFI_PASS) <= 1);
static const char kLinkKey[] = RTOD_LINK_KEY;

static WiFiUDP udp;
static char consoleStore[CONSOLE_QUEUE_BYTES];
static LineQueue console(consoleStore, sizeof(consoleStore));
static char lineBuf[CONSOLE_LINE_MAX];

static bool wifiUp = false;
static bool apStarted = false;
static uint32_t lastWifiCheckMs = 0;
static uint32_t lastWifiActionMs = 0;
static uint32_t wifiAttempts = 0;
static uint32_t lastStatusMs = 0;

class SketchIO : public BridgeIO {
 public:
  bool udp_send(const uint8_t* data, size_t len) override {
    if (!wifiUp) return false;
    IPAddress host(kHostIp[0], kHostIp[1], kHostIp[2], kHostIp[3]);
    if (!udp.beginPacket(host, UDP_HOST_PORT)) return false;
    udp.write(data, len);
    return udp.endPacket() == 1;
  }
  size_t uart_room() override {
    int n = Serial2.availableForWrite();
    return n > 0 ? (size_t)n : 0;
  }
  void uart_write(const uint8_t* data, size_t len) override { Serial2.write(data, len); }
  void spike_pin(bool high) override { digitalWrite(PIN_SPIKE, high ? HIGH : LOW); }
  void side_pins(uint8_t code) override {
    if (!sideReady) {   // from the first spike of a side sonar on: a one-sonar robot's bridge never drives them
      pinMode(PIN_SIDE0, OUTPUT);
      pinMode(PIN_SIDE1, OUTPUT);
      sideReady = true;
    }
    digitalWrite(PIN_SIDE0, (code & 1) ? HIGH : LOW);
    digitalWrite(PIN_SIDE1, (code & 2) ? HIGH : LOW);
  }

 private:
  bool sideReady = false;
  uint64_t random64() override { return ((uint64_t)esp_random() << 32) | esp_random(); }
  void event(BridgeEvent ev, uint32_t a, uint32_t b) override {
    consoleLine(lineBuf, format_event_line(lineBuf, sizeof(lineBuf), millis(), ev, a, b));
  }
};

static SketchIO io;

static BridgeConfig makeConfig() {
  BridgeConfig c;
  for (uint8_t i = 0; i < 4; i++) c.host_ip[i] = kHostIp[i];
  c.host_port = UDP_HOST_PORT;
  c.pulse_width_us = SPIKE_PULSE_WIDTH_US;
  c.pulse_gap_us = SPIKE_PULSE_GAP_US;
  c.uart_timeout_ms = UART_INTERBYTE_TIMEOUT_MS;
  c.pulse_queue_max = SPIKE_QUEUE_MAX;
  c.firmware_id = rtod::FIRMWARE_ID;
  c.wifi_mode = kApMode ? 0 : 1;
  c.challenge_interval_ms = CHALLENGE_INTERVAL_MS;
  c.key.data = (const uint8_t*)kLinkKey;
  c.key.len = sizeof(kLinkKey) - 1;
  return c;
}

static Bridge bridge(makeConfig(), io);

// ----------------------------------------------------------------- console
static void consoleLine(const char* text, size_t len) { console.push_line(text, len); }

static void consoleDrain() {
  for (uint8_t pass = 0; pass < 2; pass++) {   // two runs: the queue may wrap
    int room = Serial.availableForWrite();
    if (room <= 0) return;
    const char* p;
    size_t n = console.peek(&p, (size_t)room);
    if (n == 0) return;
    Serial.write((const uint8_t*)p, n);
    console.consume(n);
  }
}

// -------------------------------------------------------------------- WiFi
static void currentIp(uint8_t out[4]) {
  IPAddress ip = kApMode ? WiFi.softAPIP() : WiFi.localIP();
  for (uint8_t i = 0; i < 4; i++) out[i] = ip[i];
}

static bool wifiStart() {
  if (kApMode) {
    WiFi.mode(WIFI_AP);
    IPAddress self(kApIp[0], kApIp[1], kApIp[2], kApIp[3]);
    IPAddress mask(255, 255, 255, 0);
    WiFi.softAPConfig(self, self, mask);
    return WiFi.softAP(RTOD_WIFI_SSID, kOpenAp ? NULL : RTOD_WIFI_PASS);
  }
  WiFi.mode(WIFI_STA);
  WiFi.setAutoReconnect(true);
  WiFi.begin(RTOD_WIFI_SSID, RTOD_WIFI_PASS);
  return true;
}

static void serviceWifi(uint32_t now_ms) {
  if ((uint32_t)(now_ms - lastWifiCheckMs) < WIFI_CHECK_MS) return;
  lastWifiCheckMs = now_ms;
  bool up;
  if (kApMode) {
    if (!apStarted) apStarted = wifiStart();   // retried once per check, never waited for
    up = apStarted;
  } else {
    up = (WiFi.status() == WL_CONNECTED);
  }
  if (up != wifiUp) {
    wifiUp = up;
    lastWifiActionMs = now_ms;
    uint8_t ip[4];
    currentIp(ip);
    consoleLine(lineBuf, format_wifi_line(lineBuf, sizeof(lineBuf), now_ms, up, ip));
  }
  if (!kApMode && !up && (uint32_t)(now_ms - lastWifiActionMs) >= WIFI_RETRY_MS) {
    lastWifiActionMs = now_ms;
    wifiAttempts++;
    bool full = (wifiAttempts % 3 == 0);   // every third try: disconnect + begin
    if (full) {
      WiFi.disconnect();
      WiFi.begin(RTOD_WIFI_SSID, RTOD_WIFI_PASS);
    } else {
      WiFi.reconnect();
    }
    consoleLine(lineBuf, format_wifi_retry_line(lineBuf, sizeof(lineBuf), now_ms, wifiAttempts, full));
  }
}

// -------------------------------------------------------------------- link
static void serviceUart() {
  uint16_t budget = UART_RX_BUDGET;
  while (budget > 0 && Serial2.available() > 0) {
    budget--;
    int c = Serial2.read();
    if (c < 0) break;
    bridge.uart_rx((uint8_t)c, millis());
    bridge.pulses(micros());
  }
  if (Serial2.available() <= 0) bridge.uart_check_timeout(millis());
}

static void serviceUdp() {
  for (uint8_t i = 0; i < UDP_RX_BUDGET; i++) {
    int size = udp.parsePacket();
    // 0: nothing waiting -- or an empty datagram, which WiFiUDP cannot tell
    // apart (docs/protocol.md, "What the bridge cannot count")
    if (size <= 0) return;
    uint8_t buf[UDP_RX_BUF];
    int n = udp.read(buf, sizeof(buf));   // a longer datagram is cut to 32 B: decodes as too_long
    if (n < 0) n = 0;
    IPAddress rip = udp.remoteIP();
    uint8_t ip[4] = {rip[0], rip[1], rip[2], rip[3]};
    bridge.udp_rx(ip, udp.remotePort(), buf, (size_t)n, micros());
    bridge.pulses(micros());
  }
}

static void serviceStatus(uint32_t now_ms) {
  if ((uint32_t)(now_ms - lastStatusMs) < STATUS_PERIOD_MS) return;
  lastStatusMs = now_ms;
  bridge.send_status();
  ConsoleLinkInfo li;
  li.wifi_up = wifiUp;
  currentIp(li.ip);
  li.console_skipped = console.skipped;
  consoleLine(lineBuf, format_status_line(lineBuf, sizeof(lineBuf), now_ms, bridge, li));
}

// ------------------------------------------------------------ setup / loop
void setup() {
  Serial.begin(CONSOLE_BAUD);
  Serial2.begin(LINK_BAUD, SERIAL_8N1, PIN_LINK_RX, PIN_LINK_TX);
  pinMode(PIN_SPIKE, OUTPUT);
  digitalWrite(PIN_SPIKE, LOW);

  uint32_t now = millis();
  bool started = wifiStart();
  if (kApMode) apStarted = started;
  udp.begin(UDP_LISTEN_PORT);
  bridge.boot();   // BRIDGE_HELLO: the Romeo restarts its count of our frame SEQ
  lastWifiActionMs = now;
  lastStatusMs = now;
  lastWifiCheckMs = now - WIFI_CHECK_MS;   // first WiFi check on the first loop()

  uint8_t ip[4];
  currentIp(ip);
  consoleLine(lineBuf, format_boot_line(lineBuf, sizeof(lineBuf), now, kApMode, RTOD_WIFI_SSID, ip, kHostIp,
                                        UDP_HOST_PORT, UDP_LISTEN_PORT, kApMode && kOpenAp,
                                        bridge.authenticated()));
}

void loop() {
  bridge.pulses(micros());
  serviceUart();
  bridge.pulses(micros());
  serviceUdp();
  bridge.pulses(micros());
  uint32_t now = millis();
  serviceWifi(now);
  serviceStatus(now);
  consoleDrain();
}
