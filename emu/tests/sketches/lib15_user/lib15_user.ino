// Uses a library given with --library (a folder of libraries).
#include <Blinkies.h>
void setup() {
  Serial.begin(115200);
  Serial.print(blinkies_arch());
  Serial.print(' ');
  Serial.println(blinkies_depth());
}
void loop() { delay(1000); }
