// A library in the 1.5 layout (library.properties, src/ compiled recursively).
#pragma once
#include <stdint.h>
const char* blinkies_arch();
uint8_t blinkies_depth();
