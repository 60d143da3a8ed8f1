// esp32_extras.h - more of arduino-esp32's API on the HUZZAH32 (2.x and 3.x
// signatures; esp32_extras.cpp, esp32_api.cpp, restart.cpp): the ADC's
// resolution and millivolts, LEDC fades, the loop task's stack size, the
// UARTs' internal loopback, the console (printf/ets_printf go to UART0, as
// the ESP32's stdout), deep sleep with RTC memory, SNTP's local time.
// Included by esp32_api.h.
#pragma once
#include <stddef.h>
#include <stdint.h>
#include <time.h>

#include <string>   // arduino-esp32's Arduino.h brings std::string and std::to_string

#include "esp_timer.h"

// ---- ADC (12 bits by default, as the ESP32's)
void analogReadResolution(uint8_t bits);
uint32_t analogReadMilliVolts(uint8_t pin);
bool adcAttachPin(uint8_t pin);
int rtod_esp32_adc_value(uint8_t pin, int raw12);   // core.cpp analogRead: the raw value at the resolution

// ---- LEDC hardware fades: the start duty now, the target at the end of the
// fade (the steps between are not events), the ISR at the end
bool ledcFade(uint8_t pin, uint32_t start_duty, uint32_t target_duty, int max_fade_time_ms);
bool ledcFadeWithInterrupt(uint8_t pin, uint32_t start_duty, uint32_t target_duty, int max_fade_time_ms,
                           void (*userFunc)(void));
bool ledcFadeWithInterruptArg(uint8_t pin, uint32_t start_duty, uint32_t target_duty, int max_fade_time_ms,
                              void (*userFunc)(void*), void* arg);
int8_t analogGetChannel(uint8_t pin);   // the LEDC channel analogWrite gave the pin, -1 none

// ---- loopTask's stack (arduino-esp32's default 8 KiB; the rig's fiber has 512 KiB)
size_t getArduinoLoopTaskStackSize(void);
#define SET_LOOP_TASK_STACK_SIZE(sz) \
  size_t getArduinoLoopTaskStackSize() { return sz; }
#define BOOT_PIN 0   // the Feather's BOOT button (GPIO0)

// ---- UARTs
#define Serial0 Serial   // UART0 (no USB CDC on the ESP32)
void uart_internal_loopback(uint8_t uartNum, int8_t rxPin);   // TX into the port's own RX

// ---- the console
extern "C" int ets_printf(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

// ---- deep sleep: the board sleeps (no ISR, outputs float) until the timer
// wakes it, then reboots (ESP.restart's path) keeping RTC_DATA_ATTR variables
typedef enum {
  ESP_SLEEP_WAKEUP_UNDEFINED = 0,
  ESP_SLEEP_WAKEUP_ALL,
  ESP_SLEEP_WAKEUP_EXT0,
  ESP_SLEEP_WAKEUP_EXT1,
  ESP_SLEEP_WAKEUP_TIMER,
  ESP_SLEEP_WAKEUP_TOUCHPAD,
  ESP_SLEEP_WAKEUP_ULP,
  ESP_SLEEP_WAKEUP_GPIO,
  ESP_SLEEP_WAKEUP_UART,
} esp_sleep_source_t;
typedef esp_sleep_source_t esp_sleep_wakeup_cause_t;
typedef enum {
  ESP_PD_DOMAIN_RTC_PERIPH,
  ESP_PD_DOMAIN_RTC_SLOW_MEM,
  ESP_PD_DOMAIN_RTC_FAST_MEM,
  ESP_PD_DOMAIN_XTAL,
  ESP_PD_DOMAIN_RC_FAST,
  ESP_PD_DOMAIN_VDDSDIO,
  ESP_PD_DOMAIN_MAX
} esp_sleep_pd_domain_t;
typedef enum { ESP_PD_OPTION_OFF, ESP_PD_OPTION_ON, ESP_PD_OPTION_AUTO } esp_sleep_pd_option_t;
esp_err_t esp_sleep_enable_timer_wakeup(uint64_t time_in_us);
esp_err_t esp_sleep_pd_config(esp_sleep_pd_domain_t domain, esp_sleep_pd_option_t option);
[[noreturn]] void esp_deep_sleep_start(void);
[[noreturn]] void esp_deep_sleep(uint64_t time_in_us);
esp_sleep_wakeup_cause_t esp_sleep_get_wakeup_cause(void);
#define RTC_DATA_ATTR __attribute__((section("rtod_rtc_data")))
#define RTC_NOINIT_ATTR __attribute__((section("rtod_rtc_data")))
// the ROM's reset reasons (esp32/rom/rtc.h)
typedef enum {
  NO_MEAN = 0,
  POWERON_RESET = 1,
  SW_RESET = 3,
  OWDT_RESET = 4,
  DEEPSLEEP_RESET = 5,
  SDIO_RESET = 6,
  TG0WDT_SYS_RESET = 7,
  TG1WDT_SYS_RESET = 8,
  RTCWDT_SYS_RESET = 9,
  INTRUSION_RESET = 10,
  TGWDT_CPU_RESET = 11,
  SW_CPU_RESET = 12,
  RTCWDT_CPU_RESET = 13,
  EXT_CPU_RESET = 14,
  RTCWDT_BROWN_OUT_RESET = 15,
  RTCWDT_RTC_RESET = 16
} RESET_REASON;
RESET_REASON rtc_get_reset_reason(int cpu_no);

// ---- SNTP and local time: the rig's network has no NTP server, so the
// clock stays at the epoch and getLocalTime waits `ms` (virtual) and fails
void configTime(long gmtOffset_sec, int daylightOffset_sec, const char* server1, const char* server2 = nullptr,
                const char* server3 = nullptr);
void configTzTime(const char* tz, const char* server1, const char* server2 = nullptr, const char* server3 = nullptr);
bool getLocalTime(struct tm* info, uint32_t ms = 5000);

// ---- ESP_LOG's Arduino macros at arduino-esp32's default Core Debug Level
// (None): they compile, their arguments are not evaluated, nothing prints
#define log_e(format, ...) do { } while (0)
#define log_w(format, ...) do { } while (0)
#define log_i(format, ...) do { } while (0)
#define log_d(format, ...) do { } while (0)
#define log_v(format, ...) do { } while (0)
#define log_n(format, ...) do { } while (0)
