// Print.h - Arduino Print class (native core).
//
// Numbers print with the real boards' widths: int and long are 32-bit
// quantities here as long is on both MCUs (AVR int is 16-bit, but AVR's
// print(int) widens to long, so the printed text is the same).
#ifndef Print_h
#define Print_h

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "Printable.h"

#define DEC 10
#define HEX 16
#define OCT 8
#define BIN 2

class __FlashStringHelper;

class Print {
 public:
  Print() : write_error_(0) {}
  virtual ~Print() {}

  int getWriteError() { return write_error_; }
  void clearWriteError() { write_error_ = 0; }

  virtual size_t write(uint8_t) = 0;
  size_t write(const char* str) {
    if (str == nullptr) return 0;
    return write((const uint8_t*)str, strlen(str));
  }
  virtual size_t write(const uint8_t* buffer, size_t size);
  size_t write(const char* buffer, size_t size) { return write((const uint8_t*)buffer, size); }
  virtual int availableForWrite() { return 0; }
  virtual void flush() {}

  size_t print(const char[]);
  size_t print(char);
  size_t print(unsigned char, int = DEC);
  size_t print(int, int = DEC);
  size_t print(unsigned int, int = DEC);
  size_t print(long, int = DEC);
  size_t print(unsigned long, int = DEC);
  size_t print(long long, int = DEC);
  size_t print(unsigned long long, int = DEC);
  size_t print(double, int = 2);
  size_t print(const Printable&);

  size_t println(const char[]);
  size_t println(char);
  size_t println(unsigned char, int = DEC);
  size_t println(int, int = DEC);
  size_t println(unsigned int, int = DEC);
  size_t println(long, int = DEC);
  size_t println(unsigned long, int = DEC);
  size_t println(long long, int = DEC);
  size_t println(unsigned long long, int = DEC);
  size_t println(double, int = 2);
  size_t println(const Printable&);
  size_t println(void);

#if defined(RTOD_BOARD_HUZZAH32)
  size_t printf(const char* format, ...) __attribute__((format(printf, 2, 3)));
#endif

 protected:
  void setWriteError(int err = 1) { write_error_ = err; }

 private:
  int write_error_;
  size_t printNumber(unsigned long long n, uint8_t base);
  size_t printSigned(long long n, int base, int bits);
  size_t printFloat(double number, uint8_t digits);
};

#endif
