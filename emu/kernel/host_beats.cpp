// host_beats.cpp - the host's heartbeats and the network's leg toward the
// robot in the kernel's run (host_beats.h); an exact port of
// UdpNetwork.send's base model (emu/rtod_emu/models/udp_net.py).
#include "host_beats.h"

#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <limits>
#include <stdexcept>

#include "kernel.h"

namespace rtod {
namespace kernel {

NetDraws NetStream::draws(int64_t j, int64_t lo, int64_t hi, size_t len) {
  // udp_net.py send(): r_loss, jit, r_reo, extra, r_dup, jit2, r_cor, cor_pos, cor_val
  NetDraws d;
  d.r_loss = rng.random();
  d.jit = j ? (int64_t)rng.randbelow((uint64_t)(2 * j + 1)) - j : 0;
  d.r_reo = rng.random();
  d.extra = lo + (int64_t)rng.randbelow((uint64_t)(hi - lo + 1));
  d.r_dup = rng.random();
  d.jit2 = j ? (int64_t)rng.randbelow((uint64_t)(2 * j + 1)) - j : 0;
  d.r_cor = rng.random();
  d.cor_pos = (int64_t)rng.randbelow(std::max<uint64_t>(1, len));
  d.cor_val = 1 + (int64_t)rng.randbelow(255);
  return d;
}

WifiDraws NetStream::wifi_draws() {
  // udp_net.py send(): u_burst = random(), then four uniform_open() (wifi.py)
  auto open01 = [this]() { return ((double)wifi.getrandbits(53) + 0.5) / 9007199254740992.0; };
  WifiDraws w;
  w.u_burst = wifi.random();
  w.u_pick1 = open01();
  w.u_val1 = open01();
  w.u_pick2 = open01();
  w.u_val2 = open01();
  return w;
}

HostBeats::HostBeats(NetStream* stream, int64_t latency_ns, int64_t jitter_ns, double loss, double duplicate,
                     double reorder, int64_t reorder_lo_ns, int64_t reorder_hi_ns, double corrupt,
                     std::vector<std::pair<int64_t, int64_t>> cuts, uint32_t ip, uint16_t port, bool wifi,
                     std::vector<std::pair<int64_t, int64_t>> stalls, bool stall_hold)
    : src_ip(ip), src_port(port), stream_(stream), latency_(latency_ns), jitter_(jitter_ns),
      lo_(reorder_lo_ns), hi_(reorder_hi_ns), loss_(loss), duplicate_(duplicate), reorder_(reorder),
      corrupt_(corrupt), cuts_(std::move(cuts)), wifi_(wifi), stalls_(std::move(stalls)), stall_hold_(stall_hold) {
  if (!stream_) throw std::invalid_argument("HostBeats needs the network's NetStream");
}

void HostBeats::plan(std::vector<int64_t> send_ns, std::vector<std::string> payloads, uint64_t order_base) {
  if (send_ns.size() != payloads.size()) throw std::invalid_argument("HostBeats.plan: one datagram per instant");
  for (size_t i = 1; i < send_ns.size(); i++)
    if (send_ns[i] < send_ns[i - 1]) throw std::invalid_argument("HostBeats.plan: send instants must ascend");
  send_ns_ = std::move(send_ns);
  payloads_ = std::move(payloads);
  order = order_base;
  up_ = false;
  flight.clear();
  delivered = sent = 0;
  lost = cut_lost = corrupted = reordered = duplicated = stall_lost = stalled = 0;
}

int64_t HostBeats::next_send() const {
  return sent < send_ns_.size() ? send_ns_[sent] : std::numeric_limits<int64_t>::max();
}

void HostBeats::send_before(int64_t t_ns) {
  while (sent < send_ns_.size() && send_ns_[sent] < t_ns) {
    send_one(send_ns_[sent], payloads_[sent]);
    sent++;
  }
}

void HostBeats::expect(uint32_t robot_ip, uint16_t robot_port, uint32_t host_ip, uint16_t host_port,
                       const std::vector<int>& neutral, uint32_t seq_last, uint32_t seq_span, int64_t until_ns) {
  up_ = true;
  carries_until = until_ns;
  src_ip = robot_ip;
  src_port = robot_port;
  dst_ip_ = host_ip;
  dst_port_ = host_port;
  for (bool& b : neutral_) b = false;
  for (int t : neutral)
    if (0 <= t && t < 256) neutral_[t] = true;
  seq_last_ = seq_last;
  seq_span_ = seq_span;
}

bool HostBeats::carries(uint32_t sip, uint16_t sport, uint32_t dip, uint16_t dport) const {
  return up_ && sip == src_ip && sport == src_port && dip == dst_ip_ && dport == dst_port_;
}

bool HostBeats::neutral(const std::string& d) const {
  // the header as the host reads it (rtod_link: magic, version, type, flags,
  // session, SEQ u32 LE at 13); the CRC and the tag are the host's to check:
  // a datagram failing them is a counted drop, which sends nothing either
  if (!up_ || d.size() < 17 || !neutral_[(uint8_t)d[3]]) return false;
  const uint32_t seq = (uint32_t)(uint8_t)d[13] | (uint32_t)(uint8_t)d[14] << 8 | (uint32_t)(uint8_t)d[15] << 16 |
                       (uint32_t)(uint8_t)d[16] << 24;
  const uint32_t ahead = seq - seq_last_;
  return 1 <= ahead && ahead <= seq_span_;
}

void HostBeats::send(int64_t t_ns, const std::string& datagram) {
  send_one(t_ns, datagram);
  sent++;
}

void HostBeats::push(int64_t arrival, int64_t sent_ns, int copy, const std::string& payload) {
  Flight f{arrival, order++, sent_ns, copy, payload};
  // after every entry that arrives no later (those pushed before it: lower order)
  auto it = std::upper_bound(flight.begin() + (std::ptrdiff_t)delivered, flight.end(), f,
                             [](const Flight& a, const Flight& b) { return a.t < b.t; });
  flight.insert(it, std::move(f));
}

void HostBeats::send_one(int64_t t, const std::string& data) {
  const NetDraws d = stream_->draws(jitter_, lo_, hi_, data.size());
  if (wifi_) stream_->wifi_draws();   // drawn whatever the settings (only stalls are ported: no use here)
  for (const auto& c : cuts_)
    if (c.first <= t && t < c.second) {
      lost++;
      cut_lost++;
      return;
    }
  if (d.r_loss < loss_) {
    lost++;
    return;
  }
  // the stall covering t (merged windows: _stall_end's bisect)
  int64_t t_out = t;
  bool in_stall = false;
  {
    auto it = std::upper_bound(stalls_.begin(), stalls_.end(), t,
                               [](int64_t x, const std::pair<int64_t, int64_t>& w) { return x < w.first; });
    if (it != stalls_.begin() && t < std::prev(it)->second) {
      in_stall = true;
      t_out = std::prev(it)->second;
    }
  }
  if (in_stall && !stall_hold_) {
    lost++;
    stall_lost++;
    return;
  }
  std::string payload = data;
  if (!payload.empty() && d.r_cor < corrupt_) {
    payload[(size_t)d.cor_pos] = (char)((uint8_t)payload[(size_t)d.cor_pos] ^ (uint8_t)d.cor_val);
    corrupted++;
  }
  if (in_stall) stalled++;
  int64_t arrival = std::max(t, t_out + latency_ + d.jit);
  if (d.r_reo < reorder_) {
    arrival += d.extra;
    reordered++;
  }
  push(arrival, t, 0, payload);
  if (d.r_dup < duplicate_) {
    duplicated++;
    push(std::max(t, t_out + latency_ + d.jit2), t, 1, payload);
  }
}

namespace {
// a stream continued from Python's random.Random.getstate() (version 3)
template <typename Stream>
void set_from_python_state(Stream& r, pybind11::tuple st) {
  if (st.size() != 3 || st[0].cast<int>() != 3) throw std::invalid_argument("state with version 3 expected");
  std::optional<double> g;
  if (!st[2].is_none()) g = st[2].cast<double>();
  r.set_state(st[1].cast<std::vector<uint32_t>>(), g);
}
}  // namespace

void bind_host_beats(pybind11::module_& m) {
  namespace py = pybind11;
  py::class_<NetStream>(m, "NetStream",
                        "The UDP network's base random stream (UdpNetwork's draws), shared by the Python model "
                        "and the kernel's HostBeats.")
      .def(py::init<>())
      .def_readonly("rng", &NetStream::rng, py::return_value_policy::reference_internal)
      .def("setstate", [](NetStream& s, py::tuple st) { set_from_python_state(s.rng, st); })
      .def("set_wifi_state", [](NetStream& s, py::tuple st) { set_from_python_state(s.wifi, st); })
      .def_readonly("wifi", &NetStream::wifi, py::return_value_policy::reference_internal)
      .def("wifi_draws",
           [](NetStream& s) {
             WifiDraws w = s.wifi_draws();
             return py::make_tuple(w.u_burst, w.u_pick1, w.u_val1, w.u_pick2, w.u_val2);
           },
           "UdpNetwork.send's draws of the effects' stream: (u_burst, u_pick1, u_val1, u_pick2, u_val2).")
      .def("draws",
           [](NetStream& s, int64_t j, int64_t lo, int64_t hi, size_t len) {
             NetDraws d = s.draws(j, lo, hi, len);
             return py::make_tuple(d.r_loss, d.jit, d.r_reo, d.extra, d.r_dup, d.jit2, d.r_cor, d.cor_pos, d.cor_val);
           },
           py::arg("jitter_ns"), py::arg("reorder_lo_ns"), py::arg("reorder_hi_ns"), py::arg("payload_len"),
           "UdpNetwork.send's draws for one datagram: (r_loss, jit, r_reo, extra, r_dup, jit2, r_cor, cor_pos, "
           "cor_val).");
  py::class_<HostBeats>(m, "HostBeats",
                        "The host's heartbeats sent into the network toward the robot inside Robot.run_quanta "
                        "(host_beats.h).")
      .def(py::init([](NetStream& s, int64_t latency, int64_t jitter, double loss, double duplicate, double reorder,
                       int64_t lo, int64_t hi, double corrupt, std::vector<std::pair<int64_t, int64_t>> cuts,
                       uint32_t ip, uint16_t port, bool wifi, std::vector<std::pair<int64_t, int64_t>> stalls,
                       bool stall_hold) {
             return new HostBeats(&s, latency, jitter, loss, duplicate, reorder, lo, hi, corrupt, std::move(cuts),
                                  ip, port, wifi, std::move(stalls), stall_hold);
           }),
           py::keep_alive<1, 2>(), py::arg("stream"), py::arg("latency_ns"), py::arg("jitter_ns"), py::arg("loss"),
           py::arg("duplicate"), py::arg("reorder"), py::arg("reorder_lo_ns"), py::arg("reorder_hi_ns"),
           py::arg("corrupt"), py::arg("cuts"), py::arg("src_ip"), py::arg("src_port"), py::arg("wifi") = false,
           py::arg("stalls") = std::vector<std::pair<int64_t, int64_t>>{}, py::arg("stall_hold") = true)
      .def("plan",
           [](HostBeats& h, std::vector<int64_t> t, py::list payloads, uint64_t order_base) {
             std::vector<std::string> p;
             p.reserve(payloads.size());
             for (auto o : payloads) p.push_back(o.cast<std::string>());
             h.plan(std::move(t), std::move(p), order_base);
           },
           py::arg("send_ns"), py::arg("payloads"), py::arg("order_base"))
      .def("send_before", &HostBeats::send_before, py::arg("t_ns"))
      .def("expect", &HostBeats::expect, py::arg("robot_ip"), py::arg("robot_port"), py::arg("host_ip"),
           py::arg("host_port"), py::arg("neutral"), py::arg("seq_last"), py::arg("seq_span"), py::arg("until_ns"),
           "As the robot's leg toward the host for the next run (host_beats.h): the datagrams it carries, "
           "the types and SEQ range the run goes on past.")
      .def("neutral", [](const HostBeats& h, py::bytes d) { return h.neutral(std::string(d)); }, py::arg("datagram"),
           "The run goes on past this datagram of the robot's (expect()).")
      .def_readonly("sent", &HostBeats::sent)
      .def_readonly("order", &HostBeats::order)
      .def_readonly("delivered", &HostBeats::delivered)
      .def("counts",
           [](const HostBeats& h) {
             return py::make_tuple(h.lost, h.cut_lost, h.corrupted, h.reordered, h.duplicated, h.stall_lost,
                                   h.stalled);
           },
           "(lost, cut_lost, corrupted, reordered, duplicated, stall_lost, stalled) of the datagrams sent")
      .def("in_flight",
           [](const HostBeats& h) {
             py::list out;
             for (size_t i = h.delivered; i < h.flight.size(); i++) {
               const Flight& f = h.flight[i];
               out.append(py::make_tuple(f.t, f.order, f.sent_ns, f.copy, py::bytes(f.payload)));
             }
             return out;
           },
           "The heartbeats sent and not delivered: [(arrival, order, sent_ns, copy, payload)].")
      .def("delivered_list",
           [](const HostBeats& h) {
             py::list out;
             for (size_t i = 0; i < h.delivered; i++) out.append(py::make_tuple(h.flight[i].t, py::bytes(h.flight[i].payload)));
             return out;
           },
           "The heartbeats the robot was handed: [(arrival, payload)].");
}

}  // namespace kernel
}  // namespace rtod
