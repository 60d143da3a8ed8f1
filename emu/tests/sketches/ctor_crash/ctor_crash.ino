// A global constructor that dereferences a null pointer: on the rig this is
// the board's firmware_error at power-on, the process goes on.
#include <stdint.h>

struct Broken {
  volatile uint8_t* where;
  Broken() : where(nullptr) { *where = 1; }
};

Broken broken;

void setup() { Serial.begin(115200); Serial.println("unreachable"); }
void loop() {}
