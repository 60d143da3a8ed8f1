// esp32_api.h - arduino-esp32's LEDC, hardware timer and analogWrite
// resolution API (2.x and 3.x signatures, as its esp32-hal-ledc.h and
// esp32-hal-timer.h declare them), on the board in virtual time
// (esp32_api.cpp). Included by Arduino.h on the HUZZAH32.
#pragma once
#include <stdint.h>

#include "Esp.h"

// ---- LEDC. 2.x: channels (ledcSetup + ledcAttachPin, ledcWrite(channel));
// 3.x: pins (ledcAttach, ledcWrite(pin)). ledcWrite's first argument is a
// pin when that pin was attached with ledcAttach, else a 2.x channel.
uint32_t ledcSetup(uint8_t channel, uint32_t freq, uint8_t resolution_bits);
void ledcAttachPin(uint8_t pin, uint8_t channel);
void ledcDetachPin(uint8_t pin);
bool ledcAttach(uint8_t pin, uint32_t freq, uint8_t resolution);
bool ledcAttachChannel(uint8_t pin, uint32_t freq, uint8_t resolution, uint8_t channel);
bool ledcDetach(uint8_t pin);
bool ledcWrite(uint8_t pin_or_channel, uint32_t duty);
bool ledcWriteChannel(uint8_t channel, uint32_t duty);   // 3.x: every pin of the channel
uint32_t ledcRead(uint8_t pin_or_channel);
uint32_t ledcReadFreq(uint8_t pin_or_channel);
uint32_t ledcWriteTone(uint8_t pin_or_channel, uint32_t freq);
uint32_t ledcChangeFrequency(uint8_t pin_or_channel, uint32_t freq, uint8_t resolution);

// ---- analogWrite's resolution and frequency (2.x: all pins; 3.x: per pin)
void analogWriteResolution(uint8_t bits);
bool analogWriteResolution(uint8_t pin, uint8_t bits);
void analogWriteFrequency(uint32_t freq);
bool analogWriteFrequency(uint8_t pin, uint32_t freq);
int rtod_esp32_pwm_duty(uint8_t pin, int value);   // core.cpp analogWrite: value -> duty 0..255

// ---- hardware timers (64-bit up counters; alarms call the ISR)
typedef struct rtod_hw_timer hw_timer_t;
hw_timer_t* timerBegin(uint32_t frequency);                          // 3.x
hw_timer_t* timerBegin(uint8_t num, uint16_t divider, bool countUp);  // 2.x (80 MHz / divider)
void timerEnd(hw_timer_t* timer);
void timerStart(hw_timer_t* timer);
void timerStop(hw_timer_t* timer);
void timerRestart(hw_timer_t* timer);
void timerWrite(hw_timer_t* timer, uint64_t val);
uint64_t timerRead(hw_timer_t* timer);
uint64_t timerReadMicros(hw_timer_t* timer);
uint64_t timerReadMilis(hw_timer_t* timer);
double timerReadSeconds(hw_timer_t* timer);
uint32_t timerGetFrequency(hw_timer_t* timer);
void timerAttachInterrupt(hw_timer_t* timer, void (*userFunc)(void));               // 3.x
void timerAttachInterrupt(hw_timer_t* timer, void (*userFunc)(void), bool edge);    // 2.x
void timerAttachInterruptArg(hw_timer_t* timer, void (*userFunc)(void*), void* arg);
void timerDetachInterrupt(hw_timer_t* timer);
void timerAlarm(hw_timer_t* timer, uint64_t alarm_value, bool autoreload, uint64_t reload_count);   // 3.x
void timerAlarmWrite(hw_timer_t* timer, uint64_t alarm_value, bool autoreload);                     // 2.x
void timerAlarmEnable(hw_timer_t* timer);
void timerAlarmDisable(hw_timer_t* timer);
bool timerAlarmEnabled(hw_timer_t* timer);

#include "esp32_extras.h"
