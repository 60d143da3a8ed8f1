// FunctionalInterrupt.h - attachInterrupt with a std::function (arduino-esp32):
// the function is kept per pin and called from the pin's ISR (esp32_extras.cpp)
#pragma once
#include <functional>

#include "Arduino.h"

void attachInterrupt(uint8_t pin, std::function<void(void)> intRoutine, int mode);
