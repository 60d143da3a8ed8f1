#include "Counter10.h"
static uint16_t n;
uint16_t counter10_next() { n = wrap10(n + 1); return n; }
