#include "Blinkies.h"
#include "impl/depth.h"
const char* blinkies_arch() { return "avr"; }
uint8_t blinkies_depth() { return impl_depth(); }
