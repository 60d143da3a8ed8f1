// esp32_extras.cpp - esp32_extras.h's ADC, loopTask stack, UART loopback,
// console, std::function interrupts and SNTP time (deep sleep: restart.cpp;
// LEDC fades: esp32_api.cpp).
#include "rtod_core.h"

#if defined(RTOD_BOARD_HUZZAH32)

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include <functional>

#include "Arduino.h"
#include "FunctionalInterrupt.h"

using namespace rtod;

namespace {
// core state changed only after a mutate() (RTOD_CORE_STATE: not compared by
// the fast-forward): analogReadResolution; attachInterrupt's new/delete
// (the heap's calls mutate) before its table changes
uint8_t adc_bits RTOD_CORE_STATE = 12;
std::function<void(void)>* pin_fn[kNumPins] RTOD_CORE_STATE;

void call_pin_fn(void* p) { (*(std::function<void(void)>*)p)(); }
}  // namespace

// ---- ADC: the rig drives 12-bit values (0..4095); other resolutions scale
// them as arduino-esp32 does
void analogReadResolution(uint8_t bits) {
  if (bits < 1 || bits > 16) return;
  mutate();
  adc_bits = bits;
}
int rtod_esp32_adc_value(uint8_t, int raw12) {
  if (adc_bits == 12) return raw12;
  return adc_bits > 12 ? raw12 << (adc_bits - 12) : raw12 >> (12 - adc_bits);
}
// 11 dB attenuation (arduino-esp32's default): 0..4095 spans about 0..3100 mV
uint32_t analogReadMilliVolts(uint8_t pin) {
  uint16_t raw = pin < kNumPins ? g.pins[pin].analog : 0;
  charge(C_analog_read);
  return (uint32_t)raw * 3100u / 4095u;
}
// ADC1: GPIO32..39, ADC2: 0, 2, 4, 12..15, 25..27
bool adcAttachPin(uint8_t pin) {
  charge(C_attach_interrupt);
  return (pin >= 32 && pin <= 39) || pin == 0 || pin == 2 || pin == 4 || (pin >= 12 && pin <= 15) ||
         (pin >= 25 && pin <= 27);
}

// ---- loopTask's stack: arduino-esp32's default, unless the sketch says
// SET_LOOP_TASK_STACK_SIZE
__attribute__((weak)) size_t getArduinoLoopTaskStackSize(void) { return 8192; }

void uart_internal_loopback(uint8_t uartNum, int8_t) {
  if (uartNum >= kNumUarts) return;
  mutate();
  g.uarts[uartNum].loopback = true;
}

// ---- attachInterrupt(std::function)
void attachInterrupt(uint8_t pin, std::function<void(void)> fn, int mode) {
  if (pin >= kNumPins) {
    attachInterruptArg(pin, call_pin_fn, nullptr, mode);   // the core counts the bad pin
    return;
  }
  auto* keep = new std::function<void(void)>(std::move(fn));
  detachInterrupt(pin);
  delete pin_fn[pin];
  pin_fn[pin] = keep;
  attachInterruptArg(pin, call_pin_fn, keep, mode);
}

// ---- SNTP
void configTime(long, int, const char*, const char*, const char*) { charge(C_wifi_call); }
void configTzTime(const char*, const char*, const char*, const char*) { charge(C_wifi_call); }
// arduino-esp32 polls the clock every 10 ms until the year is past 2016;
// the rig's clock is never set (no NTP server), so it waits `ms` and fails
bool getLocalTime(struct tm* info, uint32_t ms) {
  uint32_t start = millis();
  time_t epoch = (time_t)(g.now / 1000000000ull);   // the RTC since power-on, from 1970
  for (;;) {
    epoch = (time_t)(g.now / 1000000000ull);
    gmtime_r(&epoch, info);
    if (info->tm_year > (2016 - 1900)) return true;
    if (millis() - start >= ms) return false;
    delay(10);
  }
}

#endif
