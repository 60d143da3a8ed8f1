// Udp.h - the UDP base class of arduino-esp32 (cores/esp32/Udp.h, as the
// Arduino API declares it): a Stream with datagram calls. WiFiUDP derives
// from it, so code written against UDP& (libraries: NTP clients, OSC, ...)
// takes the rig's WiFiUDP.
#ifndef RTOD_UDP_H
#define RTOD_UDP_H

#include <stddef.h>
#include <stdint.h>

#include "IPAddress.h"
#include "PrintCost.h"

class UDP : public rtod::PrintCost<Stream> {
 public:
  virtual uint8_t begin(uint16_t port) = 0;
  virtual uint8_t beginMulticast(IPAddress, uint16_t) { return 0; }
  virtual void stop() = 0;
  virtual int beginPacket(IPAddress ip, uint16_t port) = 0;
  virtual int beginPacket(const char* host, uint16_t port) = 0;
  virtual int endPacket() = 0;
  size_t write(uint8_t) override = 0;
  size_t write(const uint8_t* buffer, size_t size) override = 0;
  using Print::write;
  virtual int parsePacket() = 0;
  int available() override = 0;
  int read() override = 0;
  virtual int read(unsigned char* buffer, size_t len) = 0;
  virtual int read(char* buffer, size_t len) = 0;
  int peek() override = 0;
  void flush() override = 0;
  virtual IPAddress remoteIP() = 0;
  virtual uint16_t remotePort() = 0;
};

#endif
