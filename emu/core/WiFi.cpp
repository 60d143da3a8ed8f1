// WiFi.cpp - WiFi / WiFiUDP model of the native core (HUZZAH32 only).
#include "rtod_core.h"

#if defined(RTOD_BOARD_HUZZAH32)

#include <string.h>

#include <algorithm>

#include "WiFi.h"
#include "WiFiUdp.h"

namespace rtod {

static Wifi& W() { return g.wifi; }

bool sta_connected() {
  Wifi& w = W();
  return (w.mode & WIFI_MODE_STA) && w.sta_wanted && w.link && !w.need_reconnect;
}

bool ap_up() {
  Wifi& w = W();
  return (w.mode & WIFI_MODE_AP) && w.ap_on;
}

// the board can exchange datagrams: a station is associated to our AP, or
// our station is connected
bool net_up() { return (ap_up() && W().link) || sta_connected(); }

int wifi_status() {
  Wifi& w = W();
  if (!(w.mode & WIFI_MODE_STA)) return WL_NO_SHIELD;
  if (!w.sta_wanted) return w.begin_calls ? WL_DISCONNECTED : WL_IDLE_STATUS;
  if (sta_connected()) return WL_CONNECTED;
  return w.down_status;
}

uint32_t board_ip() {
  if (ap_up()) return W().ap_ip;
  if (sta_connected()) return W().sta_ip;
  return 0;
}

// from Python: the radio link goes up or down at the board's current instant
void wifi_set_link(bool up, const std::string& ip, int status) {
  Wifi& w = W();
  bool was = sta_connected();
  if (!ip.empty()) {
    bool ok = false;
    uint32_t v = parse_ip(ip.c_str(), &ok);
    if (!ok) throw std::invalid_argument("wifi_set_link: bad ip '" + ip + "'");
    w.sta_ip_cfg = v;
  }
  w.link = up;
  if (up) {
    if (!w.auto_reconnect && w.need_reconnect) {
      // stays down until the firmware calls reconnect()/begin()
    } else {
      w.need_reconnect = false;
    }
    w.sta_ip = w.sta_ip_cfg;
  } else {
    if (status >= 0) w.down_status = status;
    else w.down_status = was ? WL_CONNECTION_LOST : WL_DISCONNECTED;
    if (was && !w.auto_reconnect) w.need_reconnect = true;
  }
}

void apply_udp(UdpDatagram&& d) {
  Wifi& w = W();
  if (!net_up()) {
    w.udp_rx_link_down++;
    return;
  }
  for (UdpSock* s : w.socks) {
    if (s->bound && s->port == d.dport) {
      if (s->q.size() >= w.udp_rx_queue) {
        w.udp_rx_overflows++;
        return;
      }
      w.udp_rx++;
      s->q.push_back(std::move(d));
      return;
    }
  }
  w.udp_rx_no_socket++;
}

}  // namespace rtod

using namespace rtod;

WiFiClass WiFi RTOD_CORE_OBJECT;

// ------------------------------------------------------------------ WiFi
bool WiFiClass::mode(wifi_mode_t m) {
  charge(C_wifi_call);
  Wifi& w = W();
  if ((int)m < 0 || (int)m >= WIFI_MODE_MAX) return false;
  mutate();
  w.mode = (int)m;
  if (!(w.mode & WIFI_MODE_AP)) w.ap_on = false;
  return true;
}

wifi_mode_t WiFiClass::getMode() {
  charge(C_wifi_call);
  return (wifi_mode_t)W().mode;
}

bool WiFiClass::setSleep(bool) {
  charge(C_wifi_call);
  return true;
}

bool WiFiClass::setAutoReconnect(bool on) {
  charge(C_wifi_call);
  mutate();
  W().auto_reconnect = on;
  return true;
}

bool WiFiClass::getAutoReconnect() {
  charge(C_wifi_call);
  return W().auto_reconnect;
}

bool WiFiClass::softAP(const char* ssid, const char* passphrase, int, int, int, bool) {
  charge(C_wifi_call);
  mutate();
  Wifi& w = W();
  w.softap_calls++;
  if (!ssid || !*ssid || strlen(ssid) > 32) return false;
  if (passphrase && *passphrase && (strlen(passphrase) < 8 || strlen(passphrase) > 63)) return false;
  w.mode |= WIFI_MODE_AP;   // softAP() enables the AP interface
  w.ap_on = true;
  w.ap_ssid = ssid;
  return true;
}

bool WiFiClass::softAPConfig(IPAddress local_ip, IPAddress, IPAddress, IPAddress) {
  charge(C_wifi_call);
  mutate();
  Wifi& w = W();
  w.mode |= WIFI_MODE_AP;
  w.ap_ip = (uint32_t)local_ip;
  return true;
}

bool WiFiClass::softAPdisconnect(bool wifioff) {
  charge(C_wifi_call);
  mutate();
  Wifi& w = W();
  w.ap_on = false;
  if (wifioff) w.mode &= ~WIFI_MODE_AP;
  return true;
}

IPAddress WiFiClass::softAPIP() {
  charge(C_wifi_call);
  Wifi& w = W();
  return (w.mode & WIFI_MODE_AP) ? IPAddress(w.ap_ip) : IPAddress((uint32_t)0);
}

uint8_t WiFiClass::softAPgetStationNum() {
  charge(C_wifi_call);
  return (ap_up() && W().link) ? 1 : 0;
}

wl_status_t WiFiClass::begin(const char* ssid, const char*, int32_t, const uint8_t*, bool connect) {
  charge(C_wifi_call);
  mutate();
  Wifi& w = W();
  w.begin_calls++;
  if (!ssid || !*ssid) return WL_CONNECT_FAILED;
  w.mode |= WIFI_MODE_STA;
  w.sta_ssid = ssid;
  w.sta_wanted = connect;
  w.need_reconnect = false;
  if (!w.link) w.down_status = WL_DISCONNECTED;
  return (wl_status_t)wifi_status();
}

bool WiFiClass::config(IPAddress local_ip, IPAddress, IPAddress, IPAddress, IPAddress) {
  charge(C_wifi_call);
  mutate();
  Wifi& w = W();
  if ((uint32_t)local_ip != 0) {
    w.sta_ip_cfg = (uint32_t)local_ip;
    w.sta_ip = w.sta_ip_cfg;
  }
  return true;
}

bool WiFiClass::reconnect() {
  charge(C_wifi_call);
  mutate();
  Wifi& w = W();
  w.reconnect_calls++;
  if (!(w.mode & WIFI_MODE_STA) || w.sta_ssid.empty()) return false;
  w.sta_wanted = true;
  w.need_reconnect = false;
  return true;
}

bool WiFiClass::disconnect(bool wifioff, bool) {
  charge(C_wifi_call);
  mutate();
  Wifi& w = W();
  w.disconnect_calls++;
  w.sta_wanted = false;
  if (wifioff) w.mode &= ~WIFI_MODE_STA;
  return true;
}

bool WiFiClass::isConnected() {
  charge(C_wifi_call);
  return sta_connected();
}

wl_status_t WiFiClass::status() {
  charge(C_wifi_call);
  return (wl_status_t)wifi_status();
}

uint8_t WiFiClass::waitForConnectResult(unsigned long timeoutLength) {
  charge(C_wifi_call);
  if (!(W().mode & WIFI_MODE_STA)) return WL_DISCONNECTED;
  uint64_t deadline = g.now + (uint64_t)timeoutLength * 1000000ull;
  // the link is changed from Python between run_until() steps: poll at the
  // arduino-esp32 rate (every 100 ms)
  while (g.now < deadline) {
    int s = wifi_status();
    if (s != WL_DISCONNECTED) return (uint8_t)s;
    uint64_t next = g.now + 100000000ull;
    if (next > deadline) next = deadline;
    wait_until(next, [] { return false; });
  }
  return (uint8_t)wifi_status();
}

IPAddress WiFiClass::localIP() {
  charge(C_wifi_call);
  return sta_connected() ? IPAddress(W().sta_ip) : IPAddress((uint32_t)0);
}

// ------------------------------------------------------------------ WiFiUDP
static const size_t kUdpTxMax = 1460;   // arduino-esp32 WiFiUDP tx buffer

WiFiUDP::WiFiUDP()
    : sock_(new UdpSock()), rx_pos_(0), rx_valid_(false), remote_ip_(0), remote_port_(0), tx_open_(false),
      tx_ip_(0), tx_port_(0) {
  W().socks.push_back(sock_);
}

WiFiUDP::~WiFiUDP() {
  auto& v = W().socks;
  v.erase(std::remove(v.begin(), v.end(), sock_), v.end());
  delete sock_;
}

uint8_t WiFiUDP::begin(IPAddress, uint16_t port) { return begin(port); }

uint8_t WiFiUDP::begin(uint16_t port) {
  charge(C_udp_call);
  mutate();
  if (sock_->bound) {   // the real begin() stops first
    sock_->bound = false;
    sock_->q.clear();
  }
  for (UdpSock* s : W().socks)
    if (s != sock_ && s->bound && s->port == port) return 0;   // EADDRINUSE
  sock_->port = port;
  sock_->bound = true;
  return 1;
}

void WiFiUDP::stop() {
  charge(C_udp_call);
  mutate();
  sock_->bound = false;
  sock_->q.clear();
  rx_.clear();
  rx_valid_ = false;
  tx_open_ = false;
  tx_.clear();
}

int WiFiUDP::beginPacket() {
  charge(C_udp_call);
  if (!remote_port_) return 0;
  mutate();
  tx_open_ = true;
  tx_ip_ = remote_ip_;
  tx_port_ = remote_port_;
  tx_.clear();
  return 1;
}

int WiFiUDP::beginPacket(IPAddress ip, uint16_t port) {
  charge(C_udp_call);
  mutate();
  tx_open_ = true;
  tx_ip_ = (uint32_t)ip;
  tx_port_ = port;
  tx_.clear();
  return 1;
}

int WiFiUDP::beginPacket(const char* host, uint16_t port) {
  bool ok = false;
  uint32_t ip = parse_ip(host, &ok);
  if (!ok) {   // no DNS in the rig
    charge(C_udp_call);
    return 0;
  }
  return beginPacket(IPAddress(ip), port);
}

int WiFiUDP::endPacket() {
  charge(C_udp_call);
  if (!tx_open_) return 0;
  mutate();
  tx_open_ = false;
  Wifi& w = W();
  if (!net_up()) {
    w.udp_tx_dropped++;
    tx_.clear();
    return 0;
  }
  if (!sock_->bound && !sock_->port) sock_->port = w.next_ephemeral++;
  UdpDatagram d;
  d.t = g.now;
  d.ip = tx_ip_;
  d.sport = sock_->port;
  d.dport = tx_port_;
  d.data.swap(tx_);
  w.tx_log.push_back(std::move(d));
  w.udp_tx++;
  return 1;
}

size_t WiFiUDP::write(uint8_t c) {
  charge(C_udp_io);
  if (!tx_open_ || tx_.size() >= kUdpTxMax) return 0;
  mutate();
  tx_.push_back(c);
  return 1;
}

size_t WiFiUDP::write(const uint8_t* buffer, size_t size) {
  charge(C_udp_io);
  if (!tx_open_) return 0;
  mutate();
  size_t room = kUdpTxMax - tx_.size();
  if (size > room) size = room;
  tx_.insert(tx_.end(), buffer, buffer + size);
  return size;
}

int WiFiUDP::parsePacket() {
  charge(C_udp_call);
  rx_.clear();
  rx_pos_ = 0;
  rx_valid_ = false;
  if (!sock_->bound || sock_->q.empty()) return 0;
  mutate();   // a datagram is taken from the socket's queue
  UdpDatagram d = std::move(sock_->q.front());
  sock_->q.pop_front();
  rx_.swap(d.data);
  rx_valid_ = true;
  remote_ip_ = d.ip;
  remote_port_ = d.sport;
  return (int)rx_.size();
}

int WiFiUDP::available() {
  charge(C_udp_io);
  return rx_valid_ ? (int)(rx_.size() - rx_pos_) : 0;
}

int WiFiUDP::read() {
  charge(C_udp_io);
  if (!rx_valid_ || rx_pos_ >= rx_.size()) return -1;
  return rx_[rx_pos_++];
}

int WiFiUDP::read(unsigned char* buffer, size_t len) {
  charge(C_udp_io);
  if (!rx_valid_) return 0;
  size_t n = rx_.size() - rx_pos_;
  if (len < n) n = len;
  if (n) memcpy(buffer, rx_.data() + rx_pos_, n);
  rx_pos_ += n;
  return (int)n;
}

int WiFiUDP::peek() {
  charge(C_udp_io);
  if (!rx_valid_ || rx_pos_ >= rx_.size()) return -1;
  return rx_[rx_pos_];
}

void WiFiUDP::flush() {
  charge(C_udp_io);
  rx_.clear();
  rx_pos_ = 0;
  rx_valid_ = false;
}

IPAddress WiFiUDP::remoteIP() {
  charge(C_udp_io);
  return IPAddress(remote_ip_);
}

uint16_t WiFiUDP::remotePort() {
  charge(C_udp_io);
  return remote_port_;
}

#else   // ROMEO: no WiFi

namespace rtod {
void apply_udp(UdpDatagram&&) {}
}  // namespace rtod

#endif
