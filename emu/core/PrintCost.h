// PrintCost.h - the rig's front of Print on its own devices (HardwareSerial,
// WiFiUDP): the formatting cost and the target's integer width.
//
// The Print class is the AVR core's own (Print.cpp from arduino-core-avr),
// which only calls write(); formatting on the chip costs time beyond the
// bytes, so each print/println/printf call made on a rig device charges the
// `print` cost once, then the bytes cost what the device charges per byte.
// Calls through a Print& (Printable::printTo, a library's Print*) reach the
// AVR code directly and cost only their bytes.
//
// Width: the portable Print takes `long`, 64 bits natively and 32 bits on
// both chips; a negative int/long printed in base 2, 8 or 16 goes out as its
// 32-bit pattern here (print(-1, HEX) = "FFFFFFFF", as on the boards).
// Printing through a plain Print& keeps the native 64-bit pattern (listed
// in emu/core/README.md, "AVR semantics").
#ifndef RTOD_PRINT_COST_H
#define RTOD_PRINT_COST_H

#include <stdarg.h>
#include <stdint.h>
#include <time.h>

#include <utility>

#include "Stream.h"

void rtod_charge_print();
#if defined(RTOD_BOARD_HUZZAH32)
size_t rtod_vprintf(Print& p, const char* format, va_list ap);
#endif

namespace rtod {

template <class Base>
class PrintCost : public Base {
 public:
  size_t print(int n, int base = DEC) { return print((long)n, base); }
  size_t print(long n, int base = DEC) {
    rtod_charge_print();
    return print_long(n, base);
  }
  template <class... A>
  size_t print(A&&... a) {
    rtod_charge_print();
    return Base::print(std::forward<A>(a)...);
  }
  size_t println(int n, int base = DEC) { return println((long)n, base); }
  size_t println(long n, int base = DEC) {
    rtod_charge_print();
    size_t r = print_long(n, base);
    return r + Base::println();
  }
  template <class... A>
  size_t println(A&&... a) {
    rtod_charge_print();
    return Base::println(std::forward<A>(a)...);
  }
#if defined(RTOD_BOARD_HUZZAH32)
  // arduino-esp32's Print has printf and 64-bit prints
  size_t printf(const char* format, ...) __attribute__((format(printf, 2, 3)));
  size_t print(long long n, int base = DEC) { return print((long)n, base); }
  size_t print(unsigned long long n, int base = DEC) { return print((unsigned long)n, base); }
  size_t println(long long n, int base = DEC) { return println((long)n, base); }
  size_t println(unsigned long long n, int base = DEC) { return println((unsigned long)n, base); }
  // a broken-down time through strftime, as arduino-esp32's Print::print(struct tm*)
  size_t print(struct tm* t, const char* format = nullptr) {
    char buf[64];
    size_t n = strftime(buf, sizeof(buf), format ? format : "%c", t);
    return print((const char*)(n ? buf : ""));
  }
  size_t println(struct tm* t, const char* format = nullptr) {
    size_t n = print(t, format);
    return n + println();
  }
#endif

 private:
  size_t print_long(long n, int base) {
    if (n < 0 && n >= INT32_MIN && base != DEC && base != 0)
      return Base::print((unsigned long)(uint32_t)n, base);
    return Base::print(n, base);
  }
};

#if defined(RTOD_BOARD_HUZZAH32)
template <class Base>
size_t PrintCost<Base>::printf(const char* format, ...) {
  rtod_charge_print();
  va_list ap;
  va_start(ap, format);
  size_t n = rtod_vprintf(*this, format, ap);
  va_end(ap);
  return n;
}
#endif

}  // namespace rtod

#endif
