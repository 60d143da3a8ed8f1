// Blinkies' own example: which build of the library the board got.
#include <Blinkies.h>
void setup() {
  Serial.begin(9600);
  Serial.println(blinkies_arch());
}
void loop() { delay(1000); }
