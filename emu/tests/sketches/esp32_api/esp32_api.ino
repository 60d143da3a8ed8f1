// arduino-esp32 calls on the HUZZAH32: LEDC (2.x channels, 3.x pins),
// a hardware timer (3.x), an esp_timer, analogWriteResolution, the WiFi
// extras and vTaskDelay, in virtual time.
#include <WiFi.h>
#include <esp_timer.h>

#if !defined(ESP32) || !defined(ARDUINO_ARCH_ESP32) || !defined(ARDUINO_FEATHER_ESP32)
#error "the HUZZAH32 build defines arduino-esp32's macros"
#endif

volatile uint32_t hw_ticks = 0, et_ticks = 0;
hw_timer_t* timer = nullptr;
esp_timer_handle_t periodic;

void IRAM_ATTR on_timer() { hw_ticks++; }
void on_esp_timer(void*) { et_ticks++; }

void setup() {
  Serial.begin(115200);
  ledcSetup(0, 5000, 8);          // 2.x
  ledcAttachPin(21, 0);
  ledcWrite(0, 128);
  ledcAttach(13, 5000, 12);       // 3.x
  ledcWrite(13, 4095);
  analogWriteResolution(10);
  analogWrite(12, 1023);
  timer = timerBegin(1000000);    // 1 MHz
  timerAttachInterrupt(timer, &on_timer);
  timerAlarm(timer, 1000, true, 0);   // every 1 ms
  esp_timer_create_args_t args = {on_esp_timer, nullptr, ESP_TIMER_TASK, "tick", false};
  esp_timer_create(&args, &periodic);
  esp_timer_start_periodic(periodic, 10000);   // every 10 ms
  WiFi.mode(WIFI_STA);
  String ssid = "rig-ap", pass = "not-a-secret";
  WiFi.begin(ssid, pass);
  Serial.print("mac=");
  Serial.println(WiFi.macAddress());
  Serial.print("auth=");
  Serial.println((int)WIFI_AUTH_WPA2_PSK);
}

void loop() {
  vTaskDelay(pdMS_TO_TICKS(1000));
  Serial.printf("t=%lld hw=%u et=%u rssi=%d\n", (long long)(esp_timer_get_time() / 1000), (unsigned)hw_ticks,
                (unsigned)et_ticks, (int)WiFi.RSSI());
}
