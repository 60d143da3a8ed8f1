#include "Blinkies.h"
const char* blinkies_arch() { return "esp32"; }
uint8_t blinkies_depth() { return 1; }
