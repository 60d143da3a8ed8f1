// A library in the sketch's src/ folder and one in its libraries/ folder.
#include "src/Debounce/Debounce.h"
#include <Counter10.h>

Debounce button;

void setup() {
  Serial.begin(115200);
  button.attach(2, INPUT_PULLUP);
  button.interval(20);
  Serial.print("level=");
  Serial.println(button.read());
}

void loop() {
  if (button.update()) {
    Serial.print("change ");
    Serial.print(button.changes());
    Serial.print(" level=");
    Serial.println(button.read());
  }
  static uint32_t last;
  if (millis() - last >= 1000) {
    last = millis();
    Serial.print("tick ");
    Serial.println(counter10_next());
  }
}
