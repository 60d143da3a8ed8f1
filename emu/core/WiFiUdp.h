// WiFiUdp.h - ESP32 WiFiUDP (arduino-esp32 compatible subset), native core.
// One datagram at a time: parsePacket() drops what is left of the current
// one and takes the next from the socket's queue.
#ifndef WiFiUdp_h
#define WiFiUdp_h

#if !defined(RTOD_BOARD_HUZZAH32)
#error "WiFiUdp.h: only the HUZZAH32 (ESP32) board has WiFi"
#endif

#include <stddef.h>
#include <stdint.h>

#include <vector>

#include "IPAddress.h"
#include "PrintCost.h"
#include "Udp.h"

namespace rtod {
struct UdpSock;
}

class WiFiUDP : public UDP {
 public:
  WiFiUDP();
  ~WiFiUDP();
  WiFiUDP(const WiFiUDP&) = delete;
  WiFiUDP& operator=(const WiFiUDP&) = delete;

  uint8_t begin(IPAddress address, uint16_t port);
  uint8_t begin(uint16_t port) override;
  // a multicast group: bound to its port (the rig's datagrams carry no
  // destination address); beginMulticastPacket() sends to the group
  // (esp32/udp_multicast.cpp)
  uint8_t beginMulticast(IPAddress multicast, uint16_t port) override;
  int beginMulticastPacket();
  void stop() override;

  int beginPacket();
  int beginPacket(IPAddress ip, uint16_t port) override;
  int beginPacket(const char* host, uint16_t port) override;
  int endPacket() override;
  size_t write(uint8_t) override;
  size_t write(const uint8_t* buffer, size_t size) override;
  using Print::write;

  int parsePacket() override;
  int available() override;
  int read() override;
  int read(unsigned char* buffer, size_t len) override;
  int read(char* buffer, size_t len) override { return read((unsigned char*)buffer, len); }
  int peek() override;
  void flush() override;

  IPAddress remoteIP() override;
  uint16_t remotePort() override;

 private:
  rtod::UdpSock* sock_;
  // current received datagram
  std::vector<uint8_t> rx_;
  size_t rx_pos_;
  bool rx_valid_;
  uint32_t remote_ip_;
  uint16_t remote_port_;
  // datagram being assembled
  bool tx_open_;
  uint32_t tx_ip_;
  uint16_t tx_port_;
  std::vector<uint8_t> tx_;
  uint32_t multicast_ip_ = 0;
  uint16_t multicast_port_ = 0;
};

#endif
