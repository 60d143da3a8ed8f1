// The firmware failures of emu/tests/test_core_guard.py: one second after
// boot the sketch fails in the way pins 2..4 select (driven by the test),
// then prints nothing more. Mode 0 keeps running normally.
#undef NDEBUG   // the native build is a release build: keep assert() in
#include <assert.h>
#include <stdlib.h>

volatile uint32_t sink;
volatile uintptr_t wild = 16;   // an address nothing is mapped at
volatile int zero = 0;

static uint32_t deeper(uint32_t n) {
  volatile uint8_t pad[256];   // no tail call: every level keeps its frame
  pad[0] = (uint8_t)n;
  return deeper(n + 1) + pad[0];
}

void setup() {
  Serial.begin(115200);
  for (uint8_t p = 2; p <= 4; p++) pinMode(p, INPUT);
  Serial.println("up");
}

void loop() {
  if (millis() < 1000) return;
  uint8_t mode = digitalRead(2) | (digitalRead(3) << 1) | (digitalRead(4) << 2);
  switch (mode) {
    case 1: *(volatile uint32_t*)wild = 1; break;   // a wild pointer
    case 2: abort();
    case 3: assert(mode == 0); break;
    case 4: for (;;) sink = sink + 1;                 // spins without an Arduino call
    case 5: sink = deeper(1); break;                  // recursion without end
    case 6: sink = 1000 / zero; break;                // integer division by zero
    default: break;
  }
}
