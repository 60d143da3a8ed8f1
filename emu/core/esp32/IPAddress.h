// IPAddress.h - IPv4 address (Arduino API, arduino-esp32 compatible subset;
// HUZZAH32 only: the ROMEO build uses the AVR core's own IPAddress).
#ifndef IPAddress_h
#define IPAddress_h

#include <stdint.h>

#include "Printable.h"
#include "WString.h"

class Print;

class IPAddress : public Printable {
 public:
  IPAddress() { addr_.dword = 0; }
  IPAddress(uint8_t a, uint8_t b, uint8_t c, uint8_t d) {
    addr_.bytes[0] = a;
    addr_.bytes[1] = b;
    addr_.bytes[2] = c;
    addr_.bytes[3] = d;
  }
  IPAddress(uint32_t address) { addr_.dword = address; }
  IPAddress(const uint8_t* address) {
    for (int i = 0; i < 4; i++) addr_.bytes[i] = address[i];
  }
  virtual ~IPAddress() {}

  bool fromString(const char* address);
  bool fromString(const String& address) { return fromString(address.c_str()); }
  String toString() const;

  // in lwIP order: first octet in the lowest byte
  operator uint32_t() const { return addr_.dword; }
  bool operator==(const IPAddress& o) const { return addr_.dword == o.addr_.dword; }
  bool operator!=(const IPAddress& o) const { return addr_.dword != o.addr_.dword; }
  bool operator==(const uint8_t* addr) const;
  uint8_t operator[](int index) const { return addr_.bytes[index]; }
  uint8_t& operator[](int index) { return addr_.bytes[index]; }
  IPAddress& operator=(const uint8_t* address) {
    for (int i = 0; i < 4; i++) addr_.bytes[i] = address[i];
    return *this;
  }
  IPAddress& operator=(uint32_t address) {
    addr_.dword = address;
    return *this;
  }

  size_t printTo(Print& p) const override;

 private:
  union {
    uint8_t bytes[4];
    uint32_t dword;
  } addr_;
};

extern const IPAddress INADDR_NONE;

#endif
