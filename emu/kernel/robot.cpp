// robot.cpp - the robot as parts and nets (robot.h), and its Python binding.
#include "robot.h"

#include "host_beats.h"

#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "rtod_link.h"

namespace py = pybind11;

namespace rtod {
namespace kernel {

// ----------------------------------------------------------------- parts
enum DestKind { D_SPIKE, D_UART, D_MOTORS, D_SENSOR, D_CONSOLE, D_SINK, D_PY };

struct Dest {
  DestKind kind;
  int index;
};

// adds the lifetime of the object to *acc (seconds) when acc is set: the
// per-part cost figures of tools/bench/bench_emu.py (off by default)
class ProfTimer {
 public:
  explicit ProfTimer(double* acc) : acc_(acc) {
    if (acc_) t0_ = std::chrono::steady_clock::now();
  }
  ~ProfTimer() {
    if (acc_) *acc_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }

 private:
  double* acc_;
  std::chrono::steady_clock::time_point t0_;
};

struct Robot::Board {
  std::string name;
  const RtodBoardApi* api;
  uint32_t ip = 0;
  uint16_t udp_port = 0;
  bool udp_net = false;                        // its datagrams go to the network
  std::map<int, std::vector<Dest>> pin_dests;  // output pin -> parts fed
  std::map<int, int> pin_vcd;                  // output pin -> vcd signal
  std::vector<int> uart_ports;                 // TX ports with a net, in net order
  std::map<int, std::vector<Dest>> uart_dests;
  std::vector<int> inbound_spike_lines;        // spike lines driving its pins: limit its run
  std::vector<int> watch;                      // pins that feed a sensor
  double prof_s = 0;                           // time in its run_until (profiling)
};

struct Robot::SpikeLinePart {
  std::string name;
  SpikeLine line;
  int src = -1, src_pin = -1, dst = -1, dst_pin = -1, vcd = -1;
  std::vector<Edge> in;
  bool got = false;
  bool have_rise = false;
  bool trace_pulses = true;   // SPIKE_PULSE records (off: a wire that carries levels, e.g. the side lines)
  int64_t rise = 0;
  SpikeLinePart(const std::string& n, int64_t min_pulse, bool tr)
      : name(n), line(min_pulse, n), trace_pulses(tr) {}
};

struct Robot::UartPart {
  std::string name;
  UartChannel ch;
  int src = -1, src_port = -1, dst = -1, dst_port = -1;
  int32_t trace_kind;
  rtod::FrameDecoder dec;
  UartPart(const std::string& n, double drop, double flip, uint64_t seed, int32_t tk)
      : name(n), ch(n, drop, flip, seed), trace_kind(tk) {}
};

struct Robot::WorldPart {
  std::string name;
  Arena arena;
  std::unique_ptr<DiffDrive> robot;
  int ref_board = -1;   // the board whose motors drive it (its clock times the world)
  size_t collisions_traced = 0;
  std::vector<PinEvent> batch;
};

struct Robot::MotorsPart {
  std::string name;
  MotorTracker tracker;
  int board = -1;
  int world = -1;
  bool trace;
  size_t traced = 0;
  std::vector<PinEvent> batch;
  MotorsPart(const std::string& n, const MotorPins& p, bool t) : name(n), tracker(p), trace(t) {}
};

struct Robot::SensorPart {
  std::string name;
  HcSr04 model;
  std::unique_ptr<DistanceSource> own_source;
  std::shared_ptr<void> source_owner;
  int board = -1, trig_pin = -1, echo_pin = -1, vcd_echo = -1;
  std::vector<Edge> batch;
  bool have_rise = false;
  int64_t rise = 0;
  std::unique_ptr<EchoReplay> replay;   // set: recorded echoes answer the triggers, not `model`
  int trace_index = 0;                  // > 0: its SENSOR records carry it as a 6th byte (a robot's further sonars)
  SensorPart(const std::string& n, double temp, double noise, double delay, double max_range, uint64_t seed)
      : name(n), model(&none_, temp, noise, delay, 38000000, 0.02, max_range, 10.0, seed, n) {}
  NoSource none_;
};

struct Robot::PyPartRef {
  std::string name;
  std::shared_ptr<PyPart> part;
  std::vector<std::string> listen;
};

// --------------------------------------------------------------- helpers
static std::pair<std::string, std::string> split(const std::string& ep) {
  auto dot = ep.find('.');
  if (dot == std::string::npos) return {ep, ""};
  return {ep.substr(0, dot), ep.substr(dot + 1)};
}

static bool port_num(const std::string& port, const char* prefix, int* out) {
  size_t n = strlen(prefix);
  if (port.compare(0, n, prefix) != 0 || port.size() == n) return false;
  char* end = nullptr;
  long v = strtol(port.c_str() + n, &end, 10);
  if (*end != 0 || v < 0 || v > 255) return false;
  *out = (int)v;
  return true;
}

// firmware/rtod_link/python/rtod_link/protocol.py IDENT_TYPES: identity messages keep only the
// fields before their firmware id in trace records
static size_t trace_payload_len(uint8_t type, size_t len) {
  if (type == rtod::MSG_BRIDGE_IDENT || type == rtod::MSG_TLM_IDENT) return len < 2 ? len : 2;
  return len;
}

static void put_u32(uint8_t* p, uint64_t v) {
  uint32_t x = (uint32_t)(v & 0xFFFFFFFFu);
  p[0] = (uint8_t)x;
  p[1] = (uint8_t)(x >> 8);
  p[2] = (uint8_t)(x >> 16);
  p[3] = (uint8_t)(x >> 24);
}

static void put_i16(uint8_t* p, int v) {
  uint16_t x = (uint16_t)(int16_t)v;
  p[0] = (uint8_t)x;
  p[1] = (uint8_t)(x >> 8);
}

static int mm(double v) {   // cosim._mm: max(-32768, min(32767, int(round(v * 1000))))
  double r = std::nearbyint(v * 1000.0);
  if (r < -32768.0) return -32768;
  if (r > 32767.0) return 32767;
  return (int)r;
}

// ------------------------------------------------------------------ robot
Robot::Robot(std::vector<BoardDecl> boards, int64_t quantum_ns, int64_t world_step_ns, int64_t path_every_ns)
    : quantum_ns_(quantum_ns), world_step_ns_(world_step_ns), path_every_ns_(path_every_ns) {
  if (quantum_ns <= 0) throw std::invalid_argument("quantum_ns must be > 0");
  for (auto& d : boards) {
    if (!d.api || d.api->version != RTOD_BOARD_API_VERSION)
      throw std::invalid_argument("board " + d.name + ": not a board API table of version " +
                                  std::to_string(RTOD_BOARD_API_VERSION));
    auto b = std::make_unique<Board>();
    b->name = d.name;
    b->api = d.api;
    b->ip = d.ip;
    b->udp_port = d.udp_port;
    boards_.push_back(std::move(b));
  }
  pin_buf_.resize(256);
  tx_buf_.resize(4096);
}

Robot::~Robot() {}

Robot::Board& Robot::board(const std::string& name) {
  for (auto& b : boards_)
    if (b->name == name) return *b;
  throw std::invalid_argument("no board named '" + name + "'");
}

SpikeLine& Robot::add_spike_line(const std::string& name, int64_t min_pulse_ns, bool trace_pulses) {
  spike_lines_.push_back(std::make_unique<SpikeLinePart>(name, min_pulse_ns, trace_pulses));
  return spike_lines_.back()->line;
}

UartChannel& Robot::add_uart(const std::string& name, double drop, double flip, uint64_t seed,
                             int32_t trace_kind) {
  uarts_.push_back(std::make_unique<UartPart>(name, drop, flip, seed, trace_kind));
  return uarts_.back()->ch;
}

MotorTracker& Robot::add_motors(const std::string& name, const MotorPins& pins, bool trace) {
  motors_.push_back(std::make_unique<MotorsPart>(name, pins, trace));
  return motors_.back()->tracker;
}

DiffDrive& Robot::add_world(const std::string& name, Arena arena, double x, double y, double heading,
                            const DiffDriveParams& params) {
  auto w = std::make_unique<WorldPart>();
  w->name = name;
  w->arena = std::move(arena);
  w->robot = std::make_unique<DiffDrive>(&w->arena, x, y, heading, params);
  worlds_.push_back(std::move(w));
  return *worlds_.back()->robot;
}

HcSr04& Robot::add_sensor(const std::string& name, double temperature_c, double noise_std_us,
                          double echo_delay_us, double max_range_m, uint64_t seed) {
  sensors_.push_back(std::make_unique<SensorPart>(name, temperature_c, noise_std_us, echo_delay_us, max_range_m,
                                                  seed));
  return sensors_.back()->model;
}

static Robot::SensorPart& find_sensor(std::vector<std::unique_ptr<Robot::SensorPart>>& v, const std::string& n) {
  for (auto& s : v)
    if (s->name == n) {
      if (s->replay) throw std::invalid_argument("sensor '" + n + "' replays recorded echoes: it has no distance source");
      return *s;
    }
  throw std::invalid_argument("no sensor named '" + n + "'");
}

void Robot::set_sensor_source_world(const std::string& sensor, const std::string& world, double cone_half_deg,
                                    int rays, double max_incidence_deg, double max_range_m, const Pose* mount) {
  SensorPart& s = find_sensor(sensors_, sensor);
  WorldPart* w = nullptr;
  for (auto& x : worlds_)
    if (x->name == world) w = x.get();
  if (!w) throw std::invalid_argument("sensor " + sensor + ": no world named '" + world + "'");
  auto src = std::make_unique<SonarArenaSource>(w->arena, *w->robot, cone_half_deg, rays, max_incidence_deg,
                                                max_range_m);
  if (mount) src->set_mount(mount->x, mount->y, mount->heading);
  s.own_source = std::move(src);
  s.model.set_source(s.own_source.get());
}

void Robot::set_sensor_trace_index(const std::string& sensor, int index) {
  if (index < 0 || index > 255) throw std::invalid_argument("sensor trace index must be 0..255");
  find_sensor(sensors_, sensor).trace_index = index;
}

void Robot::set_sensor_source_steps(const std::string& sensor, std::vector<StepsProfileSource::Point> points) {
  SensorPart& s = find_sensor(sensors_, sensor);
  s.own_source = std::make_unique<StepsProfileSource>(std::move(points));
  s.model.set_source(s.own_source.get());
}

void Robot::set_sensor_source_none(const std::string& sensor) {
  SensorPart& s = find_sensor(sensors_, sensor);
  s.own_source = std::make_unique<NoSource>();
  s.model.set_source(s.own_source.get());
}

void Robot::set_sensor_source(const std::string& sensor, DistanceSource* source, std::shared_ptr<void> owner) {
  SensorPart& s = find_sensor(sensors_, sensor);
  s.own_source.reset();
  s.source_owner = std::move(owner);
  s.model.set_source(source);
}

EchoReplay& Robot::add_echo_replay(const std::string& name, std::vector<RecordedPing> pings,
                                   int64_t trig_tolerance_ns) {
  auto part = std::make_unique<SensorPart>(name, 20.0, 0.0, 460.0, 4.0, 0);
  part->replay = std::make_unique<EchoReplay>(std::move(pings), trig_tolerance_ns, name);
  sensors_.push_back(std::move(part));
  return *sensors_.back()->replay;
}

void Robot::add_py_part(const std::string& name, std::shared_ptr<PyPart> part,
                        const std::vector<std::string>& listen) {
  auto p = std::make_unique<PyPartRef>();
  p->name = name;
  p->part = std::move(part);
  p->listen = listen;
  py_parts_.push_back(std::move(p));
}

void Robot::connect(const std::string& src, const std::string& dst) {
  if (finished_) throw std::logic_error("connect after finish()");
  nets_.push_back({src, dst});
}

void Robot::add_vcd(const std::string& signal, const std::string& tap) { vcd_decl_.push_back({signal, tap}); }

void Robot::add_event(double t_s, bool up, const std::string& board_name) {
  int idx = -1;
  for (size_t i = 0; i < boards_.size(); i++)
    if (boards_[i]->name == board_name) idx = (int)i;
  if (idx < 0) throw std::invalid_argument("event for unknown board '" + board_name + "'");
  events_.push_back({t_s, up, idx});
}

void Robot::add_uart_event(double t_s, bool up, const std::string& uart, int link_id) {
  int idx = -1;
  for (size_t i = 0; i < uarts_.size(); i++)
    if (uarts_[i]->name == uart) idx = (int)i;
  if (idx < 0) throw std::invalid_argument("event for unknown UART part '" + uart + "'");
  events_.push_back({t_s, up, -1, idx, link_id});
}

void Robot::set_peek(int64_t t) {
  peek_ = t;
  board_peek_.assign(boards_.size(), t);
  for (auto& b : boards_) b->api->set_peek(t);
}

// How far beyond the horizon board `me` verifies its idle window: to the
// end of the run (set_peek), but no further than a quantum past the instant
// before which no board that ran before it in this quantum can send it a
// UART byte (its idle_until: it does nothing observable before then without
// new input). A byte ends the window there, and the search for the window's
// busy pass past it is spent for nothing (e2_ramp: the HUZZAH32's windows
// between telemetry frames searched up to its next status, seconds ahead).
// The bound only limits the search: a window is exact whatever its extent,
// and the kernel's next move (the least idle_until over the boards) stays
// that of the sender, which bounds this one.
// before a board runs (a quantum or an idle stretch): its peek as it stands
void Robot::update_peek(Board& b) {
  if (peek_ <= 0) return;
  const int me = board_index_of(b);
  const int64_t p = board_peek(me);
  if (p != board_peek_[me]) {
    board_peek_[me] = p;
    b.api->set_peek(p);
  }
}

int Robot::board_index_of(const Board& b) const {
  for (size_t i = 0; i < boards_.size(); i++)
    if (boards_[i].get() == &b) return (int)i;
  return -1;
}

int64_t Robot::board_peek(int me) const {
  int64_t p = peek_;
  for (const auto& up : uarts_) {
    const UartPart& u = *up;
    if (u.dst != me || u.src < 0 || u.src >= me) continue;   // a board that ran before it
    const int64_t idle = boards_[u.src]->api->idle_until();
    if (idle < p - quantum_ns_) p = idle + quantum_ns_;
  }
  return p;
}

int Robot::vcd_index(const std::string& tap) const {
  for (size_t i = 0; i < vcd_decl_.size(); i++)
    if (vcd_decl_[i].second == tap) return (int)i;
  return -1;
}

void Robot::set_profile(bool on) {
  profile_on_ = on;
  prof_sensor_ = prof_world_ = prof_py_ = 0;
  for (auto& b : boards_) b->prof_s = 0;
}

std::map<std::string, double> Robot::profile() const {
  std::map<std::string, double> m;
  for (auto& b : boards_) m[b->name + " firmware"] = b->prof_s;
  if (!sensors_.empty()) m["sensor"] = prof_sensor_;
  if (!worlds_.empty()) m["world"] = prof_world_;
  if (!py_parts_.empty()) m["python parts"] = prof_py_;
  return m;
}

int Robot::board_index(const std::string& name) const {
  for (size_t i = 0; i < boards_.size(); i++)
    if (boards_[i]->name == name) return (int)i;
  return -1;
}

void Robot::finish() {
  if (finished_) return;
  auto part_of = [&](const std::string& n, DestKind* kind) -> int {
    for (size_t i = 0; i < spike_lines_.size(); i++)
      if (spike_lines_[i]->name == n) return *kind = D_SPIKE, (int)i;
    for (size_t i = 0; i < uarts_.size(); i++)
      if (uarts_[i]->name == n) return *kind = D_UART, (int)i;
    for (size_t i = 0; i < motors_.size(); i++)
      if (motors_[i]->name == n) return *kind = D_MOTORS, (int)i;
    for (size_t i = 0; i < sensors_.size(); i++)
      if (sensors_[i]->name == n) return *kind = D_SENSOR, (int)i;
    return -1;
  };
  for (size_t i = 0; i < vcd_decl_.size(); i++) {
    vcd_signals_.push_back(vcd_decl_[i].first);
    vcd_[vcd_decl_[i].first];
  }
  for (const auto& s : vcd_signals_) vcd_ptr_.push_back(&vcd_[s]);
  for (const auto& net : nets_) {
    auto [sp, sport] = split(net.first);
    auto [dp, dport] = split(net.second);
    std::string where = "net " + net.first + " -> " + net.second + ": ";
    int sb = board_index(sp), db = board_index(dp);
    int pin = -1, port = -1;
    if (sb >= 0) {
      Board& b = *boards_[sb];
      if (port_num(sport, "pin", &pin)) {
        DestKind k;
        int pi = part_of(dp, &k);
        if (pi < 0) throw std::invalid_argument(where + "no part named '" + dp + "'");
        if (k == D_SPIKE && dport == "in") {
          auto& s = *spike_lines_[pi];
          s.src = sb;
          s.src_pin = pin;
        } else if (k == D_MOTORS && dport == "in") {
          motors_[pi]->board = sb;
        } else if (k == D_SENSOR && dport == "trig") {
          auto& s = *sensors_[pi];
          s.board = sb;
          s.trig_pin = pin;
          b.watch.push_back(pin);
        } else {
          throw std::invalid_argument(where + "a pin cannot feed '" + net.second + "'");
        }
        b.pin_dests[pin].push_back(Dest{k, pi});
      } else if (port_num(sport, "uart", &port)) {
        DestKind k;
        int pi = -1;
        if (dp == "console") {
          k = D_CONSOLE;
        } else if (dp == "uart_sink") {
          k = D_SINK;
        } else {
          pi = part_of(dp, &k);
          if (pi < 0 || k != D_UART || dport != "in")
            throw std::invalid_argument(where + "a UART output feeds a UART channel's .in, console or uart_sink");
          uarts_[pi]->src = sb;
          uarts_[pi]->src_port = port;
        }
        if (!b.uart_dests.count(port)) b.uart_ports.push_back(port);
        b.uart_dests[port].push_back(Dest{k, pi});
      } else if (sport == "udp") {
        if (dp != "network") throw std::invalid_argument(where + "a board's udp goes to 'network'");
        b.udp_net = true;
      } else {
        throw std::invalid_argument(where + "unknown board port '" + sport + "' (pinN, uartN, udp)");
      }
      continue;
    }
    // motors into a world: resolved below
    bool to_world = false;
    for (auto& w : worlds_) to_world |= w->name == dp;
    if (to_world && dport == "motors") continue;
    // a part output into a board input
    if (db < 0) throw std::invalid_argument(where + "'" + dp + "' is not a board");
    DestKind k;
    int pi = part_of(sp, &k);
    if (pi < 0) {
      bool is_world = false;
      for (size_t i = 0; i < worlds_.size(); i++) is_world |= worlds_[i]->name == sp;
      throw std::invalid_argument(where + (is_world ? "a world has no outputs" : "no part named '" + sp + "'"));
    }
    if (k == D_SPIKE && sport == "out" && port_num(dport, "pin", &pin)) {
      spike_lines_[pi]->dst = db;
      spike_lines_[pi]->dst_pin = pin;
      boards_[db]->inbound_spike_lines.push_back(pi);
    } else if (k == D_UART && sport == "out" && port_num(dport, "uart", &port)) {
      uarts_[pi]->dst = db;
      uarts_[pi]->dst_port = port;
    } else if (k == D_SENSOR && sport == "echo" && port_num(dport, "pin", &pin)) {
      sensors_[pi]->echo_pin = pin;
    } else {
      throw std::invalid_argument(where + "cannot connect '" + sport + "' to '" + dport + "'");
    }
  }
  // motors drive a world: "<motors>.out" -> "<world>.motors"
  for (const auto& net : nets_) {
    auto [sp, sport] = split(net.first);
    auto [dp, dport] = split(net.second);
    for (size_t m = 0; m < motors_.size(); m++) {
      if (motors_[m]->name != sp || sport != "out") continue;
      for (size_t w = 0; w < worlds_.size(); w++)
        if (worlds_[w]->name == dp && dport == "motors") {
          motors_[m]->world = (int)w;
          worlds_[w]->ref_board = motors_[m]->board;
        }
    }
  }
  for (auto& p : py_parts_) {
    for (const auto& l : p->listen) {
      auto [bp, bport] = split(l);
      int bi = board_index(bp), pin = -1;
      if (bi < 0 || !port_num(bport, "pin", &pin))
        throw std::invalid_argument("python part " + p->name + ": listens to 'board.pinN', got '" + l + "'");
      boards_[bi]->pin_dests[pin].push_back(Dest{D_PY, (int)(&p - &py_parts_[0])});
      // the board stops at each change of a listened pin, so the part sees
      // it at its instant and can answer before the board runs on (causality,
      // as for the HC-SR04's TRIG)
      boards_[bi]->watch.push_back(pin);
    }
  }
  // vcd taps: "board.pinN" (its level changes), "<spike line>.out", "<sensor>.echo"
  for (size_t i = 0; i < vcd_decl_.size(); i++) {
    auto [tp, tport] = split(vcd_decl_[i].second);
    int bi = board_index(tp), pin = -1;
    if (bi >= 0 && port_num(tport, "pin", &pin)) {
      boards_[bi]->pin_vcd[pin] = (int)i;
      continue;
    }
    bool found = false;
    for (auto& s : spike_lines_)
      if (s->name == tp && tport == "out") s->vcd = (int)i, found = true;
    for (auto& s : sensors_)
      if (s->name == tp && tport == "echo") s->vcd_echo = (int)i, found = true;
    if (!found) throw std::invalid_argument("vcd signal " + vcd_decl_[i].first + ": unknown tap '" +
                                            vcd_decl_[i].second + "'");
  }
  for (auto& s : spike_lines_)
    if (s->src < 0 || s->dst < 0) throw std::invalid_argument("spike line " + s->name + " is not connected");
  for (auto& u : uarts_)
    if (u->src < 0 || u->dst < 0) throw std::invalid_argument("UART channel " + u->name + " is not connected");
  for (auto& s : sensors_)
    if (s->board < 0 || s->echo_pin < 0) throw std::invalid_argument("sensor " + s->name + " is not connected");
  for (auto& b : boards_)
    for (int pin : b->watch) b->api->set_watch(pin, 1);
  std::stable_sort(events_.begin(), events_.end(), [](const Event& a, const Event& b) { return a.t_s < b.t_s; });
  finished_ = true;
}

// ----------------------------------------------------------------- trace
void Robot::trace(int64_t t, int32_t kind, const uint8_t* data, size_t len) {
  if (!trace_on_) return;
  TraceRecord r;
  r.t = t;
  r.kind = kind;
  r.len = (uint8_t)std::min<size_t>(len, 8);
  memset(r.data, 0, 8);
  memcpy(r.data, data, r.len);
  r.quantum_end = quantum_end_;
  trace_.push_back(r);
}

void Robot::trace_datagram(int64_t t, int32_t kind, const uint8_t* data, size_t len) {
  if (!trace_on_) return;
  rtod::Datagram m;
  uint8_t rec[8];
  if (rtod::decode_datagram(data, len, &m) == rtod::DGRAM_OK) {
    rec[0] = m.type;
    rec[1] = (uint8_t)(m.seq & 0xFF);
    rec[2] = (uint8_t)(m.seq >> 8);
    size_t n = std::min<size_t>(trace_payload_len(m.type, m.len), 5);
    memcpy(rec + 3, m.payload, n);
    trace(t, kind, rec, 3 + n);
  } else {
    rec[0] = 0xFF;
    size_t n = std::min<size_t>(len, 7);
    memcpy(rec + 1, data, n);
    trace(t, kind, rec, 1 + n);
  }
}

void Robot::vcd_edge(int idx, int64_t t, int level) {
  if (idx >= 0) vcd_ptr_[idx]->push_back({t, level});
}

std::vector<TraceRecord> Robot::take_trace() {
  std::vector<TraceRecord> out;
  out.swap(trace_);
  return out;
}

std::string Robot::take_console() {
  std::string s;
  s.swap(console_);
  return s;
}

std::string Robot::take_uart_sink() {
  std::string s;
  s.swap(uart_sink_);
  return s;
}

std::vector<std::pair<double, double>> Robot::take_path() {
  std::vector<std::pair<double, double>> p;
  p.swap(path_);
  return p;
}

// ----------------------------------------------------------------- routing
void Robot::route_pins(Board& b, const RtodPinEvent* ev, size_t n) {
  for (size_t i = 0; i < n; i++) {
    const RtodPinEvent& e = ev[i];
    auto vit = b.pin_vcd.find(e.pin);
    auto it = b.pin_dests.find(e.pin);
    if (it == b.pin_dests.end()) {
      if (vit != b.pin_vcd.end() && e.kind == 0) vcd_edge(vit->second, e.t, e.value);
      continue;
    }
    for (const Dest& d : it->second) {
      switch (d.kind) {
        case D_SPIKE:
          if (e.kind == 0) {
            spike_lines_[d.index]->in.push_back(Edge{e.t, e.value});
            spike_lines_[d.index]->got = true;
          }
          break;
        case D_SENSOR:
          if (e.kind == 0) sensors_[d.index]->batch.push_back(Edge{e.t, e.value});
          break;
        case D_MOTORS: {
          MotorsPart& m = *motors_[d.index];
          m.batch.push_back(PinEvent{e.t, e.pin, e.kind, e.value});
          m.tracker.feed(e.t, e.pin, e.kind, e.value);
          break;
        }
        case D_PY:
          {
            ProfTimer pt(prof(prof_py_));
            py_parts_[d.index]->part->on_pin(b.name, e.pin, e.t, e.value);
          }
          break;
        default:
          break;
      }
    }
    if (vit != b.pin_vcd.end() && e.kind == 0) vcd_edge(vit->second, e.t, e.value);
  }
  // the world takes the motor commands before a sensor asks it for a pose
  for (auto& mp : motors_) {
    MotorsPart& m = *mp;
    if (m.batch.empty()) continue;
    if (m.world >= 0) {
      ProfTimer pt(prof(prof_world_));
      worlds_[m.world]->robot->on_pin_events(m.batch);
    }
    m.batch.clear();
  }
  for (auto& sp : sensors_) {
    SensorPart& s = *sp;
    if (s.batch.empty()) continue;
    Board& sb = *boards_[s.board];
    edge_buf_.clear();
    {
      ProfTimer pt(prof(prof_sensor_));
      if (s.replay)
        s.replay->on_trig_edges(s.batch.data(), s.batch.size(), edge_buf_);
      else
        s.model.on_trig_edges(s.batch.data(), s.batch.size(), edge_buf_);
    }
    s.batch.clear();
    const int64_t no_echo_ns = s.replay ? s.replay->no_echo_ns() : s.model.no_echo_ns();
    for (const Edge& e : edge_buf_) {
      sb.api->drive_pin(s.echo_pin, e.t, e.level);
      vcd_edge(s.vcd_echo, e.t, e.level);
      if (e.level) {
        s.have_rise = true;
        s.rise = e.t;
      } else if (s.have_rise) {
        int64_t width = e.t - s.rise;
        uint8_t rec[6];
        put_u32(rec, (uint64_t)(width / 1000));
        rec[4] = width >= no_echo_ns ? 1 : 0;
        rec[5] = (uint8_t)s.trace_index;
        trace(e.t, TK_SENSOR, rec, s.trace_index > 0 ? 6 : 5);
        s.have_rise = false;
      }
    }
  }
  apply_py_drives();
}

void Robot::apply_py_drives() {
  ProfTimer pt(py_parts_.empty() ? nullptr : prof(prof_py_));
  for (auto& p : py_parts_) {
    for (const PyPart::Drive& d : p->part->take_drives()) {
      if (d.board < 0 || d.board >= (int)boards_.size())
        throw std::invalid_argument("python part " + p->name + ": drive of board index " + std::to_string(d.board) +
                                    " (the robot has " + std::to_string(boards_.size()) + " boards)");
      boards_[d.board]->api->drive_pin(d.pin, d.t, d.level);
    }
  }
}

void Robot::after_run(Board& b, std::vector<OutDatagram>& out) {
  int mask = b.api->pending_outputs();
  int me = -1;
  for (size_t i = 0; i < boards_.size(); i++)
    if (boards_[i].get() == &b) me = (int)i;
  if (b.udp_net && (mask & 0x100)) {
    int64_t t;
    uint16_t sport, dport;
    uint32_t dip;
    uint8_t buf[2048];
    size_t len;
    while (b.api->udp_take_one(&t, &sport, &dip, &dport, buf, sizeof(buf), &len)) {
      (void)sport;   // the network sees the board's address (the scheduler's convention)
      out.push_back(OutDatagram{t, b.ip, b.udp_port, dip, dport, std::string((const char*)buf, len)});
      trace_datagram(t, TK_UDP_UP, buf, len);
    }
  } else if (mask & 0x100) {
    int64_t t;
    uint16_t sport, dport;
    uint32_t dip;
    uint8_t buf[8];
    size_t len;
    while (b.api->udp_take_one(&t, &sport, &dip, &dport, buf, sizeof(buf), &len)) {
    }
  }
  const int64_t now = b.api->now();
  for (auto& sp : spike_lines_) {
    SpikeLinePart& s = *sp;
    if (s.src != me || !(s.got || s.line.has_pending())) continue;
    edge_buf_.clear();
    s.line.carry(s.in.data(), s.in.size(), now, edge_buf_);
    s.in.clear();
    s.got = false;
    Board& dst = *boards_[s.dst];
    for (const Edge& e : edge_buf_) {
      dst.api->drive_pin(s.dst_pin, e.t, e.level);
      vcd_edge(s.vcd, e.t, e.level);
      if (e.level) {
        s.have_rise = true;
        s.rise = e.t;
      } else if (s.have_rise) {
        uint8_t rec[4];
        put_u32(rec, (uint64_t)(e.t - s.rise));
        if (s.trace_pulses) trace(s.rise, TK_SPIKE_PULSE, rec, 4);
        s.have_rise = false;
      }
    }
  }
  for (int port : b.uart_ports) {
    if (!(mask & (2 << port))) continue;
    bytes_buf_.clear();
    size_t k;
    while ((k = b.api->uart_take_tx(port, -1, tx_buf_.data(), tx_buf_.size())) > 0) {
      for (size_t i = 0; i < k; i++) bytes_buf_.push_back(TimedByte{tx_buf_[i].t, tx_buf_[i].b});
      if (k < tx_buf_.size()) break;
    }
    for (const Dest& d : b.uart_dests[port]) {
      if (d.kind == D_UART) {
        UartPart& u = *uarts_[d.index];
        Board& dst = *boards_[u.dst];
        std::vector<TimedByte>& rx = rx_buf_;
        rx.clear();
        u.ch.carry(bytes_buf_.data(), bytes_buf_.size(), (int64_t)b.api->uart_baud(port),
                   (int64_t)dst.api->uart_baud(u.dst_port), now, rx);
        if (!rx.empty()) {
          // a board earlier in the order runs each quantum before these
          // bytes are made: a byte due by the quantum's end reaches it then
          // (its late clamp). When a run ends inside the quantum, the same:
          // a run in pieces equals one run
          const bool ran_first = u.dst < me && quantum_end_ < grid_end_;
          std::vector<RtodTxByte>& inj = inj_buf_;
          inj.resize(rx.size());
          for (size_t i = 0; i < rx.size(); i++)
            inj[i] = RtodTxByte{ran_first && rx[i].t < grid_end_ ? grid_end_ : rx[i].t, rx[i].b};
          dst.api->uart_inject(u.dst_port, inj.data(), inj.size());
        }
        if (trace_on_) {
          for (const TimedByte& tb : bytes_buf_) {
            u.dec.push(tb.b);
            rtod::Message m;
            while (u.dec.poll(&m)) {
              uint8_t rec[8];
              rec[0] = m.type;
              rec[1] = (uint8_t)m.seq;
              size_t n = std::min<size_t>(trace_payload_len(m.type, m.len), 6);
              memcpy(rec + 2, m.payload, n);
              trace(tb.t, u.trace_kind, rec, 2 + n);
            }
          }
        }
      } else if (d.kind == D_CONSOLE) {
        if (console_on_)
          for (const TimedByte& tb : bytes_buf_) console_.push_back((char)tb.b);
      } else if (d.kind == D_SINK) {
        if (uart_sink_on_)
          for (const TimedByte& tb : bytes_buf_) uart_sink_.push_back((char)tb.b);
      }
    }
  }
  for (auto& mp : motors_) {
    MotorsPart& m = *mp;
    if (m.board != me || !m.tracker.pending()) continue;
    m.tracker.flush(now);
    const auto& ch = m.tracker.changes();
    while (m.traced < ch.size()) {
      SignedDuties sd = m.tracker.signed_duties();
      uint8_t rec[5];
      rec[0] = (uint8_t)motor_code(ch[m.traced].state);
      put_i16(rec + 1, (int)sd.left);
      put_i16(rec + 3, (int)sd.right);
      if (m.trace) trace(ch[m.traced].t_ns, TK_MOTOR, rec, 5);
      m.traced++;
    }
  }
}

void Robot::run_board(Board& b, int64_t t1, std::vector<OutDatagram>& out) {
  int64_t target = t1;
  for (int si : b.inbound_spike_lines) {
    SpikeLinePart& s = *spike_lines_[si];
    if (s.line.has_pending()) target = std::min(target, s.line.horizon_ns(boards_[s.src]->api->now()));
  }
  const RtodBoardApi* a = b.api;
  update_peek(b);
  int64_t now = a->now();
  while (now < target) {
    int stopped;
    {
      ProfTimer pt(prof(b.prof_s));
      stopped = a->run_until(target);
    }
    now = stopped ? a->now() : target;
    if (a->pending_outputs() & 1) {
      size_t k;
      while ((k = a->take_pin_events(pin_buf_.data(), pin_buf_.size())) > 0) {
        route_pins(b, pin_buf_.data(), k);
        if (k < pin_buf_.size()) break;
      }
    }
    if (!stopped) break;
  }
  if (a->pending_outputs() & 1) {   // outputs made before this step (none normally)
    size_t k;
    while ((k = a->take_pin_events(pin_buf_.data(), pin_buf_.size())) > 0) {
      route_pins(b, pin_buf_.data(), k);
      if (k < pin_buf_.size()) break;
    }
  }
  after_run(b, out);
}

void Robot::world_tick(WorldPart& w, int64_t ref_now) {
  ProfTimer pt(prof(prof_world_));
  DiffDrive& r = *w.robot;
  if (ref_now - r.t_ns() >= world_step_ns_) r.advance(ref_now);
  const auto& cs = r.collisions();
  while (w.collisions_traced < cs.size()) {
    const Collision& c = cs[w.collisions_traced];
    int idx = 0xFFFF;
    const auto& boxes = w.arena.boxes();
    for (size_t i = 0; i < boxes.size(); i++)
      if (boxes[i].name() == c.box) {
        idx = (int)i;
        break;
      }
    uint8_t rec[6];
    put_i16(rec, mm(c.x));
    put_i16(rec + 2, mm(c.y));
    rec[4] = (uint8_t)(idx & 0xFF);
    rec[5] = (uint8_t)(idx >> 8);
    trace(c.t_ns, TK_COLLISION, rec, 6);
    w.collisions_traced++;
  }
}

void Robot::sample_path(int64_t quantum_end) {
  if (path_every_ns_ <= 0 || worlds_.empty()) return;
  if (quantum_end % path_every_ns_ < quantum_ns_) {
    Pose p = worlds_[0]->robot->pose();
    path_.push_back({p.x, p.y});
  }
}

void Robot::step(int64_t t1, const std::vector<InDatagram>& in, std::vector<OutDatagram>& out) {
  if (!finished_) finish();
  steps_++;
  quantum_end_ = t1;
  grid_end_ = std::max(t1, (t_ / quantum_ns_ + 1) * quantum_ns_);
  while (next_event_ < events_.size() && events_[next_event_].t_s * 1e9 < (double)t1) {
    const Event& ev = events_[next_event_++];
    if (ev.board < 0) {
      uarts_[ev.uart]->ch.set_cut(!ev.up);
      uint8_t rec[2] = {(uint8_t)ev.link_id, (uint8_t)(ev.up ? 1 : 0)};
      trace((int64_t)(ev.t_s * 1e9), TK_LINK, rec, 2);
      continue;
    }
    boards_[ev.board]->api->wifi_set_link(ev.up ? 1 : 0);
    uint8_t b = ev.up ? 1 : 0;
    trace((int64_t)(ev.t_s * 1e9), TK_WIFI, &b, 1);
  }
  apply_py_drives();   // a Python part's timed drives (its next_activity() brought the scheduler here)
  Board* net_board = nullptr;
  for (auto& b : boards_)
    if (b->udp_net) net_board = b.get();
  if (!in.empty() && !net_board) throw std::logic_error("datagrams for a robot with no board on the network");
  for (const InDatagram& d : in) {
    net_board->api->udp_inject(d.t, d.src_ip, d.src_port, net_board->udp_port, (const uint8_t*)d.payload.data(),
                               d.payload.size());
    trace_datagram(d.t, TK_UDP_DOWN, (const uint8_t*)d.payload.data(), d.payload.size());
  }
  for (auto& b : boards_) run_board(*b, t1, out);
  for (auto& w : worlds_) {
    int64_t ref = w->ref_board >= 0 ? boards_[w->ref_board]->api->now() : t1;
    world_tick(*w, ref);
  }
  sample_path(t1);
  t_ = t1;
}

int64_t Robot::run_quanta(int64_t t_end, const std::vector<InDatagram>& in, size_t* used,
                          std::vector<OutDatagram>& out, HostBeats* beats, HostBeats* up) {
  if (!finished_) finish();
  size_t k = 0;
  std::vector<InDatagram> now;
  const bool receipts = up && up->receipts;
  while (t_ < t_end) {
    if (beats) {
      if (up) beats->order = up->order;   // the network's one push order, both legs
      // the host's ticks of this quantum come first
      if (receipts)
        beats->send_before(t_ + quantum_ns_, *up);
      else
        beats->send_before(t_ + quantum_ns_);
      if (up) up->order = beats->order;
    }
    if (receipts) {
      // the host's receipts at its ticks in this quantum; past the plan's end
      // the robot runs a network latency further, no more
      up->receive_before_tick((t_ + quantum_ns_ - 1) / 1000000 + 1);
      t_end = std::min(t_end, up->robot_stop_ns());
      if (t_ >= t_end) break;
    }
    // as the scheduler does quantum by quantum: over an idle stretch in one
    // move (up to the quantum of the next arrival), then the quantum in
    // which something happens, with the datagrams that arrive in it
    int64_t act = next_activity();
    if (k < in.size()) act = std::min(act, std::max(in[k].t, t_));
    if (beats) {
      if (beats->delivered < beats->flight.size()) act = std::min(act, std::max(beats->flight[beats->delivered].t, t_));
      act = std::min(act, beats->next_send());   // its quantum: sent at the loop's top
    }
    if (receipts) act = std::min(act, std::max(up->next_receipt_ns(), t_));   // its quantum: taken at the loop's top
    const int64_t J = std::min(std::max(t_, (act / quantum_ns_) * quantum_ns_), t_end);
    if (J > t_) {
      advance_idle(J);
      if (beats || receipts) continue;   // the heartbeats and receipts of the quantum reached first
    }
    if (t_ >= t_end) break;
    const int64_t q1 = std::min((t_ / quantum_ns_ + 1) * quantum_ns_, t_end);
    now.clear();
    if (!beats) {
      while (k < in.size() && in[k].t <= q1 - 1) now.push_back(in[k++]);
    } else {
      // arrival order; a tie goes to the caller's (sent before any heartbeat of the run)
      auto& f = beats->flight;
      size_t& h = beats->delivered;
      for (;;) {
        const bool a = k < in.size() && in[k].t <= q1 - 1;
        const bool b = h < f.size() && f[h].t <= q1 - 1;
        if (a && (!b || in[k].t <= f[h].t)) {
          now.push_back(in[k++]);
        } else if (b) {
          now.push_back(InDatagram{f[h].t, beats->src_ip, beats->src_port, f[h].payload});
          h++;
        } else {
          break;
        }
      }
    }
    const size_t o0 = out.size();
    step(q1, now, out);
    if (up && out.size() > o0 && up->sent == o0 && up->carries_quantum(q1)) {
      bool carried = true, neutral = true;
      for (size_t i = o0; i < out.size(); i++) {
        const OutDatagram& d = out[i];
        carried = carried && up->carries(d.src_ip, d.src_port, d.dst_ip, d.dst_port);
        neutral = neutral && up->neutral(d.payload);
      }
      if (carried) {
        for (size_t i = o0; i < out.size(); i++) up->send(out[i].t, out[i].payload);
        if (beats) beats->order = up->order;
        // the host only counts and records these (or its receipts follow
        // them: a ToF moves the plan's end): its sends stay as planned
        if ((neutral || receipts) && console_.empty() && uart_sink_.empty()) continue;
      }
    }
    // a datagram, console or UART-sink bytes go to the caller now (its
    // instant matters to the network and the sinks' readers); the up leg's
    // datagrams of earlier quanta are in the network already
    if (out.size() > o0 || !console_.empty() || !uart_sink_.empty()) break;
  }
  if (used) *used = k;
  return t_;
}

int64_t Robot::next_activity() const {
  int64_t a = INT64_MAX;
  if (next_event_ < events_.size()) {
    double e = events_[next_event_].t_s * 1e9;
    a = std::min(a, (int64_t)std::floor(e));
  }
  for (auto& b : boards_) a = std::min(a, b->api->idle_until());
  for (auto& s : spike_lines_)
    if (s->line.has_pending() || s->got) a = std::min(a, t_);
  for (auto& m : motors_)
    if (m->tracker.pending()) a = std::min(a, m->tracker.pending()->t_ns + MOTOR_SETTLE_NS + 1);
  for (auto& p : py_parts_) a = std::min(a, p->part->next_activity());
  return a < t_ ? t_ : a;
}

void Robot::advance_idle(int64_t t_to) {
  if (!finished_) finish();
  if (t_to <= t_) return;
  for (auto& b : boards_) {
    const RtodBoardApi* a = b->api;
    update_peek(*b);
    if (a->now() < t_to) {
      int stopped;
      {
        ProfTimer pt(prof(b->prof_s));
        stopped = a->run_until(t_to);
      }
      if (stopped != 0 || a->pending_outputs() != 0)
        throw std::logic_error("board " + b->name + " was active in a window the kernel took for idle (at " +
                               std::to_string(a->now()) + " ns): please report this");
    }
  }
  // the quantum ends in (t_, t_to]: the world's steps and the path samples
  // happen there in this order, as when the scheduler steps each quantum
  if (!worlds_.empty()) {
    for (int64_t e = (t_ / quantum_ns_ + 1) * quantum_ns_; e <= t_to; e += quantum_ns_) {
      quantum_end_ = e;
      for (auto& wp : worlds_) {
        DiffDrive& r = *wp->robot;
        if (e - r.t_ns() >= world_step_ns_) world_tick(*wp, e);
      }
      sample_path(e);
    }
  }
  t_ = t_to;
}

SpikeLine* Robot::spike_line(const std::string& n) {
  for (auto& s : spike_lines_)
    if (s->name == n) return &s->line;
  return nullptr;
}
UartChannel* Robot::uart(const std::string& n) {
  for (auto& s : uarts_)
    if (s->name == n) return &s->ch;
  return nullptr;
}
MotorTracker* Robot::motors(const std::string& n) {
  for (auto& s : motors_)
    if (s->name == n) return &s->tracker;
  return nullptr;
}
DiffDrive* Robot::world(const std::string& n) {
  for (auto& s : worlds_)
    if (s->name == n) return s->robot.get();
  return nullptr;
}
Arena* Robot::arena(const std::string& n) {
  for (auto& s : worlds_)
    if (s->name == n) return &s->arena;
  return nullptr;
}
HcSr04* Robot::sensor(const std::string& n) {
  for (auto& s : sensors_)
    if (s->name == n && !s->replay) return &s->model;
  return nullptr;
}
EchoReplay* Robot::echo_replay(const std::string& n) {
  for (auto& s : sensors_)
    if (s->name == n && s->replay) return s->replay.get();
  return nullptr;
}

// ----------------------------------------------------------------- bindings
namespace {

uint32_t ip_of(const std::string& s) {
  unsigned v[4];
  char tail;
  if (sscanf(s.c_str(), "%u.%u.%u.%u%c", &v[0], &v[1], &v[2], &v[3], &tail) != 4 || v[0] > 255 || v[1] > 255 ||
      v[2] > 255 || v[3] > 255)
    throw std::invalid_argument("bad IPv4 address '" + s + "'");
  return v[0] | (v[1] << 8) | (v[2] << 16) | (v[3] << 24);   // the boards' IPAddress layout
}

// [(t_ns, (ip, port), payload)] from Python
std::vector<InDatagram> in_datagrams(const py::list& udp_in) {
  std::vector<InDatagram> in;
  in.reserve(udp_in.size());
  for (auto item : udp_in) {
    auto t = item.cast<py::tuple>();
    auto src = t[1].cast<py::tuple>();
    in.push_back(InDatagram{t[0].cast<int64_t>(), ip_of(src[0].cast<std::string>()), src[1].cast<uint16_t>(),
                            t[2].cast<std::string>()});
  }
  return in;
}

std::string ip_str(uint32_t ip) {
  char b[20];
  snprintf(b, sizeof b, "%u.%u.%u.%u", ip & 255, (ip >> 8) & 255, (ip >> 16) & 255, (ip >> 24) & 255);
  return b;
}

// a Python object with on_pin(board, pin, t_ns, value), take_drives() ->
// [(board name or index, pin, t_ns, level)] and next_activity() -> t_ns | None
class PyObjectPart final : public PyPart {
 public:
  PyObjectPart(py::object o, const Robot* robot, std::string name)
      : o_(std::move(o)), robot_(robot), name_(std::move(name)) {}
  void on_pin(const std::string& board, int pin, int64_t t, int value) override {
    o_.attr("on_pin")(board, pin, t, value);
  }
  std::vector<Drive> take_drives() override {
    std::vector<Drive> out;
    for (auto item : o_.attr("take_drives")()) {
      auto t = item.cast<py::tuple>();
      if (t.size() != 4)
        throw std::invalid_argument("python part " + name_ + ": take_drives() items are (board, pin, t_ns, level)");
      int board = -1;
      if (py::isinstance<py::str>(t[0])) {
        const std::string bn = t[0].cast<std::string>();
        board = robot_->board_index(bn);
        if (board < 0) throw std::invalid_argument("python part " + name_ + ": no board '" + bn + "'");
      } else {
        board = t[0].cast<int>();
      }
      out.push_back(Drive{board, t[1].cast<int>(), t[2].cast<int64_t>(), t[3].cast<int>()});
    }
    return out;
  }
  int64_t next_activity() override {
    py::object r = o_.attr("next_activity")();
    return r.is_none() ? INT64_MAX : r.cast<int64_t>();
  }

 private:
  py::object o_;
  const Robot* robot_;
  std::string name_;
};

}  // namespace

void bind_robot(py::module_& m) {
  py::class_<Robot>(m, "Robot", "The robot as parts and nets (emu/kernel/robot.h).")
      .def(py::init([](py::list boards, int64_t quantum_ns, int64_t world_step_ns, int64_t path_every_ns) {
             std::vector<Robot::BoardDecl> v;
             for (auto item : boards) {
               auto t = item.cast<py::tuple>();   // (name, capsule, ip, udp_port)
               py::capsule cap = t[1].cast<py::capsule>();
               if (std::string(cap.name() ? cap.name() : "") != RTOD_BOARD_API_NAME)
                 throw std::invalid_argument("not a board API capsule");
               Robot::BoardDecl d;
               d.name = t[0].cast<std::string>();
               d.api = static_cast<const RtodBoardApi*>(cap.get_pointer());
               d.ip = ip_of(t[2].cast<std::string>());
               d.udp_port = t[3].cast<uint16_t>();
               v.push_back(d);
             }
             return std::make_unique<Robot>(std::move(v), quantum_ns, world_step_ns, path_every_ns);
           }),
           py::arg("boards"), py::arg("quantum_ns"), py::arg("world_step_ns"), py::arg("path_every_ns") = 0)
      .def("add_spike_line", &Robot::add_spike_line, py::arg("name"), py::arg("min_pulse_ns"),
           py::arg("trace") = true, py::return_value_policy::reference_internal)
      .def("add_uart", &Robot::add_uart, py::return_value_policy::reference_internal)
      .def(
          "add_motors",
          [](Robot& r, const std::string& name, int ld, int lp, int rd, int rp, int lf, int rf,
             bool trace) -> MotorTracker& { return r.add_motors(name, MotorPins{ld, lp, rd, rp, lf, rf}, trace); },
          py::arg("name"), py::arg("left_dir"), py::arg("left_pwm"), py::arg("right_dir"), py::arg("right_pwm"),
          py::arg("left_forward_level") = 1, py::arg("right_forward_level") = 1, py::arg("trace") = true,
          py::return_value_policy::reference_internal)
      .def(
          "add_world",
          [](Robot& r, const std::string& name, const Arena& arena, double x, double y, double heading,
             double wheel_base_m, double max_wheel_speed_mps, double radius_m, double sensor_offset_m, int ld,
             int lp, int rd, int rp, int lf, int rf) -> DiffDrive& {
            DiffDriveParams p;
            p.wheel_base_m = wheel_base_m;
            p.max_wheel_speed_mps = max_wheel_speed_mps;
            p.radius_m = radius_m;
            p.sensor_offset_m = sensor_offset_m;
            p.pins = WorldMotorPins{ld, lp, rd, rp, lf, rf};
            return r.add_world(name, arena, x, y, heading, p);
          },
          py::arg("name"), py::arg("arena"), py::arg("x"), py::arg("y"), py::arg("heading"),
          py::arg("wheel_base_m"), py::arg("max_wheel_speed_mps"), py::arg("radius_m"), py::arg("sensor_offset_m"),
          py::arg("left_dir"), py::arg("left_pwm"), py::arg("right_dir"), py::arg("right_pwm"),
          py::arg("left_forward_level") = 1, py::arg("right_forward_level") = 1,
          py::return_value_policy::reference_internal)
      .def("add_sensor", &Robot::add_sensor, py::return_value_policy::reference_internal)
      .def(
          "set_sensor_source_world",
          [](Robot& r, const std::string& sensor, const std::string& world, double cone_half_deg, int rays,
             double max_incidence_deg, double max_range_m, py::object mount) {
            if (mount.is_none())
              return r.set_sensor_source_world(sensor, world, cone_half_deg, rays, max_incidence_deg, max_range_m);
            auto t = mount.cast<std::tuple<double, double, double>>();   // (x, y, heading rad)
            Pose p{std::get<0>(t), std::get<1>(t), std::get<2>(t)};
            r.set_sensor_source_world(sensor, world, cone_half_deg, rays, max_incidence_deg, max_range_m, &p);
          },
          py::arg("sensor"), py::arg("world"), py::arg("cone_half_deg"), py::arg("rays"), py::arg("max_incidence_deg"),
          py::arg("max_range_m"), py::arg("mount") = py::none())
      .def("set_sensor_trace_index", &Robot::set_sensor_trace_index, py::arg("sensor"), py::arg("index"),
           "index > 0: the sensor's SENSOR trace records carry it as a 6th byte (0: today's 5 bytes)")
      .def("set_sensor_source_steps", &Robot::set_sensor_source_steps)
      .def("set_sensor_source_none", &Robot::set_sensor_source_none)
      .def("set_sensor_source_python",
           [](Robot& r, const std::string& sensor, py::object fn) {
             auto src = std::make_shared<PyCallableSource>(fn);
             r.set_sensor_source(sensor, src.get(), src);
           })
      .def(
          "add_echo_replay",
          [](Robot& r, const std::string& name, const std::vector<PingTuple>& pings,
             int64_t trig_tolerance_ns) -> EchoReplay& {
            return r.add_echo_replay(name, recorded_pings(pings), trig_tolerance_ns);
          },
          py::arg("name"), py::arg("pings"), py::arg("trig_tolerance_ns") = 0,
          py::return_value_policy::reference_internal,
          "A sensor answering each accepted trigger with the recorded echo of that ping index "
          "[(index, trig_fall_ns, delay_ns, width_ns)] (echo_replay.h); nets and trace as an HC-SR04's.")
      .def("add_py_part",
           [](Robot& r, const std::string& name, py::object part, const std::vector<std::string>& listen) {
             r.add_py_part(name, std::make_shared<PyObjectPart>(part, &r, name), listen);
           })
      .def("set_profile", &Robot::set_profile, py::arg("on"),
           "Time each part (boards' run_until, the sensors with their sources, the worlds, Python parts); "
           "costs a clock read per call.")
      .def("profile", &Robot::profile, "Seconds spent in each part since set_profile(True).")
      .def("connect", &Robot::connect)
      .def("add_vcd", &Robot::add_vcd)
      .def("add_event", &Robot::add_event)
      .def("add_uart_event", &Robot::add_uart_event)
      .def("set_trace", &Robot::set_trace)
      .def("set_console", &Robot::set_console)
      .def("set_uart_sink", &Robot::set_uart_sink)
      .def("set_peek", &Robot::set_peek)
      .def("finish", &Robot::finish)
      .def(
          "step",
          [](Robot& r, int64_t t1, py::list udp_in) {
            std::vector<InDatagram> in = in_datagrams(udp_in);
            std::vector<OutDatagram> out;
            r.step(t1, in, out);
            py::list res;
            for (const auto& d : out)
              res.append(py::make_tuple(d.t, py::make_tuple(ip_str(d.src_ip), d.src_port),
                                        py::make_tuple(ip_str(d.dst_ip), d.dst_port), py::bytes(d.payload)));
            return res;
          },
          py::arg("t1_ns"), py::arg("udp_in"),
          "One quantum up to t1_ns: udp_in [(t_ns, (ip, port), payload)] arrive at the networked board; "
          "returns its datagrams [(t_ns, src, dst, payload)].")
      .def(
          "run_quanta",
          [](Robot& r, int64_t t_end, py::list udp_in, HostBeats* beats, HostBeats* up) {
            std::vector<InDatagram> in = in_datagrams(udp_in);
            std::vector<OutDatagram> out;
            size_t used = 0;
            r.run_quanta(t_end, in, &used, out, beats, up);
            py::list res;
            for (const auto& d : out)
              res.append(py::make_tuple(d.t, py::make_tuple(ip_str(d.src_ip), d.src_port),
                                        py::make_tuple(ip_str(d.dst_ip), d.dst_port), py::bytes(d.payload)));
            return py::make_tuple(res, used);
          },
          py::arg("t_end_ns"), py::arg("udp_in"), py::arg("beats") = nullptr, py::arg("up") = nullptr,
          "Quanta up to t_end_ns, idle stretches in one move; udp_in [(t_ns, (ip, port), payload)]: every "
          "datagram arriving before t_end_ns, in arrival order, each delivered in its quantum as step() would; "
          "stops after the first quantum that sends a datagram or console/sink bytes. Returns (those "
          "datagrams, how many of udp_in were delivered). beats (HostBeats): the host's heartbeats sent and "
          "delivered during the run. up (HostBeats expect()ed as the robot's leg): the robot's datagrams to the "
          "host sent into the network (the first up.sent of those returned), the run going on past the neutral "
          "ones.")
      .def("next_activity", &Robot::next_activity)
      .def("advance_idle", &Robot::advance_idle)
      .def_property_readonly("t_ns", &Robot::t_ns)
      .def_property_readonly("steps", &Robot::steps, "Quanta stepped so far (not moved over as idle).")
      .def("take_trace",
           [](Robot& r) {
             py::list out;
             for (const auto& rec : r.take_trace())
               out.append(py::make_tuple(rec.t, rec.kind, py::bytes((const char*)rec.data, rec.len), rec.quantum_end));
             return out;
           })
      .def("take_console", [](Robot& r) { return py::bytes(r.take_console()); })
      .def("take_uart_sink", [](Robot& r) { return py::bytes(r.take_uart_sink()); })
      .def("vcd", &Robot::vcd)
      .def("take_path", &Robot::take_path)
      .def("spike_line", &Robot::spike_line, py::return_value_policy::reference_internal)
      .def("uart", &Robot::uart, py::return_value_policy::reference_internal)
      .def("motors", &Robot::motors, py::return_value_policy::reference_internal)
      .def("world", &Robot::world, py::return_value_policy::reference_internal)
      .def("arena", &Robot::arena, py::return_value_policy::reference_internal)
      .def("sensor", &Robot::sensor, py::return_value_policy::reference_internal)
      .def("echo_replay", &Robot::echo_replay, py::return_value_policy::reference_internal);
}

}  // namespace kernel
}  // namespace rtod
