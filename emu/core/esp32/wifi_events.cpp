// wifi_events.cpp - WiFi.onEvent: arduino-esp32 calls the handlers from its
// event task; here too, a FreeRTOS task of the board (tasks.cpp, priority
// above loopTask's as ESP-IDF's event task) that wakes when the interface
// state differs from the one last reported, and reports the difference as
// the chip's event sequence: STA_START, STA_CONNECTED then STA_GOT_IP, or
// STA_DISCONNECTED; AP_START, AP_STACONNECTED then AP_STAIPASSIGNED, or
// AP_STADISCONNECTED; STA_STOP / AP_STOP. The link itself is the rig's
// (wifi_set_link, --wifi, the stimulus).
#include "rtod_core.h"

#if defined(RTOD_BOARD_HUZZAH32)

#include <algorithm>
#include <cstring>
#include <vector>

#include "WiFi.h"
#include "freertos/task.h"

namespace rtod {
bool sta_connected();
bool ap_up();

namespace {
struct Handler {
  wifi_event_id_t id;
  arduino_event_id_t filter;
  WiFiEventCb cb = nullptr;
  WiFiEventFuncCb fcb;
  WiFiEventSysCb scb = nullptr;
};
std::vector<Handler> handlers;
wifi_event_id_t next_id = 1;
bool task_made = false;

struct IfState {
  bool sta_on = false, sta_conn = false, ap_on = false, ap_sta = false;
  bool operator!=(const IfState& o) const {
    return sta_on != o.sta_on || sta_conn != o.sta_conn || ap_on != o.ap_on || ap_sta != o.ap_sta;
  }
};
IfState reported;

IfState now_state() {
  IfState s;
  s.sta_on = (g.wifi.mode & WIFI_MODE_STA) != 0;
  s.sta_conn = sta_connected();
  s.ap_on = ap_up();
  s.ap_sta = s.ap_on && g.wifi.link;
  return s;
}

void fire(arduino_event_id_t id, const arduino_event_info_t& info) {
  arduino_event_t sys;
  sys.event_id = id;
  sys.event_info = info;
  std::vector<Handler> hs = handlers;   // a handler may register or remove others
  for (const Handler& h : hs) {
    if (h.filter != ARDUINO_EVENT_MAX && h.filter != id) continue;
    if (h.cb) h.cb(id);
    else if (h.fcb) h.fcb(id, info);
    else if (h.scb) h.scb(&sys);
  }
}

void report() {
  IfState s = now_state();
  arduino_event_info_t info;
  memset(&info, 0, sizeof(info));
  if (s.sta_on && !reported.sta_on) fire(ARDUINO_EVENT_WIFI_STA_START, info);
  if (s.sta_conn && !reported.sta_conn) {
    size_t n = std::min<size_t>(g.wifi.sta_ssid.size(), 32);
    memcpy(info.wifi_sta_connected.ssid, g.wifi.sta_ssid.data(), n);
    info.wifi_sta_connected.ssid_len = (uint8_t)n;
    fire(ARDUINO_EVENT_WIFI_STA_CONNECTED, info);
    memset(&info, 0, sizeof(info));
    info.got_ip.ip_info.ip.addr = g.wifi.sta_ip;
    info.got_ip.ip_changed = true;
    fire(ARDUINO_EVENT_WIFI_STA_GOT_IP, info);
  } else if (!s.sta_conn && reported.sta_conn) {
    info.wifi_sta_disconnected.reason = s.sta_on ? WIFI_REASON_BEACON_TIMEOUT : WIFI_REASON_ASSOC_LEAVE;
    fire(ARDUINO_EVENT_WIFI_STA_DISCONNECTED, info);
  }
  memset(&info, 0, sizeof(info));
  if (!s.sta_on && reported.sta_on) fire(ARDUINO_EVENT_WIFI_STA_STOP, info);
  if (s.ap_on && !reported.ap_on) fire(ARDUINO_EVENT_WIFI_AP_START, info);
  if (s.ap_sta && !reported.ap_sta) {
    fire(ARDUINO_EVENT_WIFI_AP_STACONNECTED, info);
    fire(ARDUINO_EVENT_WIFI_AP_STAIPASSIGNED, info);
  } else if (!s.ap_sta && reported.ap_sta) {
    fire(ARDUINO_EVENT_WIFI_AP_STADISCONNECTED, info);
  }
  if (!s.ap_on && reported.ap_on) fire(ARDUINO_EVENT_WIFI_AP_STOP, info);
  reported = s;
}

void event_task(void*) {
  for (;;) {
    wait_until(kNever, [] { return now_state() != reported; });
    mutate();
    report();
  }
}

wifi_event_id_t add(Handler h) {
  mutate();
  h.id = next_id++;
  handlers.push_back(h);
  if (!task_made) {
    task_made = true;
    reported = IfState();
    xTaskCreatePinnedToCore(event_task, "arduino_events", 4096, nullptr, 19, nullptr, 1);
  }
  return h.id;
}
}  // namespace
}  // namespace rtod

using namespace rtod;

wifi_event_id_t WiFiClass::onEvent(WiFiEventCb cb, arduino_event_id_t event) {
  if (!cb) return 0;
  Handler h;
  h.filter = event;
  h.cb = cb;
  return add(h);
}
wifi_event_id_t WiFiClass::onEvent(WiFiEventFuncCb cb, arduino_event_id_t event) {
  if (!cb) return 0;
  Handler h;
  h.filter = event;
  h.fcb = cb;
  return add(h);
}
wifi_event_id_t WiFiClass::onEvent(WiFiEventSysCb cb, arduino_event_id_t event) {
  if (!cb) return 0;
  Handler h;
  h.filter = event;
  h.scb = cb;
  return add(h);
}
void WiFiClass::removeEvent(WiFiEventCb cb, arduino_event_id_t event) {
  mutate();
  handlers.erase(std::remove_if(handlers.begin(), handlers.end(),
                                [&](const Handler& h) { return h.cb == cb && h.filter == event; }),
                 handlers.end());
}
void WiFiClass::removeEvent(WiFiEventSysCb cb, arduino_event_id_t event) {
  mutate();
  handlers.erase(std::remove_if(handlers.begin(), handlers.end(),
                                [&](const Handler& h) { return h.scb == cb && h.filter == event; }),
                 handlers.end());
}
void WiFiClass::removeEvent(wifi_event_id_t id) {
  mutate();
  handlers.erase(std::remove_if(handlers.begin(), handlers.end(), [&](const Handler& h) { return h.id == id; }),
                 handlers.end());
}

#endif
