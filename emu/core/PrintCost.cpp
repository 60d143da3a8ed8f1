// PrintCost.cpp - the formatting cost of the rig's Print front (PrintCost.h).
#include "PrintCost.h"

#include <stdio.h>

#include <string>

#include "rtod_core.h"

void rtod_charge_print() { rtod::charge(rtod::C_print); }

#if defined(RTOD_BOARD_HUZZAH32)
size_t rtod_vprintf(Print& p, const char* format, va_list ap) {
  char loc[64];   // arduino-esp32 formats into a 64-byte buffer first
  va_list copy;
  va_copy(copy, ap);
  int len = vsnprintf(loc, sizeof(loc), format, copy);
  va_end(copy);
  if (len < 0) return 0;
  if ((size_t)len < sizeof(loc)) return p.write((const uint8_t*)loc, (size_t)len);
  std::string big((size_t)len + 1, '\0');
  vsnprintf(&big[0], big.size(), format, ap);
  return p.write((const uint8_t*)big.data(), (size_t)len);
}
#endif
