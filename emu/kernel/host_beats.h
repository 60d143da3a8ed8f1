// host_beats.h - the host's heartbeat grid and the UDP network's leg toward
// the robot inside the kernel's run (Robot::run_quanta), so that the robot
// runs across the host's CMD_HEARTBEATs (one every 100 ms) in one call
// instead of a scheduler move per heartbeat (tools/rtod_tools/cosim.py).
//
// The host's link (host/rtod_host/link.py) encodes the heartbeats it will
// send at its ticks (their bytes are known ahead: nothing arrives at the host
// during a robot run, so the acknowledged ToF and the session stay); the
// kernel sends each one into the network at its tick, in the quantum it falls
// in and before the robot's own datagrams of that quantum (the quantum
// scheduler's order: the host's ticks of a quantum run first), with the
// draws of UdpNetwork.send (emu/rtod_emu/models/udp_net.py) from the
// network's one stream (NetStream, shared with the Python model, which draws
// the other direction's datagrams from it in send order), and delivers it in
// the quantum it arrives in. Only the base model (latency +- jitter, loss,
// one-way loss and cuts, reordering, duplicates, corruption): a network with
// the realistic WiFi effects (wifi.py) keeps the Python path.
//
// With follow() the kernel runs the host's ticks itself instead of a plan:
// its heartbeat grid, its injectors' schedules, its reference neurons
// (neuron.h) and the SPIKEs they send, and (with the robot's leg, below)
// its receipts of the robot's datagrams, a ToF setting the injector's rate
// at its tick; so the run goes on through the host's rate changes and
// output spikes to its real bound, sending the same bytes at the same
// instants as the host's Python stack would. With track() it keeps what
// those ticks write (Tracked), and after the run the Python host ADOPTS
// that end state (host_report(), in bulk: tools/rtod_tools/cosim.py
// `_adopt_host`, the host classes' adopt_followed) instead of replaying the
// ticks; a run with a receipt it does not keep exactly replays them, and
// the rig's check_follow replays every run and compares (docs/emulator.md,
// mechanism 7).
#pragma once

#include <stdint.h>

#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "neuron.h"
#include "rng.h"
#include "rtod_link.h"

namespace pybind11 {
class dict;
}  // namespace pybind11

namespace rtod {
namespace kernel {

// UdpNetwork's fixed set of draws for one datagram, in its order
struct NetDraws {
  double r_loss;
  int64_t jit;
  double r_reo;
  int64_t extra;
  double r_dup;
  int64_t jit2;
  double r_cor;
  int64_t cor_pos;
  int64_t cor_val;
};

// UdpNetwork's draws of the realistic WiFi effects' own stream (wifi.py), in its order
struct WifiDraws {
  double u_burst, u_pick1, u_val1, u_pick2, u_val2;
};

// The network's streams (UdpNetwork._rng's and _wrng's draws, moved into the kernel)
class NetStream {
 public:
  PyRandom rng;
  PyRandom wifi;   // the effects' stream (drawn only by a network with an effect on)
  NetDraws draws(int64_t jitter_ns, int64_t reorder_lo_ns, int64_t reorder_hi_ns, size_t payload_len);
  WifiDraws wifi_draws();
};

// A datagram in flight to the robot (UdpNetwork's heap entry: arrival, order)
struct Flight {
  int64_t t;        // arrival
  uint64_t order;   // the network's push order (ties in arrival: sent first, delivered first)
  int64_t sent_ns;
  int copy;         // 0 original, 1 duplicate
  std::string payload;
};

class HostBeats {
 public:
  // stalls: the network's merged [start, end) stall windows (wifi.py; hold:
  // a datagram sent in one leaves at its end, else it is lost); wifi: the
  // network draws the effects' stream (an effect is on)
  HostBeats(NetStream* stream, int64_t latency_ns, int64_t jitter_ns, double loss, double duplicate,
            double reorder, int64_t reorder_lo_ns, int64_t reorder_hi_ns, double corrupt,
            std::vector<std::pair<int64_t, int64_t>> cuts, uint32_t src_ip, uint16_t src_port,
            bool wifi = false, std::vector<std::pair<int64_t, int64_t>> stalls = {}, bool stall_hold = true);

  // the heartbeats the host will send (send instants ascending, their
  // datagrams) and the network's next push order; clears the last run's results
  void plan(std::vector<int64_t> send_ns, std::vector<std::string> payloads, uint64_t order_base);
  // The host's ticks run here instead (a plan of none): from its tick
  // bank.t on (its neurons' state now; the host has run the ticks before
  // it), each injector (last firing, ISI in ticks) firing on its schedule,
  // the link's session, next SEQ (a send that would reach seq_limit renews
  // the session: not followed), heartbeat grid (next_due, heartbeat_ms) and
  // acknowledged ToF (has_ack, ack), SPIKEs sent or not (send_spikes), up
  // to the tick until_tick (the host's next send of its own: a command).
  // Its receipts come from the up leg given to send_before (expect_receipts).
  void follow(NeuronBank bank, std::vector<std::pair<int64_t, int64_t>> injectors, uint64_t session,
              uint32_t tx_seq, uint32_t seq_limit, int64_t next_due, int64_t heartbeat_ms, bool has_ack, uint16_t ack,
              bool send_spikes, int64_t until_tick, uint64_t order_base);
  bool following() const { return follow_; }
  int64_t host_tick() const { return nt_; }   // following: the host's ticks before it have run here
  // the next send's instant (INT64_MAX: none left); following: the host's
  // next send given no receipt besides those in flight (a new one is an
  // event of its own: HostBeats::next_receipt_ns)
  int64_t next_send();
  void send_before(int64_t t_ns);    // sends the planned heartbeats sent before t_ns
  // following: the host's ticks before t_ns (their sends into the network),
  // `up`'s receipts taken at their ticks
  void send_before(int64_t t_ns, HostBeats& up);
  // following: the host's ToF receipt at tick T (the up leg's), newest:
  // its tof_seq is the heartbeats' acknowledgement from now on
  // (sonar_msg: a TOF_SONAR, sonar its index; seq: the datagram's SEQ, as the host's timelines keep it)
  void tof_received(int64_t T, int sonar, int64_t tof_us, bool newest, uint16_t tof_seq, bool sonar_msg = false,
                    uint32_t seq = 0);
  std::vector<std::pair<int64_t, std::string>> sent_datagrams;   // what send_before sent, as sent

  // Following, the host's end state (track(), then HostBeatsReport: the
  // binding's host_report()): everything its ticks would have written, kept
  // as the ticks run here, so that the host's Python stack adopts it after
  // the run instead of replaying the ticks (tools/rtod_tools/cosim.py
  // `_adopt_host`, the host classes' adopt_followed entry points). payload_sizes:
  // rtod_link.protocol's payload size per type code (-1: no such type),
  // from_robot: the types the host accepts from the robot (link.py
  // FROM_ROBOT), heard_tick: the link's last tick it heard the robot (-1:
  // never), peer_silence_ms: link.py PEER_SILENCE_MS, record: the backend
  // records neuron 0's V and I. A receipt this port does not keep exactly
  // (a malformed datagram, a CRC failure, a payload of the wrong length,
  // the link's corrupt-arrival bookkeeping non-empty: track(corrupt_pending))
  // sets `unclean`: that run keeps the host's replay.
  void track(std::vector<int> payload_sizes, std::vector<int> from_robot, int64_t heard_tick,
             int64_t peer_silence_ms, bool record);
  bool tracking() const { return track_; }
  const NeuronBank& bank() const { return bank_; }
  void report_link(pybind11::dict& d) const;   // host_report's link, injector and neuron parts
  struct Tracked {
    bool unclean = false;
    int64_t heard = -1, last_accept = -1, last_clock = -1, last_rx_tick = -1;
    int64_t rx = 0, old_session = 0, tagged = 0, accepted = 0, unrouted = 0, no_peer = 0;
    int64_t last_tof = -1;                        // HostStack.last_tof: the last routed ToF (-1: none)
    std::vector<int64_t> by_type;                 // accepted per type code (256)
    std::string type_order;                       // the type codes in the order of their first acceptance
    std::vector<std::string> last_payload;        // the last accepted payload per type code ("": none)
    std::vector<char> has_last;
    std::vector<int64_t> tof_t, tof_us, tof_seq, tof_sonar;   // HostStack's ToF timelines (routed ones)
    std::vector<int64_t> sonar_tof;               // per sonar: its last ToF (-1: none in the run)
    std::vector<int64_t> tlm_t, tlm_seq;          // the other accepted messages: tick, SEQ,
    std::string tlm_type, tlm_payload;            // type code, payloads back to back
    std::vector<int64_t> out_t, out_n;            // the output spikes: tick, neuron
    std::vector<std::vector<int64_t>> inj;        // per sonar: its injector's firing ticks
    std::vector<int64_t> rec_vi, rec_gi;          // neuron 0's V and I per tick (fixed)
    std::vector<double> rec_vd, rec_gd;           // ... (float64)
  } tracked;
  int64_t spikes_sent = 0, beats_sent = 0;   // following: the host's SPIKEs and heartbeats among them

  // As the robot's leg toward the host (the up leg, src = the robot): the
  // robot's datagrams to the host sent into the network in the quantum the
  // robot sends them, in the network's one send order with the heartbeats,
  // so that the run can go on past a datagram that leaves the host's sends
  // as planned. A datagram does when its type is one of `neutral` (the
  // host's receive path only counts and records it: telemetry, status) and
  // its SEQ is at most seq_span ahead of seq_last (the host's newest: no
  // `far` verdict, whose resync would send). Anything else (a ToF, a
  // session message) ends the run, as before (tools/rtod_tools/cosim.py).
  // plan() with no sends first: a run's up leg starts empty.
  // until_ns: the quanta it carries end by then (the host's first tick that
  // may send besides the planned sends: its sends of a quantum are drawn
  // before the robot's)
  void expect(uint32_t robot_ip, uint16_t robot_port, uint32_t host_ip, uint16_t host_port,
              const std::vector<int>& neutral, uint32_t seq_last, uint32_t seq_span, int64_t until_ns);
  int64_t carries_until = 0;

  // The host's receipt of what arrives for it during the run (its ToFs
  // above all), as host/rtod_host/link.py and runtime.py take them (header
  // and CRC, session, tag, session messages, the SEQ verdict of the link's
  // tracker, the payload), so that the run goes on past the robot's ToFs
  // too: a ToF sets the acknowledgement the host's next heartbeats carry
  // and its injector's rate (the down leg following the host's ticks:
  // tof_received). Anything this port does not follow (a session message,
  // a SEQ far ahead, whose resync would send, more than max_per_tick
  // datagrams in one tick, a ToF with no host ticks following) sets
  // diverge_tick at its tick: the host's ticks from there are its Python
  // stack's, and the robot stops a network latency later. `before`: the
  // datagrams for the host that are in flight or waiting already
  // ((arrival, order, datagram), in the host's receive order); the
  // tracker: the link's (first, last, window; something accepted).
  // Untagged links only (a keyed one keeps its ToFs ending the run).
  void expect_receipts(uint64_t session, std::vector<std::tuple<int64_t, int64_t, std::string>> before,
                       uint32_t first, uint32_t last, uint64_t window, int64_t max_per_tick,
                       int64_t min_latency_ns, int64_t quantum_ns);
  bool receipts = false;
  int64_t diverge_tick = INT64_MAX;
  void receive_before_tick(int64_t tick);   // the host's receipts at its ticks < tick
  int64_t next_receipt_ns() const;          // the instant of the next receipt's tick (INT64_MAX: none)
  int64_t next_receipt_tick() const;        // that tick
  int64_t robot_stop_ns() const;            // the robot runs no further (INT64_MAX: no bound)
  bool carries_quantum(int64_t q_end_ns) const;
  bool carries(uint32_t src_ip, uint16_t src_port, uint32_t dst_ip, uint16_t dst_port) const;
  bool neutral(const std::string& datagram) const;
  void send(int64_t t_ns, const std::string& datagram);   // one of the robot's datagrams, counted in `sent`

  // in flight to the robot, (t, order) ascending; [0, delivered) taken by the robot
  std::vector<Flight> flight;
  size_t delivered = 0;
  size_t sent = 0;                   // datagrams sent so far (the plan's or the host's; the up leg: the robot's)
  // UdpNetwork's counters of the direction, as send() counts them
  int64_t lost = 0, cut_lost = 0, corrupted = 0, reordered = 0, duplicated = 0, stall_lost = 0, stalled = 0;
  uint64_t order = 0;                // the network's next push order
  uint32_t src_ip;
  uint16_t src_port;

 private:
  void send_one(int64_t t_ns, const std::string& payload);
  void push(int64_t arrival, int64_t sent_ns, int copy, const std::string& payload);

  NetStream* stream_;
  int64_t latency_, jitter_, lo_, hi_;
  double loss_, duplicate_, reorder_, corrupt_;
  std::vector<std::pair<int64_t, int64_t>> cuts_;
  bool wifi_;
  std::vector<std::pair<int64_t, int64_t>> stalls_;
  bool stall_hold_;
  void receive(const std::string& d, int64_t tick);
  uint64_t session_ = 0;
  // tracking (track()): the tables of the host's payload checks
  bool track_ = false, record_ = false;
  int64_t silence_ms_ = 1000;
  std::vector<int> psize_;
  std::vector<char> from_robot_;
  int64_t run_bank(int64_t n);   // bank_.run, recorded when tracking
  std::vector<Flight> before_;
  size_t rx_b_ = 0, rx_f_ = 0;       // the receipts taken of before_ and of flight
  SeqTracker tracker_;               // the host link's, from expect_receipts on
  int64_t rx_tick_ = -1, rx_in_tick_ = 0, max_per_tick_ = 1;   // receipts in the host's tick rx_tick_
  int64_t min_lat_ = 0, quantum_ = 1;
  HostBeats* host_ = nullptr;        // the down leg following the host's ticks (send_before)

  // following (follow()): the host's ticks
  void host_send(int64_t T, uint8_t type, const uint8_t* payload, uint8_t len, HostBeats& up);
  void schedule_from(int64_t tick);        // sch_: the injectors' schedules for a neuron run from tick
  void fired_through(int64_t from, int64_t to);   // the injectors' last firings after ticks [from, to) ran
  int64_t first_spike(int64_t horizon);   // the neurons' first spiking tick in [nt_, horizon) (INT64_MAX: none)
  bool follow_ = false;
  HostBeats* rx_ = nullptr;          // the up leg of the last send_before
  NeuronBank bank_, peek_;
  std::vector<int64_t> inj_last_, inj_isi_;
  std::vector<Schedule> sch_;
  std::vector<int64_t> fired_;
  int64_t nt_ = 0, until_ = 0, next_due_ = 0, hb_ms_ = 1;
  uint64_t h_session_ = 0;
  uint32_t tx_seq_ = 0, seq_limit_ = 0;
  bool has_ack_ = false, send_spikes_ = true;
  uint16_t ack_ = 0;
  uint64_t rate_ver_ = 0;            // bumped by each rate change (the neurons' future changes)
  uint64_t pred_ver_ = ~0ULL;        // first_spike's last answer: pred_ from pred_from_ (none before pred_h_)
  int64_t pred_from_ = 0, pred_h_ = 0, pred_ = 0;
  bool up_ = false;                  // expect()ed: the robot's leg
  uint32_t dst_ip_ = 0, seq_last_ = 0, seq_span_ = 0;
  uint16_t dst_port_ = 0;
  bool neutral_[256] = {};
  std::vector<int64_t> send_ns_;
  std::vector<std::string> payloads_;
};

}  // namespace kernel
}  // namespace rtod
