// wifi_scan.cpp - WiFi.scanNetworks: the rig has one access point (the
// host's network) and no other radio around, so a scan finds it while its
// link is up and nothing otherwise. Its SSID is the one the sketch asked
// for with begin() (the rig's network answers to any name), else
// "rtod-rig"; RSSI as WiFi.RSSI() (-55 dBm), channel 1, WPA2-PSK. An active
// scan takes 120 ms per channel on 13 channels (ESP-IDF's default dwell),
// in virtual time; an async scan completes after the same time.
#include "rtod_core.h"

#if defined(RTOD_BOARD_HUZZAH32)
#include "WiFi.h"

#define WIFI_SCAN_RUNNING (-1)
#define WIFI_SCAN_FAILED (-2)

using namespace rtod;

namespace {
const uint64_t kScanNs = 13ull * 120ull * 1000000ull;
int16_t found = WIFI_SCAN_FAILED;   // results held (scanDelete: none)
uint64_t async_done = 0;
bool async_running = false;
String ssid_found;

int16_t result_now() {
  ssid_found = g.wifi.sta_ssid.empty() ? String("rtod-rig") : String(g.wifi.sta_ssid.c_str());
  return g.wifi.link ? 1 : 0;
}
}  // namespace

int16_t WiFiClass::scanNetworks(bool async, bool, bool passive, uint32_t max_ms_per_chan, uint8_t channel,
                                const char*, const uint8_t*) {
  charge(C_wifi_call);
  if (!(g.wifi.mode & WIFI_MODE_STA)) mode((wifi_mode_t)(g.wifi.mode | WIFI_MODE_STA));   // as arduino-esp32
  mutate();
  uint64_t per = passive ? (uint64_t)max_ms_per_chan * 1000000ull : 120ull * 1000000ull;
  uint64_t dur = channel ? per : kScanNs * per / (120ull * 1000000ull);
  if (async) {
    async_running = true;
    async_done = g.now + dur;
    return WIFI_SCAN_RUNNING;
  }
  delay((uint32_t)(dur / 1000000ull));
  found = result_now();
  return found;
}

int16_t WiFiClass::scanComplete() {
  charge(C_wifi_call);
  if (async_running) {
    if (g.now < async_done) return WIFI_SCAN_RUNNING;
    mutate();
    async_running = false;
    found = result_now();
  }
  return found;
}

void WiFiClass::scanDelete() {
  charge(C_wifi_call);
  mutate();
  found = WIFI_SCAN_FAILED;
  async_running = false;
}

String WiFiClass::SSID(uint8_t i) { return found > 0 && i == 0 ? ssid_found : String(); }
wifi_auth_mode_t WiFiClass::encryptionType(uint8_t i) {
  return found > 0 && i == 0 ? WIFI_AUTH_WPA2_PSK : WIFI_AUTH_OPEN;
}
int32_t WiFiClass::RSSI(uint8_t i) { return found > 0 && i == 0 ? -55 : 0; }
int32_t WiFiClass::channel(uint8_t i) { return found > 0 && i == 0 ? 1 : 0; }
int32_t WiFiClass::channel() { return g.wifi.link ? 1 : 0; }
#endif
