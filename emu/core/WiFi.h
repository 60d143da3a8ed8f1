// WiFi.h - ESP32 WiFi (arduino-esp32 compatible subset), native core.
//
// The radio is one "link" the rig controls from Python (wifi_set_link): in
// AP mode it means a station (the host) is associated, in STA mode that the
// access point is reachable. Nothing here takes real time beyond the call
// costs: connecting happens when the rig says so.
#ifndef WiFi_h
#define WiFi_h

#if !defined(RTOD_BOARD_HUZZAH32)
#error "WiFi.h: only the HUZZAH32 (ESP32) board has WiFi"
#endif

#include <stdint.h>

#include "Arduino.h"
#include "IPAddress.h"
#include "WiFiUdp.h"
#include "WiFiEvents.h"

typedef enum {
  WIFI_MODE_NULL = 0,
  WIFI_MODE_STA,
  WIFI_MODE_AP,
  WIFI_MODE_APSTA,
  WIFI_MODE_MAX
} wifi_mode_t;
#define WiFiMode_t wifi_mode_t
#define WIFI_OFF WIFI_MODE_NULL
#define WIFI_STA WIFI_MODE_STA
#define WIFI_AP WIFI_MODE_AP
#define WIFI_AP_STA WIFI_MODE_APSTA

typedef enum {
  WL_NO_SHIELD = 255,
  WL_STOPPED = 254,
  WL_IDLE_STATUS = 0,
  WL_NO_SSID_AVAIL = 1,
  WL_SCAN_COMPLETED = 2,
  WL_CONNECTED = 3,
  WL_CONNECT_FAILED = 4,
  WL_CONNECTION_LOST = 5,
  WL_DISCONNECTED = 6
} wl_status_t;

// the access point's security (arduino-esp32 / ESP-IDF wifi_auth_mode_t)
typedef enum {
  WIFI_AUTH_OPEN = 0,
  WIFI_AUTH_WEP,
  WIFI_AUTH_WPA_PSK,
  WIFI_AUTH_WPA2_PSK,
  WIFI_AUTH_WPA_WPA2_PSK,
  WIFI_AUTH_WPA2_ENTERPRISE,
  WIFI_AUTH_ENTERPRISE = WIFI_AUTH_WPA2_ENTERPRISE,
  WIFI_AUTH_WPA3_PSK,
  WIFI_AUTH_WPA2_WPA3_PSK,
  WIFI_AUTH_WAPI_PSK,
  WIFI_AUTH_MAX
} wifi_auth_mode_t;

class WiFiClass {
 public:
  // generic
  bool mode(wifi_mode_t m);
  wifi_mode_t getMode();
  bool setSleep(bool enabled);
  bool setAutoReconnect(bool autoReconnect);
  bool getAutoReconnect();
  // soft AP
  bool softAP(const char* ssid, const char* passphrase = nullptr, int channel = 1, int ssid_hidden = 0,
              int max_connection = 4, bool ftm_responder = false);
  bool softAPConfig(IPAddress local_ip, IPAddress gateway, IPAddress subnet,
                    IPAddress dhcp_lease_start = (uint32_t)0);
  bool softAPdisconnect(bool wifioff = false);
  IPAddress softAPIP();
  uint8_t softAPgetStationNum();
  // station
  wl_status_t begin(const char* ssid, const char* passphrase = nullptr, int32_t channel = 0,
                    const uint8_t* bssid = nullptr, bool connect = true);
  bool config(IPAddress local_ip, IPAddress gateway, IPAddress subnet, IPAddress dns1 = (uint32_t)0,
              IPAddress dns2 = (uint32_t)0);
  bool reconnect();
  bool disconnect(bool wifioff = false, bool eraseap = false);
  bool isConnected();
  wl_status_t status();
  uint8_t waitForConnectResult(unsigned long timeoutLength = 60000);
  IPAddress localIP();
  wl_status_t begin(const String& ssid, const String& passphrase = String(), int32_t channel = 0,
                    const uint8_t* bssid = nullptr, bool connect = true) {
    return begin(ssid.c_str(), passphrase.length() ? passphrase.c_str() : nullptr, channel, bssid, connect);
  }
  // esp32_api.cpp: no radio model, fixed values (emu/core/README.md)
  int8_t RSSI();
  uint8_t* macAddress(uint8_t* mac);
  String macAddress();
  String softAPmacAddress();
  String SSID();
  // scan (esp32/wifi_scan.cpp): the rig's access point, when its link is up
  int16_t scanNetworks(bool async = false, bool show_hidden = false, bool passive = false,
                       uint32_t max_ms_per_chan = 300, uint8_t channel = 0, const char* ssid = nullptr,
                       const uint8_t* bssid = nullptr);
  int16_t scanComplete();
  void scanDelete();
  String SSID(uint8_t networkItem);
  wifi_auth_mode_t encryptionType(uint8_t networkItem);
  int32_t RSSI(uint8_t networkItem);
  int32_t channel(uint8_t networkItem);
  int32_t channel();
  // events (esp32/wifi_events.cpp): called from the rig's event task
  wifi_event_id_t onEvent(WiFiEventCb cb, arduino_event_id_t event = ARDUINO_EVENT_MAX);
  wifi_event_id_t onEvent(WiFiEventFuncCb cb, arduino_event_id_t event = ARDUINO_EVENT_MAX);
  wifi_event_id_t onEvent(WiFiEventSysCb cb, arduino_event_id_t event = ARDUINO_EVENT_MAX);
  void removeEvent(WiFiEventCb cb, arduino_event_id_t event = ARDUINO_EVENT_MAX);
  void removeEvent(WiFiEventSysCb cb, arduino_event_id_t event = ARDUINO_EVENT_MAX);
  void removeEvent(wifi_event_id_t id);
};

extern WiFiClass WiFi;

#endif
