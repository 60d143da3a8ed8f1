// Arduino.h - the rig's native Arduino core (spiking-rtod-rig, emu/core).
//
// Models either the Romeo BLE (ATmega328P, define RTOD_BOARD_ROMEO) or the
// Adafruit HUZZAH32 (ESP32, define RTOD_BOARD_HUZZAH32) for firmware compiled
// natively and run in virtual time. See emu/core/README.md.
#ifndef Arduino_h
#define Arduino_h

#include <inttypes.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if !defined(RTOD_BOARD_ROMEO) && !defined(RTOD_BOARD_HUZZAH32)
#error "rtod core: define RTOD_BOARD_ROMEO or RTOD_BOARD_HUZZAH32"
#endif

#include "avr_libc.h"
#include "binary.h"     // B00000000..B11111111: the AVR core's own header
#include "pgmspace.h"

#define HIGH 0x1
#define LOW 0x0

#define PI 3.1415926535897932384626433832795
#define HALF_PI 1.5707963267948966192313216916398
#define TWO_PI 6.283185307179586476925286766559
#define DEG_TO_RAD 0.017453292519943295769236907684886
#define RAD_TO_DEG 57.295779513082320876798154814105
#define EULER 2.718281828459045235360287471352

#define LSBFIRST 0
#define MSBFIRST 1

#define NOT_A_PIN -1
#define NOT_A_PORT -1
#define NOT_AN_INTERRUPT -1
#define NOT_ON_TIMER 0

#if defined(RTOD_BOARD_ROMEO)
// ------------------------------------------------------------ ATmega328P
#ifndef F_CPU
#define F_CPU 16000000L
#endif
#define INPUT 0x0
#define OUTPUT 0x1
#define INPUT_PULLUP 0x2
// interrupt modes (AVR values; LOW = level interrupt, not modelled)
#define CHANGE 1
#define FALLING 2
#define RISING 3

#define NUM_DIGITAL_PINS 20
#define NUM_ANALOG_INPUTS 6
#define LED_BUILTIN 13
#define PIN_A0 (14)
#define PIN_A1 (15)
#define PIN_A2 (16)
#define PIN_A3 (17)
#define PIN_A4 (18)
#define PIN_A5 (19)
static const uint8_t A0 = PIN_A0;
static const uint8_t A1 = PIN_A1;
static const uint8_t A2 = PIN_A2;
static const uint8_t A3 = PIN_A3;
static const uint8_t A4 = PIN_A4;
static const uint8_t A5 = PIN_A5;
static const uint8_t SS = 10;
static const uint8_t MOSI = 11;
static const uint8_t MISO = 12;
static const uint8_t SCK = 13;
static const uint8_t SDA = 18;
static const uint8_t SCL = 19;
#define digitalPinToInterrupt(p) ((p) == 2 ? 0 : ((p) == 3 ? 1 : NOT_AN_INTERRUPT))
#define digitalPinHasPWM(p) ((p) == 3 || (p) == 5 || (p) == 6 || (p) == 9 || (p) == 10 || (p) == 11)
#define clockCyclesPerMicrosecond() (F_CPU / 1000000L)

typedef uint16_t word;   // 'unsigned int' (16 bits) on AVR

#else
// ------------------------------------------------------------ ESP32
#define INPUT 0x01
#define OUTPUT 0x03
#define PULLUP 0x04
#define INPUT_PULLUP 0x05
#define PULLDOWN 0x08
#define INPUT_PULLDOWN 0x09
#define OPEN_DRAIN 0x10
#define OUTPUT_OPEN_DRAIN 0x12
#define ANALOG 0xC0
// interrupt modes (ESP32 values; ONLOW/ONHIGH level interrupts not modelled)
#define RISING 0x01
#define FALLING 0x02
#define CHANGE 0x03
#define ONLOW 0x04
#define ONHIGH 0x05

#define NUM_DIGITAL_PINS 40
#define LED_BUILTIN 13
static const uint8_t A0 = 26;
static const uint8_t A1 = 25;
static const uint8_t A2 = 34;
static const uint8_t A3 = 39;
static const uint8_t A4 = 36;
static const uint8_t A5 = 4;
static const uint8_t TX = 17;
static const uint8_t RX = 16;
static const uint8_t SDA = 23;
static const uint8_t SCL = 22;
#define digitalPinToInterrupt(p) (((p) < 40) ? (p) : NOT_AN_INTERRUPT)
#define clockCyclesPerMicrosecond() (240L)

#define IRAM_ATTR
#define DRAM_ATTR
#define RTC_DATA_ATTR
#define ARDUINO_ISR_ATTR

typedef unsigned int word;

// FreeRTOS critical sections (portENTER_CRITICAL): mask interrupts here.
typedef struct { int owner; int count; } portMUX_TYPE;
#define portMUX_INITIALIZER_UNLOCKED {0, 0}
void rtod_enter_critical(portMUX_TYPE* mux);
void rtod_exit_critical(portMUX_TYPE* mux);
#define portENTER_CRITICAL(m) rtod_enter_critical(m)
#define portEXIT_CRITICAL(m) rtod_exit_critical(m)
#define portENTER_CRITICAL_ISR(m) rtod_enter_critical(m)
#define portEXIT_CRITICAL_ISR(m) rtod_exit_critical(m)
#endif

#define clockCyclesToMicroseconds(a) ((a) / clockCyclesPerMicrosecond())
#define microsecondsToClockCycles(a) ((a) * clockCyclesPerMicrosecond())

#define SERIAL 0x0
#define DISPLAY 0x1

#define DEC 10
#define HEX 16
#define OCT 8
#define BIN 2

#define constrain(amt, low, high) ((amt) < (low) ? (low) : ((amt) > (high) ? (high) : (amt)))
#define radians(deg) ((deg) * DEG_TO_RAD)
#define degrees(rad) ((rad) * RAD_TO_DEG)
#define sq(x) ((x) * (x))

#define lowByte(w) ((uint8_t)((w) & 0xff))
#define highByte(w) ((uint8_t)((w) >> 8))
#define bitRead(value, bit) (((value) >> (bit)) & 0x01)
#define bitSet(value, bit) ((value) |= (1UL << (bit)))
#define bitClear(value, bit) ((value) &= ~(1UL << (bit)))
#define bitToggle(value, bit) ((value) ^= (1UL << (bit)))
#define bitWrite(value, bit, bitvalue) ((bitvalue) ? bitSet(value, bit) : bitClear(value, bit))
#define bit(b) (1UL << (b))
#ifndef _BV
#define _BV(b) (1UL << (b))
#endif

typedef bool boolean;
typedef uint8_t byte;

// ------------------------------------------------------------ API
void setup(void);
void loop(void);

void pinMode(uint8_t pin, uint8_t mode);
void digitalWrite(uint8_t pin, uint8_t val);
int digitalRead(uint8_t pin);
void analogWrite(uint8_t pin, int val);
unsigned long millis(void);
unsigned long micros(void);
void yield(void);
void interrupts(void);
void noInterrupts(void);
void attachInterrupt(uint8_t interruptNum, void (*userFunc)(void), int mode);
#if defined(RTOD_BOARD_HUZZAH32)
void attachInterruptArg(uint8_t pin, void (*userFunc)(void*), void* arg, int mode);   // arduino-esp32
#endif
void detachInterrupt(uint8_t interruptNum);

#if defined(RTOD_BOARD_ROMEO)
int analogRead(uint8_t pin);
void delay(unsigned long ms);
void delayMicroseconds(unsigned int us);
#else
uint16_t analogRead(uint8_t pin);
void delay(uint32_t ms);
void delayMicroseconds(uint32_t us);
#endif

#ifdef __cplusplus
unsigned long pulseIn(uint8_t pin, uint8_t state, unsigned long timeout = 1000000UL);
unsigned long pulseInLong(uint8_t pin, uint8_t state, unsigned long timeout = 1000000UL);
#endif

#ifdef __cplusplus
#if defined(RTOD_BOARD_ROMEO)
// As ArduinoCore-API: templates instead of macros, so <algorithm> survives;
// mixed argument types are accepted as the AVR macros accept them.
template <class T, class L>
inline auto min(const T& a, const L& b) -> decltype((b < a) ? b : a) {
  return (b < a) ? b : a;
}
template <class T, class L>
inline auto max(const T& a, const L& b) -> decltype((b < a) ? b : a) {
  return (a < b) ? b : a;
}
#include <cmath>
#include <cstdlib>
using std::abs;
#else
// As arduino-esp32: the STL's min/max/abs (both arguments of one type).
#include <algorithm>
#include <cmath>
using std::abs;
using std::isinf;
using std::isnan;
using std::max;
using std::min;
#define _min(a, b) ((a) < (b) ? (a) : (b))
#define _max(a, b) ((a) > (b) ? (a) : (b))
#endif

// The AVR core's portable layer (its own sources, compiled from the
// installed arduino-core-avr: README "The AVR core's portable sources"):
// String and F(), character classes, WMath's random/map/makeWord.
#include "WCharacter.h"
#include "WString.h"
long random(long howbig);
long random(long howsmall, long howbig);
void randomSeed(unsigned long seed);
long map(long x, long in_min, long in_max, long out_min, long out_max);
unsigned int makeWord(unsigned int w);
unsigned int makeWord(unsigned char h, unsigned char l);
#define word(...) makeWord(__VA_ARGS__)

// tone.cpp: one square wave at a time, recorded as pin events of kind 3
void tone(uint8_t pin, unsigned int frequency, unsigned long duration = 0);
void noTone(uint8_t pin);

#include "HardwareSerial.h"
#if defined(RTOD_BOARD_HUZZAH32)
#include "IPAddress.h"   // arduino-esp32's Arduino.h has it; the AVR one does not
#include "esp32_api.h"   // LEDC, hardware timers, analogWrite resolution (esp32-hal-*.h)
#include "freertos/FreeRTOS.h"
#include "freertos/semphr.h"   // arduino-esp32's Arduino.h brings FreeRTOS in
#endif
#endif  // __cplusplus

#if defined(RTOD_BOARD_ROMEO)
// the MCU as code on the chip sees it: avr-libc's register names (avr/io.h,
// modelled ones act on the board: avr_regs.cpp) and the variant's pin maps
#include <avr/io.h>
#include <avr/interrupt.h>
#include "pins_arduino.h"
#endif

#endif  // Arduino_h
