// Arduino calls from a global object's constructor, as libraries make them
// (LiquidCrystal, Stepper, OneWire set their pins up there): on the AVR the
// C++ constructors run before init(), so millis() reads 0 and pinMode sets
// the direction; the sketch then sees both in setup().
#include <stdint.h>

struct Blinker {
  uint8_t pin;
  uint32_t born_ms;
  explicit Blinker(uint8_t p) : pin(p), born_ms(millis()) { pinMode(pin, OUTPUT); digitalWrite(pin, HIGH); }
};

Blinker led(13);
uint32_t boot_ms = millis();   // a dynamic initialiser

void setup() {
  Serial.begin(115200);
  Serial.print("born_ms=");
  Serial.println(led.born_ms);
  Serial.print("boot_ms=");
  Serial.println(boot_ms);
  Serial.print("pin13=");
  Serial.println(digitalRead(13));
}

void loop() {
  delay(100);
}
