#include "wrap10.h"
uint16_t wrap10(uint16_t v) { return v % 10; }
