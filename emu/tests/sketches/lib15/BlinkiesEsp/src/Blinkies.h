// The same header for another architecture: never chosen for the ROMEO.
#pragma once
#include <stdint.h>
const char* blinkies_arch();
uint8_t blinkies_depth();
