// Esp.h - arduino-esp32's ESP object (EspClass) and esp_restart: a reboot
// of the board in the emulator (esp32/restart.cpp), chip facts of the
// HUZZAH32's ESP32-D0WDQ6 (rev 1, two cores, 240 MHz, 4 MB flash).
#pragma once
#include <stdint.h>

class String;

typedef enum {
  ESP_RST_UNKNOWN = 0,
  ESP_RST_POWERON,
  ESP_RST_EXT,
  ESP_RST_SW,
  ESP_RST_PANIC,
  ESP_RST_INT_WDT,
  ESP_RST_TASK_WDT,
  ESP_RST_WDT,
  ESP_RST_DEEPSLEEP,
  ESP_RST_BROWNOUT,
  ESP_RST_SDIO,
} esp_reset_reason_t;

[[noreturn]] void esp_restart(void);
esp_reset_reason_t esp_reset_reason(void);

class EspClass {
 public:
  [[noreturn]] void restart();
  const char* getChipModel() { return "ESP32-D0WDQ6"; }
  uint8_t getChipRevision() { return 1; }
  uint8_t getChipCores() { return 2; }
  uint32_t getCpuFreqMHz() { return 240; }
  const char* getSdkVersion() { return "v4.4.7 (rtod native core)"; }
  uint32_t getFlashChipSize() { return 4u * 1024 * 1024; }
  uint32_t getFlashChipSpeed() { return 40000000u; }
  uint64_t getEfuseMac();
  uint32_t getCycleCount();
  uint32_t getBootCount();   // the rig's: boots of this board (1 at power-on)
};

extern EspClass ESP;
