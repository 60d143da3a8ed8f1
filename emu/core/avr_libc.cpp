// avr_libc.cpp - avr-libc's number conversions (contract in avr_libc.h).
#include "avr_libc.h"

#include <stdint.h>
#include <stdio.h>

// digits of v in radix, most significant first, into s (NUL-terminated)
static char* put_unsigned(unsigned long long v, char* s, int radix, bool minus) {
  if (radix < 2 || radix > 36) {
    *s = '\0';
    return s;
  }
  char tmp[8 * sizeof(v) + 1];
  int n = 0;
  do {
    unsigned d = (unsigned)(v % (unsigned)radix);
    v /= (unsigned)radix;
    tmp[n++] = (char)(d < 10 ? '0' + d : 'a' + d - 10);
  } while (v != 0);
  char* p = s;
  if (minus) *p++ = '-';
  while (n > 0) *p++ = tmp[--n];
  *p = '\0';
  return s;
}

static char* put_signed(long long v, char* s, int radix, int bits) {
  if (v < 0 && radix == 10) return put_unsigned(0ull - (unsigned long long)v, s, radix, true);
  unsigned long long u = (unsigned long long)v;
  if (v < 0 && bits < 64) u &= (1ull << bits) - 1;
  return put_unsigned(u, s, radix, false);
}

extern "C" {

char* itoa(int value, char* s, int radix) {
#if defined(RTOD_BOARD_ROMEO)
  return put_signed(value, s, radix, value >= INT16_MIN ? 16 : 32);   // AVR int: 16 bits
#else
  return put_signed(value, s, radix, 32);
#endif
}

char* ltoa(long value, char* s, int radix) {
  return put_signed(value, s, radix, value >= INT32_MIN ? 32 : 64);
}

char* utoa(unsigned int value, char* s, int radix) { return put_unsigned(value, s, radix, false); }

char* ultoa(unsigned long value, char* s, int radix) { return put_unsigned(value, s, radix, false); }

char* dtostrf(double val, signed char width, unsigned char prec, char* s) {
  // the caller's buffer is sized for the result, as with avr-libc
  sprintf(s, "%*.*f", (int)width, (int)prec, (double)(float)val);
  return s;
}

}  // extern "C"

// Arduino's map() with the AVR's integer division: the chip's long division
// by zero (avr-gcc's __divmodsi4) gives -1 for a dividend >= 0 and 1 for a
// negative one instead of trapping, so a zero input range (in_min == in_max,
// e.g. an uncalibrated sensor) keeps the sketch running, as on the board.
long map(long x, long in_min, long in_max, long out_min, long out_max) {
  long num = (x - in_min) * (out_max - out_min);
  long den = in_max - in_min;
  if (den == 0) return (num >= 0 ? -1L : 1L) + out_min;
  return num / den + out_min;
}
