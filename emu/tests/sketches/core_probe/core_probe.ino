// core_probe.ino - a small real sketch that exercises the rig's Arduino core
// (emu/tests/test_core_*.py). Built twice: rtod_emu._core_probe (ROMEO) and
// rtod_emu._core_probe32 (HUZZAH32). The test picks a behaviour by driving
// analogRead(A0) before the first run_until (a "mode switch").
//
// Pins: 13 = LED / progress marker, 12 = ISR marker (toggled in the ISR),
// 2 = interrupt input, 9 = pulseIn input, 4 = digitalRead input.
#include <Arduino.h>
#if defined(ARDUINO_ARCH_ESP32)
#include <WiFi.h>
#include <WiFiUdp.h>
#endif

enum Mode {
  M_BLINK = 0,
  M_ECHO = 1,
  M_IRQ_RISING = 2,
  M_IRQ_FALLING = 3,
  M_IRQ_CHANGE = 4,
  M_IRQ_IN_DELAY = 5,
  M_PULSEIN = 6,
  M_NOINT = 7,
  M_BUSY_MILLIS = 8,
  M_POLL_MILLIS = 9,
  M_UART_TX = 10,
  M_RX_OVERFLOW = 11,
  M_ISR_CRASH = 12,
  M_UDP_AP = 13,
  M_WIFI_STA = 14,
  M_SERIAL2 = 15,
  M_PRINT = 16,
  M_MIRROR = 17,
  M_TIMESTAMPS = 18,
  // idle-pass fast-forward (emu/tests/test_core_fast_forward.py)
  M_FF_POLL = 19,     // toggles LED every 37 ms by polling millis(): idle passes between
  M_FF_RAND = 20,     // calls rand() every pass: libc state changes, never idle
  M_FF_HEAP = 21,     // malloc/free every pass: heap state changes, never idle
  M_FF_COUNT = 22,    // counts passes in a static; LED high at the 5000th
  M_FF_RAND_ONCE = 23, // idle polling, one rand() at 50 ms
  M_RAND_PRINT = 24    // prints rand() x3, random(), then srand(7) and rand()
};

static const uint8_t PIN_LED = 13;
static const uint8_t PIN_MARK = 12;
static const uint8_t PIN_IRQ = 2;
static const uint8_t PIN_PULSE = 9;
static const uint8_t PIN_IN = 4;

void setup();
void loop();
static void onEdge();
static void onEdgeCrash();
static void answerQueries();

static int mode = 0;
static volatile uint32_t edgeCount = 0;
static volatile uint8_t markLevel = 0;
static uint8_t ledLevel = 0;
static int lastIn = -1;
static uint32_t ffLast = 0;
static volatile uint32_t ffPasses = 0;
static int ffSeen = 0;

#if defined(ARDUINO_ARCH_ESP32)
static WiFiUDP udp;
static uint32_t lastTick = 0;
static int lastStatus = -1;
#endif

static void onEdge() {
  edgeCount++;
  markLevel = !markLevel;
  digitalWrite(PIN_MARK, markLevel);
}

static void onEdgeCrash() { delay(1); }

static void answerQueries() {
  while (Serial.available() > 0) {
    int c = Serial.read();
    if (c == '?') {
      Serial.print("n=");
      Serial.println((unsigned long)edgeCount);
    }
  }
}

static void toggleLed() {
  ledLevel = !ledLevel;
  digitalWrite(PIN_LED, ledLevel);
}

void setup() {
  mode = analogRead(A0);
  pinMode(PIN_LED, OUTPUT);
  switch (mode) {
    case M_ECHO:
      Serial.begin(115200);
      break;
    case M_IRQ_RISING:
    case M_IRQ_FALLING:
    case M_IRQ_CHANGE:
      Serial.begin(115200);
      pinMode(PIN_MARK, OUTPUT);
      pinMode(PIN_IRQ, INPUT);
      attachInterrupt(digitalPinToInterrupt(PIN_IRQ), onEdge,
                      mode == M_IRQ_RISING ? RISING : (mode == M_IRQ_FALLING ? FALLING : CHANGE));
      break;
    case M_IRQ_IN_DELAY:
    case M_NOINT:
      pinMode(PIN_MARK, OUTPUT);
      attachInterrupt(digitalPinToInterrupt(PIN_IRQ), onEdge, RISING);
      break;
    case M_PULSEIN:
      Serial.begin(115200);
      pinMode(PIN_MARK, OUTPUT);
      pinMode(PIN_PULSE, INPUT);
      attachInterrupt(digitalPinToInterrupt(PIN_IRQ), onEdge, CHANGE);
      break;
    case M_UART_TX: {
      Serial.write('x');   // before begin(): dropped
      Serial.begin(9600);
      uint8_t buf[100];
      for (uint8_t i = 0; i < 100; i++) buf[i] = i;
      Serial.write(buf, sizeof(buf));   // blocks while the TX buffer is full
      digitalWrite(PIN_LED, HIGH);
      Serial.flush();                   // blocks until the last stop bit
      digitalWrite(PIN_LED, LOW);
      break;
    }
    case M_RX_OVERFLOW: {
      Serial.begin(38400);
      delay(1000);
      int n = 0;
      while (Serial.available() > 0) {
        Serial.read();
        n++;
      }
      Serial.println(n);
      break;
    }
    case M_ISR_CRASH:
      attachInterrupt(digitalPinToInterrupt(PIN_IRQ), onEdgeCrash, RISING);
      break;
    case M_PRINT:
      Serial.begin(115200);
      Serial.print(-1, HEX);
      Serial.print(' ');
      Serial.print(12345);
      Serial.print(' ');
      Serial.print((long)-42);
      Serial.print(' ');
      Serial.print(5u, BIN);
      Serial.print(' ');
      Serial.print((uint32_t)4000000000UL);
      Serial.print(' ');
      Serial.print('c');
      Serial.print(' ');
      Serial.print(F("flash"));
      Serial.print(' ');
      Serial.print(0xBEEF, HEX);
      Serial.print(' ');
      Serial.print(1.5);
      Serial.print(' ');
      Serial.println(max(3, 7) + min(2, 9) + constrain(20, 0, 10));
#if defined(ARDUINO_ARCH_ESP32)
      Serial.printf("p%d-%s", 7, "x");
      Serial.println();
      Serial.println(IPAddress(192, 168, 4, 1));
#endif
      break;
    case M_MIRROR:
      pinMode(PIN_IN, INPUT);
      break;
    case M_RAND_PRINT:
      Serial.begin(115200);
      for (uint8_t i = 0; i < 3; i++) {
        Serial.print((long)rand());
        Serial.print(' ');
      }
      Serial.print((long)random());
      Serial.print(' ');
      srand(7);
      Serial.println((long)rand());
      break;
    case M_TIMESTAMPS:
      Serial.begin(115200);
      while (!Serial) {
      }
      break;
#if defined(ARDUINO_ARCH_ESP32)
    case M_UDP_AP:
      Serial.begin(115200);
      WiFi.mode(WIFI_AP);
      WiFi.softAP("robot_control", "12345678");
      udp.begin(8888);
      break;
    case M_WIFI_STA:
      Serial.begin(115200);
      WiFi.mode(WIFI_STA);
      WiFi.begin("lab", "password1");
      break;
    case M_SERIAL2:
      Serial.begin(115200);
      Serial2.begin(38400, SERIAL_8N1, 16, 17);
      break;
#endif
    default:
      break;
  }
}

void loop() {
  switch (mode) {
    case M_BLINK:
      digitalWrite(PIN_LED, HIGH);
      delay(100);
      digitalWrite(PIN_LED, LOW);
      delay(100);
      return;   // returning from loop(): it is simply called again
    case M_ECHO:
      while (Serial.available() > 0) Serial.write((uint8_t)Serial.read());
      break;
    case M_IRQ_RISING:
    case M_IRQ_FALLING:
    case M_IRQ_CHANGE:
      answerQueries();
      break;
    case M_IRQ_IN_DELAY:
      delay(1000);
      toggleLed();
      break;
    case M_PULSEIN: {
      unsigned long w = pulseIn(PIN_PULSE, HIGH, 20000UL);
      toggleLed();   // marks the instant pulseIn returned
      Serial.println(w);
      break;
    }
    case M_NOINT:
      noInterrupts();
      digitalWrite(PIN_LED, HIGH);
      delayMicroseconds(1000);
      digitalWrite(PIN_LED, LOW);
      interrupts();
      delay(10);
      break;
    case M_BUSY_MILLIS: {
      unsigned long t0 = millis();
      while (millis() - t0 < 100) {
      }
      toggleLed();
      break;
    }
    case M_POLL_MILLIS:
      (void)millis();
      break;
    case M_MIRROR: {
      int v = digitalRead(PIN_IN);
      if (v != lastIn) {
        lastIn = v;
        digitalWrite(PIN_LED, v);
      }
      break;
    }
    case M_FF_POLL:
      if (millis() - ffLast >= 37) {
        ffLast = millis();
        toggleLed();
      }
      break;
    case M_FF_RAND:
      if ((rand() & 0xFF) == 0) toggleLed();
      break;
    case M_FF_HEAP: {
      volatile uint8_t* m = (volatile uint8_t*)malloc(8);
      if (m != nullptr) {
        m[0] = 1;
        free((void*)m);
      }
      break;
    }
    case M_FF_COUNT:
      ffPasses = ffPasses + 1;
      if (ffPasses == 5000) digitalWrite(PIN_LED, HIGH);
      break;
    case M_FF_RAND_ONCE:
      if (ffSeen == 0 && millis() >= 50) {
        ffSeen = rand() | 1;
        toggleLed();
      }
      break;
    case M_TIMESTAMPS: {
      // report millis()/micros() when a byte arrives
      if (Serial.available() > 0) {
        Serial.read();
        unsigned long ms = millis();
        unsigned long us = micros();
        Serial.print(ms);
        Serial.print(' ');
        Serial.println(us);
      }
      break;
    }
#if defined(ARDUINO_ARCH_ESP32)
    case M_UDP_AP: {
      int n = udp.parsePacket();
      if (n > 0) {
        uint8_t buf[64];
        int got = udp.read(buf, sizeof(buf));
        udp.beginPacket(udp.remoteIP(), udp.remotePort());
        for (int i = got - 1; i >= 0; i--) udp.write(buf[i]);
        int r = udp.endPacket();
        Serial.print('r');
        Serial.println(r);
      }
      if (millis() - lastTick >= 100) {
        lastTick = millis();
        udp.beginPacket(IPAddress(192, 168, 4, 2), 8889);
        udp.write((const uint8_t*)"tick", 4);
        int r = udp.endPacket();
        Serial.print('t');
        Serial.println(r);
      }
      break;
    }
    case M_WIFI_STA: {
      int s = WiFi.status();
      if (s != lastStatus) {
        lastStatus = s;
        Serial.print('s');
        Serial.print(s);
        Serial.print(' ');
        Serial.println(WiFi.localIP());
      }
      delay(10);
      break;
    }
    case M_SERIAL2:
      while (Serial2.available() > 0) {
        int c = Serial2.read();
        Serial2.write((uint8_t)c);
        Serial.printf("%02X", c);
      }
      break;
#endif
    default:
      delay(1000);
      break;
  }
}
