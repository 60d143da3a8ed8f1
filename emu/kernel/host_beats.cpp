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
#include "rtod_link.h"

namespace rtod {
namespace kernel {

namespace {
constexpr int64_t MS_NS = 1000000;   // a host tick
constexpr int64_t TOF_FULL_SCALE_US = 5883;   // rtod_host/encoder.py: ISI = (min(tof, 5883) / 5883)^2 + 1 ms
int64_t isi_ticks(int64_t tof_us) {            // encoder.isi_ticks: 1 + ceil(1000 x^2 / 5883^2)
  const int64_t x = std::min(tof_us, TOF_FULL_SCALE_US);
  const int64_t fs2 = TOF_FULL_SCALE_US * TOF_FULL_SCALE_US;
  return 1 + (1000 * x * x + fs2 - 1) / fs2;
}
int64_t tick_of(int64_t arrival_ns) {   // the first tick that sees it
  return arrival_ns <= 0 ? 0 : (arrival_ns + MS_NS - 1) / MS_NS;
}
}  // namespace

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
  follow_ = false;
  host_ = rx_ = nullptr;
  spikes_sent = beats_sent = 0;
  track_ = false;
  tracked = Tracked{};
  receipts = false;
  diverge_tick = INT64_MAX;
  sent_datagrams.clear();
  flight.clear();
  delivered = sent = 0;
  lost = cut_lost = corrupted = reordered = duplicated = stall_lost = stalled = 0;
}

int64_t HostBeats::next_send() {
  if (follow_) {
    // the host's next send given no receipt it has not seen: its next
    // heartbeat or its neurons' next spike, whichever is first, before it
    // stops following (a receipt before it is an event of its own)
    const int64_t stop = std::min(until_, rx_ ? rx_->diverge_tick : INT64_MAX);
    if (nt_ >= stop) return INT64_MAX;
    int64_t next = next_due_ < stop ? next_due_ : INT64_MAX;
    if (send_spikes_) {
      const int64_t horizon = std::min({next_due_, stop, rx_ ? rx_->next_receipt_tick() : INT64_MAX});
      next = std::min(next, first_spike(horizon));
    }
    return next == INT64_MAX ? INT64_MAX : next * MS_NS;
  }
  return sent < send_ns_.size() ? send_ns_[sent] : std::numeric_limits<int64_t>::max();
}

void HostBeats::send_before(int64_t t_ns) {
  while (sent < send_ns_.size() && send_ns_[sent] < t_ns) {
    send_one(send_ns_[sent], payloads_[sent]);
    sent_datagrams.emplace_back(send_ns_[sent], payloads_[sent]);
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


void HostBeats::expect_receipts(uint64_t session, std::vector<std::tuple<int64_t, int64_t, std::string>> before,
                                uint32_t first, uint32_t last, uint64_t window, int64_t max_per_tick,
                                int64_t min_latency_ns, int64_t quantum_ns) {
  receipts = up_;
  session_ = session;
  before_.clear();
  for (auto& b : before) before_.push_back(Flight{std::get<0>(b), (uint64_t)std::get<1>(b), 0, 0, std::get<2>(b)});
  rx_b_ = rx_f_ = 0;
  tracker_ = SeqTracker();
  tracker_.has_last = true;
  tracker_.first = first;
  tracker_.last = last;
  tracker_.window = window;
  rx_tick_ = -1;
  rx_in_tick_ = 0;
  max_per_tick_ = std::max<int64_t>(1, max_per_tick);
  min_lat_ = min_latency_ns;
  quantum_ = std::max<int64_t>(1, quantum_ns);
  host_ = nullptr;
  diverge_tick = INT64_MAX;
}

void HostBeats::receive(const std::string& raw, int64_t T) {
  // link.py RobotLink._handle's order: header and CRC, session, tag; the
  // challenge before the SEQ; then the SEQ verdict, the payload, the type;
  // then runtime.py's tick: an accepted ToF sets its sonar's injector
  HostBeats* h = host_ && host_->track_ ? host_ : nullptr;   // the host's end state kept there
  if (h) {
    h->tracked.rx++;   // link.py rx_datagrams; the tick ran by HostStack.tick (its clock)
    h->tracked.last_clock = h->tracked.last_rx_tick = T;
  }
  Datagram g;
  if (decode_datagram((const uint8_t*)raw.data(), raw.size(), &g) != DGRAM_OK) {
    if (h) h->tracked.unclean = true;   // malformed or a CRC failure: the reason and link.py's
    return;                             // corrupt-arrival bookkeeping are the replay's
  }
  if (g.session != session_) {   // old_session (link.py checks it before the CRC: passed here)
    if (h) h->tracked.old_session++;
    return;
  }
  if (g.flags & FLAG_AUTH) {   // tagged: this host has no key (expect_receipts: untagged links)
    if (h) h->tracked.tagged++;
    return;
  }
  if (g.type == MSG_SESSION_STATE) {
    diverge_tick = std::min(diverge_tick, T);   // a challenge or the bridge's session state: may open or renew
    return;
  }
  const SeqVerdict v = tracker_.check(g.seq);
  if (v == SEQ_FAR) {
    diverge_tick = std::min(diverge_tick, T);   // far: may resync (a new session)
    return;
  }
  if (!SeqTracker::accepted_verdict(v)) return;   // duplicate, stale: dropped
  const bool tof = g.type == MSG_TOF || g.type == MSG_TOF_SONAR;
  if (h) {
    Tracked& r = h->tracked;
    r.last_accept = T;   // link.py _last_accept_ms: the SEQ accepted it
    if (h->psize_[g.type] != (int)g.len || !h->from_robot_[g.type]) {
      r.unclean = true;   // unknown_type, bad_length, wrong_direction: the replay's
      return;
    }
    r.accepted++;
    r.heard = T;
    if (!r.by_type[g.type]++) r.type_order.push_back((char)g.type);
    r.last_payload[g.type].assign((const char*)g.payload, g.len);
    r.has_last[g.type] = 1;
    if (!tof) {   // runtime.py: the host's telemetry timeline
      r.tlm_t.push_back(T);
      r.tlm_seq.push_back(g.seq);
      r.tlm_type.push_back((char)g.type);
      r.tlm_payload.append((const char*)g.payload, g.len);
    }
  }
  if (!tof || g.len != (g.type == MSG_TOF ? 4 : 5)) return;   // recorded only (or a malformed payload: a drop)
  if (!host_) {
    diverge_tick = std::min(diverge_tick, T);   // no host ticks here to take it
    return;
  }
  const int64_t tof_us = (int64_t)g.payload[0] | (int64_t)g.payload[1] << 8;
  const uint16_t tof_seq = (uint16_t)(g.payload[2] | g.payload[3] << 8);
  host_->tof_received(T, g.type == MSG_TOF ? 0 : g.payload[4], tof_us, v == SEQ_NEW, tof_seq, g.type == MSG_TOF_SONAR,
                      g.seq);
}

void HostBeats::receive_before_tick(int64_t tick) {
  if (!receipts) return;
  for (;;) {
    const bool b = rx_b_ < before_.size();
    const bool f = rx_f_ < flight.size();
    if (!b && !f) return;
    // (arrival, push order): the network's delivery order
    const bool from_b = b && (!f || before_[rx_b_].t < flight[rx_f_].t ||
                              (before_[rx_b_].t == flight[rx_f_].t && before_[rx_b_].order < flight[rx_f_].order));
    const Flight& x = from_b ? before_[rx_b_] : flight[rx_f_];
    const int64_t T = tick_of(x.t);
    if (T >= tick || T >= diverge_tick) return;
    // past the host's ticks followed here they are its Python stack's (nothing
    // of the run depends on them: the robot runs no further than a latency past them)
    if (host_ && host_->follow_ && T >= host_->until_) return;
    // the host's poll takes at most max_per_tick a tick (the rest waits): not followed
    if (T != rx_tick_) {
      rx_tick_ = T;
      rx_in_tick_ = 0;
    }
    if (++rx_in_tick_ > max_per_tick_) {
      diverge_tick = T;
      return;
    }
    receive(x.payload, T);
    if (from_b)
      rx_b_++;
    else
      rx_f_++;
  }
}

int64_t HostBeats::next_receipt_tick() const {
  if (!receipts) return INT64_MAX;
  int64_t t = INT64_MAX;
  if (rx_b_ < before_.size()) t = std::min(t, tick_of(before_[rx_b_].t));
  if (rx_f_ < flight.size()) t = std::min(t, tick_of(flight[rx_f_].t));
  return t;
}

int64_t HostBeats::next_receipt_ns() const {
  const int64_t T = next_receipt_tick();
  return T == INT64_MAX ? INT64_MAX : T * MS_NS;
}

int64_t HostBeats::robot_stop_ns() const {
  if (!receipts || diverge_tick == INT64_MAX) return INT64_MAX;
  return (diverge_tick * MS_NS + min_lat_) / quantum_ * quantum_;
}

bool HostBeats::carries_quantum(int64_t q_end_ns) const {
  if (q_end_ns > carries_until) return false;
  return !receipts || diverge_tick == INT64_MAX || q_end_ns <= diverge_tick * MS_NS;
}

void HostBeats::follow(NeuronBank bank, std::vector<std::pair<int64_t, int64_t>> injectors, uint64_t session,
                       uint32_t tx_seq, uint32_t seq_limit, int64_t next_due, int64_t heartbeat_ms, bool has_ack,
                       uint16_t ack, bool send_spikes, int64_t until_tick, uint64_t order_base) {
  if (injectors.size() != bank.size())
    throw std::invalid_argument("HostBeats.follow: one injector per neuron");
  if (heartbeat_ms < 1) throw std::invalid_argument("HostBeats.follow: heartbeat_ms must be >= 1");
  for (const auto& j : injectors)
    if (j.second < 1) throw std::invalid_argument("HostBeats.follow: an injector's ISI must be >= 1 tick");
  if (next_due < bank.t) throw std::invalid_argument("HostBeats.follow: a heartbeat due before the host's tick");
  plan({}, {}, order_base);
  follow_ = true;
  bank_ = std::move(bank);
  nt_ = bank_.t;
  inj_last_.clear();
  inj_isi_.clear();
  for (const auto& j : injectors) {
    inj_last_.push_back(j.first);
    inj_isi_.push_back(j.second);
  }
  sch_.assign(inj_last_.size(), Schedule{0, 1});
  h_session_ = session;
  tx_seq_ = tx_seq;
  seq_limit_ = seq_limit;
  next_due_ = next_due;
  hb_ms_ = heartbeat_ms;
  has_ack_ = has_ack;
  ack_ = ack;
  send_spikes_ = send_spikes;
  until_ = until_tick;
  rate_ver_++;
  pred_ver_ = ~0ULL;
}

void HostBeats::tof_received(int64_t T, int sonar, int64_t tof_us, bool newest, uint16_t tof_seq, bool sonar_msg,
                             uint32_t seq) {
  if (!follow_ || T >= until_) return;   // past the ticks followed here: the host's Python stack's
  if (T != nt_) throw std::logic_error("HostBeats: a ToF received at a tick the host's run is not at");
  if (newest) {   // link.py: the newest ToF heard is what the next heartbeat acknowledges
    has_ack_ = true;
    ack_ = tof_seq;
  }
  if (sonar < 0 || (size_t)sonar >= inj_isi_.size()) {   // a sonar the network has no input for
    if (track_) tracked.unrouted++;
    return;
  }
  if (track_) {   // runtime.py HostStack.tick: the ToF timelines, the injector's ToF
    Tracked& r = tracked;
    r.tof_t.push_back(T);
    r.tof_us.push_back(tof_us);
    r.tof_seq.push_back(seq);
    r.tof_sonar.push_back(sonar_msg ? sonar : -1);
    r.sonar_tof[(size_t)sonar] = tof_us;
    r.last_tof = tof_us;
  }
  const int64_t isi = isi_ticks(tof_us);                       // Injector.set_tof
  if (isi != inj_isi_[(size_t)sonar]) {
    inj_isi_[(size_t)sonar] = isi;
    rate_ver_++;
  }
}

void HostBeats::schedule_from(int64_t tick) {
  // Injector.next_spike_ms at tick (its previous tick tick - 1): max(last + ISI, tick)
  for (size_t j = 0; j < sch_.size(); j++)
    sch_[j] = Schedule{std::max(inj_last_[j] + inj_isi_[j], tick) - tick, inj_isi_[j]};
}

void HostBeats::fired_through(int64_t from, int64_t to) {
  for (size_t j = 0; j < inj_last_.size(); j++) {
    const int64_t first = std::max(inj_last_[j] + inj_isi_[j], from);
    if (first < to) {
      inj_last_[j] = first + (to - 1 - first) / inj_isi_[j] * inj_isi_[j];
      if (track_)
        for (int64_t k = first; k < to; k += inj_isi_[j]) tracked.inj[j].push_back(k);
    }
  }
}

int64_t HostBeats::run_bank(int64_t n) {
  if (!record_) return bank_.run(n, sch_, fired_);
  Tracked& r = tracked;
  return bank_.run_recorded(n, sch_, fired_, r.rec_vi, r.rec_gi, r.rec_vd, r.rec_gd);
}

void HostBeats::track(std::vector<int> payload_sizes, std::vector<int> from_robot, int64_t heard_tick,
                      int64_t peer_silence_ms, bool record) {
  if (!follow_) throw std::logic_error("HostBeats.track: follow() first");
  if (payload_sizes.size() != 256 || from_robot.size() != 256)
    throw std::invalid_argument("HostBeats.track: one payload size and one direction flag per type code (256)");
  track_ = true;
  record_ = record;
  silence_ms_ = peer_silence_ms;
  psize_ = std::move(payload_sizes);
  from_robot_.assign(from_robot.begin(), from_robot.end());
  tracked = Tracked{};
  tracked.heard = heard_tick;
  tracked.by_type.assign(256, 0);
  tracked.last_payload.assign(256, std::string());
  tracked.has_last.assign(256, 0);
  tracked.sonar_tof.assign(inj_isi_.size(), -1);
  tracked.inj.assign(inj_isi_.size(), {});
}

int64_t HostBeats::first_spike(int64_t horizon) {
  // the neurons from nt_ with the injectors' schedules as they stand (no
  // receipt before horizon), on a copy; the answer holds while the rates
  // do and its tick lies ahead (the ticks run since were these same ticks)
  if (pred_ver_ == rate_ver_ && pred_from_ <= nt_ && (pred_ != INT64_MAX ? nt_ <= pred_ : horizon <= pred_h_))
    return pred_;
  pred_ver_ = rate_ver_;
  pred_from_ = nt_;
  pred_h_ = horizon;
  pred_ = INT64_MAX;
  if (horizon <= nt_) {
    pred_h_ = nt_;
    return pred_;
  }
  peek_ = bank_;
  schedule_from(nt_);
  const int64_t off = peek_.run(horizon - nt_, sch_, fired_);
  if (off >= 0) pred_ = nt_ + off;
  return pred_;
}

void HostBeats::host_send(int64_t T, uint8_t type, const uint8_t* payload, uint8_t len, HostBeats& up) {
  // link.py _send: a send that would bring the SEQ to the limit renews the session (not followed)
  if ((uint64_t)tx_seq_ + 1 >= seq_limit_) {
    up.diverge_tick = std::min(up.diverge_tick, T);
    return;
  }
  uint8_t out[64];
  const size_t n = encode_datagram(type, h_session_, tx_seq_, payload, len, nullptr, out, sizeof out);
  std::string d((const char*)out, n);
  send_one(T * MS_NS, d);
  sent_datagrams.emplace_back(T * MS_NS, std::move(d));
  sent++;
  tx_seq_++;
}

void HostBeats::send_before(int64_t t_ns, HostBeats& up) {
  if (!follow_) throw std::logic_error("HostBeats.send_before(t, up): follow() first");
  up.host_ = this;
  rx_ = &up;
  // the host's ticks before t_ns, as HostStack.tick runs them: the link's
  // service (a heartbeat on its grid), its poll (the receipts of the tick),
  // the injectors, the neurons' update (a SPIKE per neuron that spiked);
  // every receipt before t_ns is known (none is faster than a quantum)
  const int64_t end = std::min(tick_of(t_ns), until_);
  while (nt_ < end && nt_ < up.diverge_tick) {
    const int64_t T = nt_;
    if (T == next_due_) {
      const uint8_t beat[3] = {(uint8_t)(has_ack_ ? ack_ & 0xFF : 0), (uint8_t)(has_ack_ ? ack_ >> 8 : 0),
                               (uint8_t)(has_ack_ ? HEARTBEAT_ACK_VALID : 0)};
      host_send(T, MSG_CMD_HEARTBEAT, beat, 3, up);
      if (T >= up.diverge_tick) return;
      beats_sent++;
      tracked.last_clock = T;   // the link's service at T (its clock, its _now_ms)
      next_due_ = (T / hb_ms_ + 1) * hb_ms_;
    }
    up.receive_before_tick(T + 1);
    if (T >= up.diverge_tick) return;   // tick T took a receipt not followed here: the rest of it is Python's
    // the ticks up to the next one with work of the link's own, the injectors firing on schedule
    const int64_t stop = std::min({end, next_due_, up.next_receipt_tick(), up.diverge_tick});
    while (nt_ < stop) {
      const int64_t from = nt_;
      schedule_from(from);
      const int64_t off = run_bank(stop - from);
      nt_ = bank_.t;
      fired_through(from, nt_);
      if (off >= 0 && track_) {
        tracked.last_clock = nt_ - 1;   // runtime.py _sent_in_bulk: the link's service at the spike's tick
        for (int64_t j : fired_) {
          tracked.out_t.push_back(nt_ - 1);
          tracked.out_n.push_back(j);
        }
      }
      if (off >= 0 && send_spikes_) {
        for (int64_t j : fired_) {   // runtime.py: send_spike(T, n) per neuron that spiked, in index order
          const uint32_t S = (uint32_t)(nt_ - 1);
          const uint8_t spike[5] = {(uint8_t)S, (uint8_t)(S >> 8), (uint8_t)(S >> 16), (uint8_t)(S >> 24),
                                    (uint8_t)j};
          host_send(nt_ - 1, MSG_SPIKE, spike, 5, up);
          if (nt_ - 1 >= up.diverge_tick) return;
          spikes_sent++;
          // link.py send_spike: counted tx_no_peer when the robot was unheard PEER_SILENCE_MS
          if (track_ && (nt_ - 1) - std::max<int64_t>(tracked.heard, 0) >= silence_ms_) tracked.no_peer++;
        }
      }
    }
  }
}

void HostBeats::report_link(pybind11::dict& d) const {
  namespace py = pybind11;
  d["tick"] = nt_;
  d["tx_seq"] = tx_seq_;
  d["next_due"] = next_due_;
  d["tof_ack"] = has_ack_ ? py::object(py::int_(ack_)) : py::object(py::none());
  d["beats"] = beats_sent;
  d["spikes_sent"] = spikes_sent;
  d["inj_last"] = inj_last_;
  d["inj_isi"] = inj_isi_;
  d["diverge_tick"] = rx_ ? rx_->diverge_tick : INT64_MAX;
  if (rx_) {   // the link's tracker: where it stands, and what it counted during the run
    const SeqTracker& t = rx_->tracker_;
    d["tracker"] = py::make_tuple(t.first, t.last, t.window, t.accepted, t.duplicates, t.stale, t.reordered, t.far,
                                  (int64_t)(int32_t)t.lost);
  }
  py::list states, rings;
  if (bank_.fixed) {
    for (const auto& u : bank_.fn) {
      states.append(py::make_tuple(bank_.t, u.V, u.I, u.rt, u.has_vq ? py::object(py::int_(u.Vq)) : py::object(py::none())));
      rings.append(py::cast(u.rg));
    }
  } else {
    for (const auto& u : bank_.dn) {
      states.append(py::make_tuple(bank_.t, u.V, u.I, u.rt, py::none()));
      rings.append(py::cast(u.rg));
    }
  }
  d["states"] = states;
  d["rings"] = rings;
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

template <typename V>
pybind11::bytes raw_bytes(const std::vector<V>& v) {   // an array.array / numpy takes them in one copy
  return pybind11::bytes(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(V));
}

// HostBeats.host_report: the host's end state after a followed, tracked run
pybind11::dict host_report(const HostBeats& h) {
  namespace py = pybind11;
  if (!h.following() || !h.tracking()) throw std::logic_error("HostBeats.host_report: follow() and track() first");
  const HostBeats::Tracked& r = h.tracked;
  py::dict d;
  h.report_link(d);
  d["unclean"] = r.unclean;
  d["heard"] = r.heard;
  d["last_accept"] = r.last_accept;
  d["last_clock"] = r.last_clock;
  d["last_rx_tick"] = r.last_rx_tick;
  d["rx"] = r.rx;
  d["old_session"] = r.old_session;
  d["tagged"] = r.tagged;
  d["accepted"] = r.accepted;
  d["unrouted"] = r.unrouted;
  d["no_peer"] = r.no_peer;
  d["last_tof"] = r.last_tof;
  py::list by_type;   // [(type code, accepted)], in the order of their first acceptance
  for (char c : r.type_order) by_type.append(py::make_tuple((int)(uint8_t)c, r.by_type[(uint8_t)c]));
  py::dict last;
  for (int t = 0; t < 256; t++)
    if (r.has_last[(size_t)t]) last[py::int_(t)] = py::bytes(r.last_payload[(size_t)t]);
  d["by_type"] = by_type;
  d["last_payload"] = last;
  d["tof_t"] = raw_bytes(r.tof_t);
  d["tof_us"] = raw_bytes(r.tof_us);
  d["tof_seq"] = raw_bytes(r.tof_seq);
  d["tof_sonar"] = raw_bytes(r.tof_sonar);
  d["sonar_tof"] = r.sonar_tof;
  d["tlm_t"] = raw_bytes(r.tlm_t);
  d["tlm_seq"] = raw_bytes(r.tlm_seq);
  d["tlm_type"] = py::bytes(r.tlm_type);
  d["tlm_payload"] = py::bytes(r.tlm_payload);
  d["out_t"] = raw_bytes(r.out_t);
  d["out_n"] = raw_bytes(r.out_n);
  py::list inj;
  for (const auto& v : r.inj) inj.append(raw_bytes(v));
  d["inj"] = inj;
  d["rec_v"] = h.bank().fixed ? raw_bytes(r.rec_vi) : raw_bytes(r.rec_vd);
  d["rec_g"] = h.bank().fixed ? raw_bytes(r.rec_gi) : raw_bytes(r.rec_gd);
  return d;
}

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
      .def("send_before", static_cast<void (HostBeats::*)(int64_t)>(&HostBeats::send_before), py::arg("t_ns"))
      .def("send_before", static_cast<void (HostBeats::*)(int64_t, HostBeats&)>(&HostBeats::send_before),
           py::arg("t_ns"), py::arg("up"),
           "Following: the host's ticks before t_ns, up's receipts taken at their ticks (as run_quanta calls it).")
      .def("next_send", &HostBeats::next_send,
           "The next send's instant (INT64_MAX: none); following: the host's next send given no new receipt.")
      .def("next_receipt_ns", &HostBeats::next_receipt_ns,
           "As the up leg: the instant of the host's tick of its next receipt (INT64_MAX: none).")
      .def("expect", &HostBeats::expect, py::arg("robot_ip"), py::arg("robot_port"), py::arg("host_ip"),
           py::arg("host_port"), py::arg("neutral"), py::arg("seq_last"), py::arg("seq_span"), py::arg("until_ns"),
           "As the robot's leg toward the host for the next run (host_beats.h): the datagrams it carries, "
           "the types and SEQ range the run goes on past.")
      .def("neutral", [](const HostBeats& h, py::bytes d) { return h.neutral(std::string(d)); }, py::arg("datagram"),
           "The run goes on past this datagram of the robot's (expect()).")
      .def("expect_receipts", &HostBeats::expect_receipts, py::arg("session"), py::arg("before"),
           py::arg("first"), py::arg("last"), py::arg("window"), py::arg("max_per_tick"),
           py::arg("min_latency_ns"), py::arg("quantum_ns"),
           "As the up leg (after expect()), the host's receipts followed during the run too (host_beats.h): "
           "before [(arrival, order, datagram)], the link's SeqTracker (first, last, window).")
      .def("follow",
           [](HostBeats& h, const std::string& mode, py::tuple consts, py::list states, py::list rings,
              std::vector<std::pair<int64_t, int64_t>> injectors, uint64_t session, uint32_t tx_seq,
              uint32_t seq_limit, int64_t next_due, int64_t heartbeat_ms, py::object ack, bool send_spikes,
              int64_t until_tick, uint64_t order_base) {
             h.follow(neuron_bank(mode, consts, states, rings), std::move(injectors), session, tx_seq, seq_limit,
                      next_due, heartbeat_ms, !ack.is_none(), ack.is_none() ? 0 : (uint16_t)(ack.cast<int64_t>() & 0xFFFF),
                      send_spikes, until_tick, order_base);
           },
           py::arg("mode"), py::arg("consts"), py::arg("states"), py::arg("rings"), py::arg("injectors"),
           py::arg("session"), py::arg("tx_seq"), py::arg("seq_limit"), py::arg("next_due"), py::arg("heartbeat_ms"),
           py::arg("tof_ack"), py::arg("send_spikes"), py::arg("until_tick"), py::arg("order_base"),
           "The host's ticks run by the kernel's robot run (host_beats.h): its neurons as the native tick loop "
           "takes them (mode, consts, [(t, V, I, rt, Vq)], rings; t: the host's next tick), its injectors "
           "[(last firing, ISI ticks)], its link (session, next SEQ, the SEQ that renews it, the next heartbeat's "
           "tick, the heartbeat period, the acknowledged tof_seq or None), SPIKEs sent or not, up to until_tick.")
      .def("track", &HostBeats::track, py::arg("payload_sizes"), py::arg("from_robot"), py::arg("heard_tick"),
           py::arg("peer_silence_ms"), py::arg("record"),
           "Following: keep the host's end state as its ticks run here (host_beats.h, Tracked), for host_report().")
      .def("host_report", &host_report,
           "Following and tracked: the host's end state after the run, in bulk (a dict of ints, lists and bytes of "
           "int64 / float64 values): what its ticks before `tick` wrote (tools/rtod_tools/cosim.py _adopt_host).")
      .def_property_readonly("following", &HostBeats::following)
      .def_property_readonly("tracking", &HostBeats::tracking, "Following and keeping the host's end state (track()).")
      .def_property_readonly("host_tick", &HostBeats::host_tick,
                             "Following: the host's ticks before this one ran in the kernel.")
      .def_readonly("spikes_sent", &HostBeats::spikes_sent)
      .def_readonly("beats_sent", &HostBeats::beats_sent)
      .def_readonly("receipts", &HostBeats::receipts)
      .def_readonly("diverge_tick", &HostBeats::diverge_tick,
                    "The host tick from which its planned sends may not hold (INT64_MAX: they all do).")
      .def("sent_datagrams",
           [](const HostBeats& h) {
             py::list out;
             for (const auto& s : h.sent_datagrams) out.append(py::make_tuple(s.first, py::bytes(s.second)));
             return out;
           },
           "The planned datagrams sent, as sent: [(t_ns, datagram)].")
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
