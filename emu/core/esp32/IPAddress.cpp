// IPAddress.cpp
#include "IPAddress.h"

#include <string.h>

#include "Print.h"
#include "rtod_core.h"

const IPAddress INADDR_NONE(0, 0, 0, 0);

bool IPAddress::fromString(const char* address) {
  bool ok = false;
  uint32_t v = rtod::parse_ip(address, &ok);
  if (ok) addr_.dword = v;
  return ok;
}

String IPAddress::toString() const { return String(rtod::ip_to_string(addr_.dword).c_str()); }

bool IPAddress::operator==(const uint8_t* addr) const { return memcmp(addr, addr_.bytes, 4) == 0; }

size_t IPAddress::printTo(Print& p) const {
  size_t n = 0;
  for (int i = 0; i < 3; i++) {
    n += p.print(addr_.bytes[i], DEC);
    n += p.print('.');
  }
  n += p.print(addr_.bytes[3], DEC);
  return n;
}
