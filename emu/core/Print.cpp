// Print.cpp - Arduino Print class (native core).
#include "Print.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>

#include <string>

#include "rtod_core.h"

size_t Print::write(const uint8_t* buffer, size_t size) {
  size_t n = 0;
  while (size--) {
    if (write(*buffer++)) n++;
    else break;
  }
  return n;
}

size_t Print::printNumber(unsigned long long n, uint8_t base) {
  char buf[8 * sizeof(long long) + 1];
  char* str = &buf[sizeof(buf) - 1];
  *str = '\0';
  if (base < 2) base = 10;
  do {
    char c = (char)(n % base);
    n /= base;
    *--str = c < 10 ? (char)(c + '0') : (char)(c + 'A' - 10);
  } while (n);
  return write(str);
}

// Signed numbers as a 32-bit (or 64-bit) quantity, the way the MCUs print
// them: base 10 with a sign, other bases as the two's complement pattern.
size_t Print::printSigned(long long n, int base, int bits) {
  rtod::charge(rtod::C_print);
  if (base == 0) return write((uint8_t)n);
  if (base == 10) {
    if (n < 0) {
      size_t t = print('-');
      return printNumber((unsigned long long)(-n), 10) + t;
    }
    return printNumber((unsigned long long)n, 10);
  }
  unsigned long long u = (unsigned long long)n;
  if (bits == 32) u &= 0xFFFFFFFFull;
  return printNumber(u, (uint8_t)base);
}

size_t Print::printFloat(double number, uint8_t digits) {
  size_t n = 0;
  if (isnan(number)) return print("nan");
  if (isinf(number)) return print("inf");
  if (number > 4294967040.0) return print("ovf");
  if (number < -4294967040.0) return print("ovf");
  if (number < 0.0) {
    n += print('-');
    number = -number;
  }
  double rounding = 0.5;
  for (uint8_t i = 0; i < digits; ++i) rounding /= 10.0;
  number += rounding;
  unsigned long int_part = (unsigned long)number;
  double remainder = number - (double)int_part;
  n += print(int_part);
  if (digits > 0) n += print('.');
  while (digits-- > 0) {
    remainder *= 10.0;
    unsigned int toPrint = (unsigned int)remainder;
    n += print(toPrint);
    remainder -= toPrint;
  }
  return n;
}

size_t Print::print(const char str[]) { rtod::charge(rtod::C_print); return write(str); }
size_t Print::print(char c) { return write((uint8_t)c); }
size_t Print::print(unsigned char b, int base) { return print((unsigned long)b, base); }
size_t Print::print(int n, int base) { return printSigned((long long)n, base, 32); }
size_t Print::print(unsigned int n, int base) { return print((unsigned long)n, base); }
size_t Print::print(long n, int base) {
  // a native long wider than 32 bits can only come from an int64_t/ssize_t
  return printSigned((long long)n, base, (n >= INT32_MIN && n <= INT32_MAX) ? 32 : 64);
}
size_t Print::print(unsigned long n, int base) {
  rtod::charge(rtod::C_print);
  if (base == 0) return write((uint8_t)n);
  return printNumber(n, (uint8_t)base);
}
size_t Print::print(long long n, int base) { return printSigned(n, base, 64); }
size_t Print::print(unsigned long long n, int base) {
  rtod::charge(rtod::C_print);
  if (base == 0) return write((uint8_t)n);
  return printNumber(n, (uint8_t)base);
}
size_t Print::print(double n, int digits) { rtod::charge(rtod::C_print); return printFloat(n, (uint8_t)digits); }
size_t Print::print(const Printable& x) { return x.printTo(*this); }

size_t Print::println(void) { return write("\r\n"); }
size_t Print::println(const char c[]) { size_t n = print(c); return n + println(); }
size_t Print::println(char c) { size_t n = print(c); return n + println(); }
size_t Print::println(unsigned char b, int base) { size_t n = print(b, base); return n + println(); }
size_t Print::println(int num, int base) { size_t n = print(num, base); return n + println(); }
size_t Print::println(unsigned int num, int base) { size_t n = print(num, base); return n + println(); }
size_t Print::println(long num, int base) { size_t n = print(num, base); return n + println(); }
size_t Print::println(unsigned long num, int base) { size_t n = print(num, base); return n + println(); }
size_t Print::println(long long num, int base) { size_t n = print(num, base); return n + println(); }
size_t Print::println(unsigned long long num, int base) { size_t n = print(num, base); return n + println(); }
size_t Print::println(double num, int digits) { size_t n = print(num, digits); return n + println(); }
size_t Print::println(const Printable& x) { size_t n = print(x); return n + println(); }

#if defined(RTOD_BOARD_HUZZAH32)
size_t Print::printf(const char* format, ...) {
  rtod::charge(rtod::C_print);
  char loc[64];
  va_list arg;
  va_start(arg, format);
  int len = vsnprintf(loc, sizeof(loc), format, arg);
  va_end(arg);
  if (len < 0) return 0;
  if ((size_t)len < sizeof(loc)) return write((const uint8_t*)loc, (size_t)len);
  std::string big((size_t)len + 1, '\0');
  va_start(arg, format);
  vsnprintf(&big[0], big.size(), format, arg);
  va_end(arg);
  return write((const uint8_t*)big.data(), (size_t)len);
}
#endif
