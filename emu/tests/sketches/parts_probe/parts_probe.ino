// Reads the parts of emu/tests/robots/parts_probe.toml as firmware does:
// the IR ranger with analogRead(A0), the bumper as a level on D3
// (INPUT_PULLUP, closed = LOW), the left wheel encoder's rising edges on D2
// (INT0). Drives both motors forward at full duty and prints
// "t_ms ir bumper pulses" every 50 ms.
#include <Arduino.h>

#include "config.h"

volatile uint16_t pulses = 0;

static void on_pulse() { pulses++; }

void setup() {
  Serial.begin(115200);
  pinMode(PIN_BUMPER, INPUT_PULLUP);
  pinMode(PIN_ENCODER, INPUT);
  attachInterrupt(digitalPinToInterrupt(PIN_ENCODER), on_pulse, RISING);
  pinMode(PIN_M1_DIR, OUTPUT);
  pinMode(PIN_M2_DIR, OUTPUT);
  digitalWrite(PIN_M1_DIR, HIGH);
  digitalWrite(PIN_M2_DIR, HIGH);
  analogWrite(PIN_M1_PWM, 255);
  analogWrite(PIN_M2_PWM, 255);
}

void loop() {
  noInterrupts();
  uint16_t n = pulses;
  interrupts();
  Serial.print(millis());
  Serial.print(' ');
  Serial.print(analogRead(A0));
  Serial.print(' ');
  Serial.print(digitalRead(PIN_BUMPER));
  Serial.print(' ');
  Serial.println(n);
  delay(50);
}
