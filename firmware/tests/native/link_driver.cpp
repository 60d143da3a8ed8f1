// Test driver of rtod_link: reads one command per line on stdin, prints one
// JSON object per line on stdout (firmware/tests/test_rtod_link.py).
//   crc HEX | frame TYPE SEQ HEX | dgram TYPE SEQ SESSION_HEX PAYLOAD_HEX KEY_HEX |
//   decode HEX [KEY_HEX] | hmac KEY_HEX DATA_HEX | stream HEX | seq S1 S2 ...
//   ("-" is an empty HEX)
#include <rtod_auth.h>
#include <rtod_link.h>

#include <cstdio>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

using namespace rtod;

static std::vector<uint8_t> unhex(const std::string& s) {
  std::vector<uint8_t> v;
  if (s == "-") return v;
  for (size_t i = 0; i + 1 < s.size(); i += 2) v.push_back((uint8_t)std::stoul(s.substr(i, 2), nullptr, 16));
  return v;
}

static std::string hex(const uint8_t* p, size_t n) {
  std::string s;
  char b[3];
  for (size_t i = 0; i < n; i++) {
    std::snprintf(b, sizeof b, "%02x", p[i]);
    s += b;
  }
  return s;
}

static std::string msg_json(const Message& m) {
  return "{\"type\": " + std::to_string(m.type) + ", \"seq\": " + std::to_string(m.seq) + ", \"payload\": \"" +
         hex(m.payload, m.len) + "\"}";
}

static std::string dgram_json(const Datagram& d) {
  char ses[20];
  std::snprintf(ses, sizeof ses, "%016llx", (unsigned long long)d.session);
  return "{\"type\": " + std::to_string(d.type) + ", \"seq\": " + std::to_string(d.seq) + ", \"session\": \"" +
         ses + "\", \"tagged\": " + ((d.flags & FLAG_AUTH) ? "true" : "false") + ", \"payload\": \"" +
         hex(d.payload, d.len) + "\"}";
}

int main() {
  std::string line;
  while (std::getline(std::cin, line)) {
    std::istringstream in(line);
    std::string cmd;
    in >> cmd;
    if (cmd.empty()) continue;
    if (cmd == "crc") {
      std::string h;
      in >> h;
      std::vector<uint8_t> d = unhex(h);
      std::printf("{\"crc\": %u}\n", (unsigned)crc16(d.data(), d.size()));
    } else if (cmd == "frame") {
      unsigned t, sq;
      std::string h;
      in >> t >> sq >> h;
      std::vector<uint8_t> p = unhex(h);
      uint8_t out[64];
      size_t n = encode_frame((uint8_t)t, (uint8_t)sq, p.data(), (uint8_t)p.size(), out, sizeof out);
      std::printf("{\"out\": \"%s\", \"len\": %u}\n", hex(out, n).c_str(), (unsigned)n);
    } else if (cmd == "dgram") {
      unsigned t;
      unsigned long sq;
      std::string ses, h, k;
      in >> t >> sq >> ses >> h >> k;
      std::vector<uint8_t> p = unhex(h), key = unhex(k);
      LinkKey lk = {key.data(), key.size()};
      uint8_t out[64];
      size_t n = encode_datagram((uint8_t)t, std::stoull(ses, nullptr, 16), (uint32_t)sq, p.data(), (uint8_t)p.size(),
                                 &lk, out, sizeof out);
      std::printf("{\"out\": \"%s\", \"len\": %u}\n", hex(out, n).c_str(), (unsigned)n);
    } else if (cmd == "decode") {
      std::string h, k = "-";
      in >> h >> k;
      std::vector<uint8_t> d = unhex(h), key = unhex(k);
      Datagram m;
      DgramStatus st = decode_datagram(d.data(), d.size(), &m);
      if (st == DGRAM_OK) {
        LinkKey lk = {key.data(), key.size()};
        const char* tag = (m.flags & FLAG_AUTH) ? (datagram_tag_ok(d.data(), d.size(), lk) ? "ok" : "bad") : "none";
        std::printf("{\"status\": \"ok\", \"tag\": \"%s\", \"msg\": %s}\n", key.empty() ? "unchecked" : tag,
                    dgram_json(m).c_str());
      } else {
        std::printf("{\"status\": \"%s\"}\n", dgram_status_name(st));
      }
    } else if (cmd == "hmac") {
      std::string k, h;
      in >> k >> h;
      std::vector<uint8_t> key = unhex(k), d = unhex(h);
      uint8_t mac[32];
      hmac_sha256(key.data(), key.size(), d.data(), d.size(), mac);
      std::printf("{\"mac\": \"%s\"}\n", hex(mac, 32).c_str());
    } else if (cmd == "stream") {
      std::string h;
      in >> h;
      std::vector<uint8_t> d = unhex(h);
      FrameDecoder dec;
      std::string msgs;
      for (uint8_t b : d) {
        dec.push(b);
        Message m;
        while (dec.poll(&m)) msgs += (msgs.empty() ? "" : ", ") + msg_json(m);
      }
      std::printf(
          "{\"messages\": [%s], \"frames\": %u, \"bad_header\": %u, \"bad_crc\": %u, \"skipped\": %u, "
          "\"overflow\": %u, \"buffered\": %u}\n",
          msgs.c_str(), (unsigned)dec.frames, (unsigned)dec.bad_header, (unsigned)dec.bad_crc,
          (unsigned)dec.skipped, (unsigned)dec.overflow, (unsigned)dec.buffered());
    } else if (cmd == "seq") {
      SeqTracker tr;
      unsigned long sq;
      std::string verdicts;
      static const char* names[] = {"new", "duplicate", "stale", "reordered", "far"};
      while (in >> sq) verdicts += std::string(verdicts.empty() ? "" : ", ") + "\"" + names[tr.check((uint32_t)sq)] + "\"";
      std::printf(
          "{\"verdicts\": [%s], \"accepted\": %u, \"duplicates\": %u, \"stale\": %u, \"reordered\": %u, "
          "\"far\": %u, \"lost\": %u}\n",
          verdicts.c_str(), (unsigned)tr.accepted, (unsigned)tr.duplicates, (unsigned)tr.stale,
          (unsigned)tr.reordered, (unsigned)tr.far, (unsigned)tr.lost);
    } else {
      std::printf("{\"error\": \"unknown command\"}\n");
    }
    std::fflush(stdout);
  }
  return 0;
}
