// robot.h - the robot as parts and nets: boards, the models between and
// around them, and the kernel that moves them through virtual time.
//
// A robot is a declaration (built from a scenario by emu/rtod_emu/robot.py):
//   boards  the firmware boards, in the order they run within a quantum;
//   parts   spike lines, UART channels, HC-SR04 sensors (or recorded
//           echoes in their place), motor trackers, arena worlds, Python
//           parts (a user's model);
//   nets    "src.port" -> "dst.port": what a board's pin, UART or UDP
//           output feeds, and which board input a part's output drives.
// The kernel knows part *types*, never the robot's wiring: a second sensor,
// a bumper switch (a Python part) or a third board is a declaration.
//
// Time moves in quanta [t, t1) of the lockstep scheduler (cosim.py,
// docs/emulator.md). step(t1) is one quantum with the scheduler's exact
// semantics: each board runs to t1 in turn (stopping at changes of pins that
// feed a sensor, so its echo is scheduled at once) and its outputs cross the
// nets at their instants; an output into a board that already ran this
// quantum reaches it at its next step (the one approximation: the Romeo's
// UART bytes reach the HUZZAH32 at most one quantum late). next_activity()
// is the earliest instant at which anything in the robot can happen (the
// boards' verified idle windows and queued inputs, the parts' timers);
// advance_idle(t) moves everything to t when nothing happens before it:
// that is how the scheduler runs to the next event instead of stepping
// every quantum, with the same result.
#pragma once

#include <stdint.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "board_api.h"
#include "channels.h"
#include "echo_replay.h"
#include "hcsr04.h"
#include "kernel.h"
#include "motors.h"
#include "world.h"

namespace rtod {
namespace kernel {

// One event-trace record (firmware/rtod_link/python/rtod_link/trace.py: Kind values, <= 8 bytes).
struct TraceRecord {
  int64_t t;
  int32_t kind;
  uint8_t len;
  uint8_t data[8];
  int64_t quantum_end;   // the quantum that produced it (for merging with the host's records)
};

enum TraceKind : int32_t {   // firmware/rtod_link/python/rtod_link/trace.py Kind
  TK_UART_UP = 0x101,
  TK_UART_DOWN = 0x102,
  TK_UDP_UP = 0x111,
  TK_UDP_DOWN = 0x112,
  TK_SPIKE_PULSE = 0x121,
  TK_MOTOR = 0x131,
  TK_SENSOR = 0x141,
  TK_COLLISION = 0x161,
  TK_WIFI = 0x171,
  TK_LINK = 0x172,   // one direction of a link cut / restored: link id, up (trace.py LINK_IDS)
};

struct InDatagram {
  int64_t t;
  uint32_t src_ip;
  uint16_t src_port;
  std::string payload;
};

struct OutDatagram {
  int64_t t;
  uint32_t src_ip;
  uint16_t src_port;
  uint32_t dst_ip;
  uint16_t dst_port;
  std::string payload;
};

// A part whose model is written in Python (robot.cpp): it listens to board
// pins and drives board pins (e.g. a bumper switch, a second sensor).
class HostBeats;

class PyPart {
 public:
  virtual ~PyPart() {}
  // level events (t, value) of one listened pin -> edges to drive
  // (board index, pin, t, level)
  struct Drive {
    int board, pin;
    int64_t t;
    int level;
  };
  virtual void on_pin(const std::string& board, int pin, int64_t t, int value) = 0;
  virtual std::vector<Drive> take_drives() = 0;
  virtual int64_t next_activity() = 0;   // INT64_MAX: none
};

class Robot {
 public:
  struct BoardDecl {
    std::string name;
    const RtodBoardApi* api;
    uint32_t ip = 0;           // address on the network, for a board with a UDP net
    uint16_t udp_port = 0;
  };

  Robot(std::vector<BoardDecl> boards, int64_t quantum_ns, int64_t world_step_ns, int64_t path_every_ns);
  ~Robot();
  Robot(const Robot&) = delete;
  Robot& operator=(const Robot&) = delete;

  // ---- declaration (then finish())
  SpikeLine& add_spike_line(const std::string& name, int64_t min_pulse_ns, bool trace_pulses = true);
  UartChannel& add_uart(const std::string& name, double drop, double flip, uint64_t seed, int32_t trace_kind);
  MotorTracker& add_motors(const std::string& name, const MotorPins& pins, bool trace);
  DiffDrive& add_world(const std::string& name, Arena arena, double x, double y, double heading,
                       const DiffDriveParams& params);
  // the sensor's distance source is set with set_sensor_source_* below
  HcSr04& add_sensor(const std::string& name, double temperature_c, double noise_std_us, double echo_delay_us,
                     double max_range_m, uint64_t seed);
  // mount: the sensor's place on the robot (x forward, y left, m; heading,
  // rad), SonarArenaSource::set_mount; null: the world's sensor_offset_m ahead
  void set_sensor_source_world(const std::string& sensor, const std::string& world, double cone_half_deg,
                               int rays, double max_incidence_deg, double max_range_m,
                               const Pose* mount = nullptr);
  // index > 0: the sensor's SENSOR trace records carry it as a 6th byte
  // (which of a robot's HC-SR04s pinged; 0, the default: 5 bytes, as ever)
  void set_sensor_trace_index(const std::string& sensor, int index);
  void set_sensor_source_steps(const std::string& sensor, std::vector<StepsProfileSource::Point> points);
  void set_sensor_source_none(const std::string& sensor);
  void set_sensor_source(const std::string& sensor, DistanceSource* source, std::shared_ptr<void> owner);
  // a sensor whose echoes are recorded ones (echo_replay.h): ports as an
  // HC-SR04's (trig, echo), the same SENSOR trace records
  EchoReplay& add_echo_replay(const std::string& name, std::vector<RecordedPing> pings, int64_t trig_tolerance_ns);
  void add_py_part(const std::string& name, std::shared_ptr<PyPart> part, const std::vector<std::string>& listen);
  void connect(const std::string& src, const std::string& dst);
  void add_vcd(const std::string& signal, const std::string& tap);
  void add_event(double t_s, bool up, const std::string& board);
  // A UART part's wire cut (up = false) or restored at t_s; traced as
  // TK_LINK with link_id.
  void add_uart_event(double t_s, bool up, const std::string& uart, int link_id);
  void set_trace(bool on) { trace_on_ = on; }
  void set_console(bool on) { console_on_ = on; }
  void set_uart_sink(bool on) { uart_sink_on_ = on; }
  void set_peek(int64_t t);
  void finish();   // resolve the nets, set the watches, apply the events at t = 0
  int board_index(const std::string& name) const;   // -1: no such board
  void set_profile(bool on);                         // per-part time accounting (off by default)
  std::map<std::string, double> profile() const;     // seconds per part since set_profile(true)

  // ---- running
  void step(int64_t t1, const std::vector<InDatagram>& in, std::vector<OutDatagram>& out);
  // quanta up to t_end, idle stretches in one move; `in` are the datagrams
  // that arrive before t_end (in arrival order: the caller knows them all),
  // each handed to the networked board in the quantum it arrives in, as
  // step() would be given it; stops after the first quantum in which a
  // datagram or console/sink bytes leave. Returns the time reached; *used:
  // how many of `in` were delivered (the rest arrive after it).
  // With `beats`, the host's heartbeats are sent into the network at their
  // instants during the run (before the quantum's own datagrams, as the
  // scheduler's host ticks run first) and delivered in the quanta they
  // arrive in, merged with `in` by (arrival, push order) (host_beats.h).
  // With `up` (a HostBeats expect()ed as the robot's leg), the datagrams a
  // quantum sends to the host are sent into the network by `up` at the
  // quantum's end (after the quantum's heartbeats, before the next's: the
  // scheduler's order) when it carries them all, and the run goes on past
  // them when they are all neutral for the host (host_beats.h); the first
  // up->sent of `out` are the ones it sent.
  int64_t run_quanta(int64_t t_end, const std::vector<InDatagram>& in, size_t* used, std::vector<OutDatagram>& out,
                     HostBeats* beats = nullptr, HostBeats* up = nullptr);
  int64_t next_activity() const;
  void advance_idle(int64_t t_to);
  int64_t t_ns() const { return t_; }
  int64_t steps() const { return steps_; }

  // ---- observation
  std::vector<TraceRecord> take_trace();
  std::string take_console();
  std::string take_uart_sink();
  const std::map<std::string, std::vector<std::pair<int64_t, int>>>& vcd() const { return vcd_; }
  std::vector<std::pair<double, double>> take_path();

  SpikeLine* spike_line(const std::string& name);
  UartChannel* uart(const std::string& name);
  MotorTracker* motors(const std::string& name);
  DiffDrive* world(const std::string& name);
  Arena* arena(const std::string& name);
  HcSr04* sensor(const std::string& name);
  EchoReplay* echo_replay(const std::string& name);

  struct Board;
  struct SpikeLinePart;
  struct UartPart;
  struct MotorsPart;
  struct WorldPart;
  struct SensorPart;
  struct PyPartRef;

 private:
  Board& board(const std::string& name);
  int vcd_index(const std::string& tap) const;
  void trace(int64_t t, int32_t kind, const uint8_t* data, size_t len);
  void trace_datagram(int64_t t, int32_t kind, const uint8_t* data, size_t len);
  void vcd_edge(int idx, int64_t t, int level);
  void route_pins(Board& b, const RtodPinEvent* ev, size_t n);
  void run_board(Board& b, int64_t t1, std::vector<OutDatagram>& out);
  int board_index_of(const Board& b) const;
  int64_t board_peek(int me) const;
  void update_peek(Board& b);
  void after_run(Board& b, std::vector<OutDatagram>& out);
  void world_tick(WorldPart& w, int64_t ref_now);
  void sample_path(int64_t quantum_end);
  void apply_py_drives();

  std::vector<std::unique_ptr<Board>> boards_;
  std::vector<std::unique_ptr<SpikeLinePart>> spike_lines_;
  std::vector<std::unique_ptr<UartPart>> uarts_;
  std::vector<std::unique_ptr<MotorsPart>> motors_;
  std::vector<std::unique_ptr<WorldPart>> worlds_;
  std::vector<std::unique_ptr<SensorPart>> sensors_;
  std::vector<std::unique_ptr<PyPartRef>> py_parts_;
  std::vector<std::pair<std::string, std::string>> nets_;
  std::vector<std::pair<std::string, std::string>> vcd_decl_;   // (signal, tap)
  std::vector<std::string> vcd_signals_;
  struct Event {
    double t_s;
    bool up;
    int board;          // wifi: the board; -1: a UART part's wire
    int uart = -1;
    int link_id = 0;
  };
  std::vector<Event> events_;
  size_t next_event_ = 0;
  int64_t quantum_ns_, world_step_ns_, path_every_ns_;
  int64_t t_ = 0;
  int64_t quantum_end_ = 0;
  int64_t grid_end_ = 0;   // end of the quantum grid cell the step is in (>= quantum_end_)
  int64_t steps_ = 0;
  // how far beyond its horizon a board may verify an idle window (set_peek;
  // 0: to the horizon only), and per board what it was last given
  // (run_board bounds it by the UART senders that ran before it)
  int64_t peek_ = 0;
  std::vector<int64_t> board_peek_;
  bool trace_on_ = true, console_on_ = false, uart_sink_on_ = false, finished_ = false;
  bool profile_on_ = false;
  double prof_sensor_ = 0, prof_world_ = 0, prof_py_ = 0;
  double* prof(double& acc) { return profile_on_ ? &acc : nullptr; }
  std::vector<TraceRecord> trace_;
  std::string console_, uart_sink_;
  std::map<std::string, std::vector<std::pair<int64_t, int>>> vcd_;
  std::vector<std::vector<std::pair<int64_t, int>>*> vcd_ptr_;
  std::vector<std::pair<double, double>> path_;
  std::vector<RtodPinEvent> pin_buf_;
  std::vector<RtodTxByte> tx_buf_;
  std::vector<TimedByte> bytes_buf_;
  std::vector<TimedByte> rx_buf_;      // after_run: a UART part's received characters
  std::vector<RtodTxByte> inj_buf_;    // ... as the receiving board's inputs
  std::vector<Edge> edge_buf_;
};

}  // namespace kernel
}  // namespace rtod
