// ESP.restart, Preferences kept across reboots, RAM and String globals back
// to their initial values, WiFi events after each boot
// (emu/tests/test_core_esp32_tasks.py)
#include <Preferences.h>
#include <WiFi.h>
Preferences prefs;
String greeting = "hello";
int counter_in_ram = 0;
void ev(WiFiEvent_t e, WiFiEventInfo_t info) {
  Serial.printf("event %d at %lu\n", (int)e, millis());
  if (e == ARDUINO_EVENT_WIFI_STA_GOT_IP) Serial.println(IPAddress(info.got_ip.ip_info.ip.addr));
}
void setup() {
  Serial.begin(115200);
  prefs.begin("app", false);
  uint32_t boots = prefs.getUInt("boots", 0) + 1;
  prefs.putUInt("boots", boots);
  prefs.end();
  counter_in_ram++;
  greeting += "!";
  Serial.printf("boot %u ram %d %s reason %d at %lu\n", boots, counter_in_ram, greeting.c_str(), (int)esp_reset_reason(), millis());
  WiFi.onEvent(ev);
  WiFi.begin("rig", "pw");
}
void loop() {
  delay(1000);
  if (millis() > 1500 * 1) { Serial.println("restarting"); ESP.restart(); }
}
