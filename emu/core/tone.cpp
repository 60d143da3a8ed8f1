// tone.cpp - tone()/noTone(): a square wave on a pin, recorded as what it is
// (pin events of kind K_TONE = 3: the frequency in Hz at its start, 0 at its
// end), not as thousands of level toggles.
//
// As the AVR core (Tone.cpp on the ATmega328P): one tone at a time (timer2);
// tone() on another pin while one plays does nothing; tone() sets the pin
// OUTPUT (its pinMode is the call's cost); a duration ends the tone by
// itself (a board timer at the instant) and leaves the pin LOW; noTone()
// stops it and writes the pin LOW (its digitalWrite is the cost).
#include "Arduino.h"
#include "library_state.h"
#include "rtod_core.h"

using namespace rtod;

static void stop_tone(int pin) {
  lib.tone.pin = -1;
  lib.tone.gen++;
  log_pin(pin, K_TONE, 0);
  Pin& p = g.pins[pin];
  if (p.out) {
    p.out = 0;
    log_pin(pin, K_LEVEL, 0);
  }
}

static void tone_end(int pin, int gen) {
  if (lib.tone.pin == pin && (int)lib.tone.gen == gen) stop_tone(pin);   // mutate() done: an event
}

void tone(uint8_t pin, unsigned int frequency, unsigned long duration) {
  if (pin >= kNumPins || (lib.tone.pin >= 0 && lib.tone.pin != pin)) {
    charge(C_pin_mode);
    return;
  }
  pinMode(pin, OUTPUT);
  mutate();
  lib.tone.pin = pin;
  lib.tone.gen++;
  log_pin(pin, K_TONE, (int)frequency);
  if (duration > 0) schedule_call(g.now + (uint64_t)duration * 1'000'000ull, tone_end, pin, (int)lib.tone.gen);
}

void noTone(uint8_t pin) {
  if (pin < kNumPins && lib.tone.pin == pin) {
    mutate();
    stop_tone(pin);
  }
  digitalWrite(pin, LOW);
}
