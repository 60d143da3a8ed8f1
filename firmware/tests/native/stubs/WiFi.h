// Declarations-only stub (see Arduino.h here).
#ifndef STUB_WIFI_H
#define STUB_WIFI_H
#include "Arduino.h"

typedef enum { WIFI_OFF = 0, WIFI_STA = 1, WIFI_AP = 2, WIFI_AP_STA = 3 } wifi_mode_t;
typedef enum {
  WL_NO_SHIELD = 255,
  WL_IDLE_STATUS = 0,
  WL_NO_SSID_AVAIL = 1,
  WL_SCAN_COMPLETED = 2,
  WL_CONNECTED = 3,
  WL_CONNECT_FAILED = 4,
  WL_CONNECTION_LOST = 5,
  WL_DISCONNECTED = 6
} wl_status_t;

class WiFiClass {
 public:
  bool mode(wifi_mode_t m);
  bool softAP(const char* ssid, const char* passphrase = NULL);
  bool softAPConfig(IPAddress local_ip, IPAddress gateway, IPAddress subnet);
  IPAddress softAPIP();
  wl_status_t begin(const char* ssid, const char* passphrase = NULL);
  wl_status_t status();
  IPAddress localIP();
  bool reconnect();
  bool disconnect(bool wifioff = false);
  bool setAutoReconnect(bool autoReconnect);
};
extern WiFiClass WiFi;
#endif
