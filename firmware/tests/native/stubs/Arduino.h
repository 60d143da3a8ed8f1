// Declarations-only stub of the Arduino API subset the firmware may use
// (the list agreed with emu/core). firmware/tests/test_sketch_compile.py
// syntax-checks both sketches against it, so a call outside the subset
// fails the test. Not the emulator's core (that is emu/core).
#ifndef STUB_ARDUINO_H
#define STUB_ARDUINO_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define HIGH 0x1
#define LOW 0x0
#define INPUT 0x0
#define OUTPUT 0x1
#define INPUT_PULLUP 0x2
#define CHANGE 1
#define FALLING 2
#define RISING 3

void pinMode(uint8_t pin, uint8_t mode);
void digitalWrite(uint8_t pin, uint8_t val);
int digitalRead(uint8_t pin);
void analogWrite(uint8_t pin, int val);
unsigned long millis(void);
unsigned long micros(void);
void delay(unsigned long ms);
void delayMicroseconds(unsigned int us);
unsigned long pulseIn(uint8_t pin, uint8_t state, unsigned long timeout = 1000000UL);
void attachInterrupt(uint8_t interruptNum, void (*userFunc)(void), int mode);
void detachInterrupt(uint8_t interruptNum);
int digitalPinToInterrupt(uint8_t pin);
void interrupts(void);
void noInterrupts(void);

#ifdef STUB_ESP32
#define SERIAL_8N1 0x800001c
#endif

class HardwareSerial {
 public:
  void begin(unsigned long baud);
#ifdef STUB_ESP32
  void begin(unsigned long baud, uint32_t config, int8_t rxPin, int8_t txPin);
  int printf(const char* fmt, ...);
#endif
  int available(void);
  int read(void);
  int peek(void);
  int availableForWrite(void);
  size_t write(uint8_t b);
  size_t write(const uint8_t* buf, size_t len);
  size_t print(const char* s);
  size_t print(long v);
  size_t print(unsigned long v);
  size_t print(int v);
  size_t print(unsigned int v);
  size_t println(const char* s);
  size_t println(long v);
  size_t println(unsigned long v);
  size_t println(int v);
  size_t println(unsigned int v);
  size_t println(void);
};

extern HardwareSerial Serial;
#ifdef STUB_ESP32
extern HardwareSerial Serial1;
extern HardwareSerial Serial2;
#endif

class IPAddress {
 public:
  IPAddress();
  IPAddress(uint8_t a, uint8_t b, uint8_t c, uint8_t d);
  bool operator==(const IPAddress& o) const;
  uint8_t operator[](int i) const;
  uint8_t& operator[](int i);
  bool fromString(const char* s);
};

void setup(void);
void loop(void);

#endif
