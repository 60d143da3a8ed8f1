// udp_multicast.cpp - WiFiUDP's multicast calls (WiFiUdp.h).
#include "rtod_core.h"

#if defined(RTOD_BOARD_HUZZAH32)
#include "WiFiUdp.h"

uint8_t WiFiUDP::beginMulticast(IPAddress multicast, uint16_t port) {
  uint32_t ip = (uint32_t)multicast;
  if ((ip & 0xF0u) != 0xE0u) {   // first octet 224..239 (the address's bytes in order)
    rtod::charge(rtod::C_udp_call);
    return 0;
  }
  if (!begin(port)) return 0;
  multicast_ip_ = ip;
  multicast_port_ = port;
  return 1;
}

int WiFiUDP::beginMulticastPacket() {
  if (!multicast_port_) {
    rtod::charge(rtod::C_udp_call);
    return 0;
  }
  return beginPacket(IPAddress(multicast_ip_), multicast_port_);
}
#endif
