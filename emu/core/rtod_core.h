// rtod_core.h - internal state of the rig's native Arduino core.
//
// Not part of the Arduino API: only the core's own sources include this.
// One translation unit set (core + one sketch) = one board = one Python
// extension module; all board state lives in the single global `rtod::g`.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include <deque>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace rtod {

#if defined(RTOD_BOARD_ROMEO)
constexpr int kNumPins = 20;    // D0..D13, A0..A5 = 14..19
constexpr int kNumUarts = 1;
constexpr bool kAvr = true;
constexpr const char* kBoardName = "ROMEO";
#elif defined(RTOD_BOARD_HUZZAH32)
constexpr int kNumPins = 40;    // GPIO0..GPIO39
constexpr int kNumUarts = 3;
constexpr bool kAvr = false;
constexpr const char* kBoardName = "HUZZAH32";
#else
#error "rtod core: define RTOD_BOARD_ROMEO or RTOD_BOARD_HUZZAH32"
#endif

constexpr uint64_t kNever = ~(uint64_t)0;

// The core's own global objects (Serial, WiFi, SPI, the libraries' models)
// are constructed when the module loads, right after the board `g` (101);
// the firmware's global constructors run later, on the board at power-on
// (ctors.cpp), and may use them.
#define RTOD_CORE_OBJECT __attribute__((init_priority(102)))

// Core state outside the board `g` that the fast-forward does not compare
// (ff.cpp): like `g`, every change of it during a loop() pass comes after a
// mutate() in that pass (so a pass that changes it is not idle, and a probe
// stops before the change). A reboot still restores it with the firmware's
// memory (esp32/restart.cpp). Only writable objects (one section).
#define RTOD_CORE_STATE __attribute__((section("rtod_core_state")))
// The core's state that is neither compared nor restored (the board `g`,
// the fiber contexts, the probe's jump buffer, the libraries' models): in
// one section of its own, so that what the fast-forward compares is a few
// large regions, not one per gap between them (each region is a memcmp call
// in every compare).
#define RTOD_CORE_PRIVATE __attribute__((section("rtod_core_private")))

// Thrown by the core when the firmware does something the chip would not
// survive (e.g. delay() inside an ISR). Caught at the top of the fiber and
// turned into a Python RuntimeError by run_until().
struct FirmwareError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// ------------------------------------------------------------------ costs
// X(name, ROMEO default ns, HUZZAH32 default ns). ROMEO: the AVR ELF's cycles
// at 16 MHz under simavr (tools/bench/avr_profile.py; 1 cycle = 62.5 ns,
// a CALL's 4 cycles included), calibrated against it by `rtod conformance`;
// where each number comes from: emu/core/README.md and docs/fidelity.md.
// The rows after `print` are the ROMEO timing model (timing.cpp); they are 0
// on the HUZZAH32, whose timing they do not change.
#define RTOD_COSTS(X)              \
  X(digital_write, 3563, 400)      \
  X(digital_write_lead, 2875, 0)   \
  X(digital_read, 4000, 400)       \
  X(pin_mode, 4125, 1000)          \
  X(analog_write, 7250, 2000)      \
  X(analog_read, 112000, 20000)    \
  X(millis, 1188, 100)             \
  X(micros, 2938, 200)             \
  X(delay, 1000, 200)              \
  X(delay_us, 625, 100)            \
  X(pulse_in, 3750, 1000)          \
  X(attach_interrupt, 4000, 5000)  \
  X(irq_toggle, 63, 50)            \
  X(isr_entry, 12313, 2000)        \
  X(loop, 18125, 200)              \
  X(yield, 1000, 200)              \
  X(serial_begin, 7500, 10000)     \
  X(serial_available, 1313, 300)   \
  X(serial_read, 1938, 300)        \
  X(serial_write, 6938, 300)       \
  X(serial_misc, 1438, 300)        \
  X(print, 2000, 200)              \
  X(wifi_call, 0, 5000)            \
  X(udp_call, 0, 5000)             \
  X(udp_io, 0, 300)                \
  X(boot, 245061, 0)               \
  X(timer0_start, 241686, 0)       \
  X(timer0_isr, 6250, 0)           \
  X(uart_rx_isr, 4938, 0)          \
  X(uart_tx_isr, 7875, 0)          \
  X(pulse_in_exit, 6125, 0)        \
  X(pulse_in_offset, 1000, 0)      \
  X(link_frame, 15000, 0)          \
  X(link_crc_byte, 6938, 0)          \
  X(sketch_spike, 5313, 0)

enum CostId {
#define RTOD_X(n, a, e) C_##n,
  RTOD_COSTS(RTOD_X)
#undef RTOD_X
  C_COUNT
};

// ------------------------------------------------------------------- pins
// Rig pin-mode codes (pin events of kind 2, pin_state): board independent.
enum RigMode : uint8_t { RM_INPUT = 0, RM_OUTPUT = 1, RM_INPUT_PULLUP = 2, RM_INPUT_PULLDOWN = 3 };
enum EventKind { K_LEVEL = 0, K_PWM = 1, K_MODE = 2 };

struct Pin {
  uint8_t mode = RM_INPUT;
  uint8_t out = 0;          // output latch
  uint8_t pwm = 0;          // PWM duty 0..255 (valid while pwm_on)
  bool pwm_on = false;
  bool driven = false;      // an external edge has been applied
  uint8_t ext = 0;          // externally driven level
  uint16_t analog = 0;      // value analogRead returns
  bool watch = false;
  uint64_t last_edge_t = 0;        // instant of the last input level change
  uint64_t last_edge_isr_ns = 0;   // g.isr_ns_total at that instant
};

struct Irq {
  void (*fn)() = nullptr;
  int mode = 0;             // RIG edge: 1 rising, 2 falling, 3 change
  bool pending = false;
  void (*fn_arg)(void*) = nullptr;   // arduino-esp32 attachInterruptArg: called instead of fn, with arg
  void* arg = nullptr;
};

struct PinEvent {
  uint64_t t;
  int pin, kind, value;
};

// A firmware decision's inputs, reported by the sketch's observation hook
// (firmware/romeo_ble/observe.h, rtod_observe below; nothing on the AVR).
struct Observation {
  uint64_t t;
  uint32_t point, a, b, c;
};

struct TxByte {
  uint64_t t;   // end of stop bit
  uint8_t b;
};

struct Uart {
  uint32_t baud = 0;        // 0 = not begun
  uint32_t bits = 10;       // bits per frame (start + data + parity + stop)
  uint64_t byte_ns = 0;
  size_t rx_size = 0;       // nominal buffer size (reported)
  size_t rx_cap = 0;        // bytes it can hold
  size_t tx_size = 0;
  size_t tx_cap = 0;
  std::deque<uint8_t> rx;
  std::deque<uint64_t> tx_start;   // start instants of bytes still waiting in the buffer
  uint64_t line_free = 0;          // end of the last committed byte
  std::vector<TxByte> tx_log;      // taken by uart_take_tx
  uint64_t rx_overflows = 0, rx_bytes = 0, rx_dropped_closed = 0;
  uint64_t tx_bytes = 0, tx_dropped = 0, tx_blocked = 0, tx_blocked_ns = 0;
  bool loopback = false;            // HUZZAH32 uart_internal_loopback: TX bytes arrive on RX
};

struct UdpDatagram {   // one UDP datagram in the emulated WiFi stack (rtod::Datagram is the link codec's)
  uint64_t t = 0;
  uint32_t ip = 0;          // src ip (rx) / dst ip (tx), IPAddress layout
  uint16_t sport = 0, dport = 0;
  std::vector<uint8_t> data;
};

struct UdpSock {
  uint16_t port = 0;
  bool bound = false;
  std::deque<UdpDatagram> q;
};

struct Wifi {
  int mode = 0;             // 0 off, 1 STA, 2 AP, 3 AP+STA
  bool link = false;        // radio link (station associated / AP reachable)
  bool ap_on = false;
  std::string ap_ssid, sta_ssid;
  uint32_t ap_ip = 0, sta_ip = 0, sta_ip_cfg = 0;
  bool sta_wanted = false;  // begin()/reconnect() requested a connection
  bool need_reconnect = false;
  bool auto_reconnect = true;
  int down_status = 6;      // WL_DISCONNECTED
  uint64_t begin_calls = 0, softap_calls = 0, reconnect_calls = 0, disconnect_calls = 0;
  uint64_t udp_tx = 0, udp_tx_dropped = 0, udp_rx = 0, udp_rx_no_socket = 0, udp_rx_link_down = 0,
           udp_rx_overflows = 0;
  size_t udp_rx_queue = 6;  // datagrams queued per socket (ESP-IDF CONFIG_LWIP_UDP_RECVMBOX_SIZE)
  std::vector<UdpSock*> socks;
  std::vector<UdpDatagram> tx_log;
  uint16_t next_ephemeral = 49152;
};

enum EvType { EV_EDGE = 0, EV_UART = 1, EV_UDP = 2, EV_CALL = 3 };
struct Event {
  int type = 0;
  int a = 0, b = 0;         // EDGE: pin, level; UART: port, byte; CALL: fn's arguments
  UdpDatagram dg;              // UDP
  void (*fn)(int, int) = nullptr;   // CALL: a board timer (library_state.h schedule_call)
};

struct Stats {
  uint64_t steps = 0, resumes = 0, yields = 0, isr_calls = 0, isr_deferred = 0, isr_merged = 0;
  uint64_t late_edges = 0, late_uart = 0, late_udp = 0, api_calls = 0, loops = 0, events = 0;
  uint64_t watch_stops = 0, bad_pin_calls = 0;
};

// Exact idle-pass fast-forward (ff.cpp, emu/core/README.md). A loop() pass is
// idle when it changes nothing observable: no mutate() (outputs, inputs
// consumed, core state, heap, rand), the sketch's writable memory equal at
// its start and end, interrupts as they were. After such a pass the core
// skips the following passes up to the next instant anything can change
// (the next input event, the run_until horizon), and verifies the skip by
// running the last skipped pass speculatively (a probe that aborts at the
// first mutation, with the memory restored); a failed probe bisects for the
// first non-idle pass.
struct FastForward {
  bool enabled = true;
  bool probing = false;
  bool abort_pending = false;    // a probe asked to abort (kept if firmware swallowed the throw)
  bool in_fiber = false;         // the firmware fiber is running
  uint64_t mut = 0;              // observable changes so far
  uint64_t epoch = 0;            // changes of inputs made from Python (drive_analog, set_costs, ...)
  uint64_t hash = 0;             // running hash of the call sequence (costs charged)
  // the pass in progress (p_bg: background ISR time at its start: passes are compared in CPU time)
  uint64_t p_start = 0, p_mut = 0, p_epoch = 0, p_hash = 0, p_api = 0, p_bg = 0;
  uint64_t p_rx = 0;   // UART bytes received by the pass's start (all ports)
  bool p_irq = true, p_snap = false;
  // the previous clean pass (candidate signature)
  bool prev_clean = false, want_snap = false;
  uint64_t prev_hash = 0, prev_dur = 0;
  // the sketch's writable memory: regions and a snapshot of them
  std::vector<std::pair<uint8_t*, size_t>> regions;
  std::vector<uint8_t> snap;
  // the whole writable memory of the firmware and the core objects outside
  // `g` (what a reboot restores: regions plus the RTOD_CORE_STATE section)
  std::vector<std::pair<uint8_t*, size_t>> image_regions;
  bool regions_ready = false;
  // the snapshot equals the memory as it stands (a verified idle pass just
  // ended, its probes restored or matched it) while mut and epoch are these:
  // the next pass's snapshot is that one, without a copy
  bool snap_fresh = false;
  uint64_t snap_mut = 0, snap_epoch = 0;
  // the verified idle window: every pass starting at win_t0 + i * win_d that
  // ends by win_end is idle (given no input before it); passes after a
  // skip continue in it without new probes while nothing changed
  bool win_valid = false;
  uint64_t win_t0 = 0, win_d = 0, win_h = 0, win_end = 0, win_mut = 0, win_epoch = 0, win_bg0 = 0;
  // how far beyond the horizon a window may be verified (the kernel sets it
  // to what it can use: the end of the run); 0: up to the horizon only
  uint64_t peek_until = 0;
  // while suspended inside a blocking wait or a charge: the instant it ends
  // (the firmware does nothing observable before it but react to inputs)
  uint64_t blocked_until = 0;
  // where windows of a signature ended last time (ff.cpp first_busy): the
  // offset from the window's start and the instant of the busy pass, and the
  // time from the busy pass before (0: none); whether the last window whose
  // guess was early was idle to its end
  static const int kPred = 8;
  uint64_t pred_key[kPred] = {}, pred_off[kPred] = {}, pred_at[kPred] = {}, pred_period[kPred] = {};
  bool pred_used[kPred] = {}, pred_cut[kPred] = {};
  bool pred_by_off[kPred] = {};   // the offset guess, not the instant's, met the last busy pass

  int pred_next = 0;
  // counters (Board.stats())
  uint64_t skipped = 0, attempts = 0, probes = 0, probe_fails = 0, verified = 0, window_hits = 0;
  uint64_t snapshots = 0, snaps_deferred = 0;
};

// The instant before which this board does nothing observable, given no new
// input (the end of its verified idle window), or its current time.
uint64_t ff_idle_until();

// Background ISRs of the ROMEO timing model (timing.cpp): interrupt handlers
// of the AVR core that run no sketch code but take CPU time from it: timer0
// overflow every 1.024 ms (millis/micros), USART RX complete (one per byte
// received), USART data register empty (one per byte the core's TX ring
// moves into UDR0). Each runs at its instant when interrupts are enabled and
// no ISR runs, else as soon as they are (then in vector order).
struct BgIsrs {
  bool on = false;                 // ROMEO: timer0 and the UART ISRs are modelled
  uint64_t t0_start = 0;           // timer0 counts from here (init() in the AVR core's main)
  uint64_t t0_next = kNever;       // next timer0 overflow not yet taken
  uint64_t t0_taken = 0;           // overflows taken (millis() counts them, as timer0_millis)
  std::vector<uint64_t> udre;      // UDRE ISR instants, ascending; those before udre_head are done
  size_t udre_head = 0;
  int pend_t0 = 0, pend_rx = 0, pend_udre = 0;   // deferred: interrupts masked or inside an ISR
  uint64_t ns_total = 0;           // CPU time they took
  uint64_t t0_isrs = 0, rx_isrs = 0, udre_isrs = 0;
};

struct Board {
  uint64_t now = 0;
  uint64_t horizon = 0;
  uint64_t next_event_t = kNever;
  uint64_t next_wake_t = kNever;   // min(next input event, next background ISR): the charge fast path
  uint64_t costs[C_COUNT];
  bool irq_enabled = true;
  bool in_isr = false;
  int npending = 0;
  uint64_t isr_ns_total = 0;       // time in ISRs, finished ones (pulseIn's AVR loop does not count it)
  uint64_t isr_t0 = 0;             // start of the ISR in progress (in_isr)
  BgIsrs bg;
  Pin pins[kNumPins];
  Irq irqs[kNumPins];
  Uart uarts[kNumUarts];
  Wifi wifi;
  std::map<std::pair<uint64_t, uint64_t>, Event> events;
  uint64_t event_seq = 0;
  std::vector<PinEvent> pin_events;
  std::vector<Observation> observations;   // take_observations()
  Stats st;
  FastForward ff;
  // rand()/random() of this board's libc (wrap.cpp): per board, so two
  // boards in one process never share a sequence
  uint64_t rand_next = 1, random_next = 1;
  // fiber
  bool started = false, crashed = false, watch_hit = false;
  std::string crash_msg;
  Board();
};

extern Board g;

// ------------------------------------------------------------ time & fiber
void esp_random_seed(uint64_t seed);   // the HUZZAH32 esp_random stream (esp_random.cpp; no-op elsewhere)
void charge_slow(uint64_t remaining);
void apply_next_event();
void update_wake();   // next_wake_t after next_event_t or the background ISRs changed
void bg_due();        // run (or defer) the background ISRs due at now (timing.cpp)
// the clock reached next_wake_t: the input event due, else the background ISRs due
inline void wake() {
  if (g.next_event_t <= g.now) apply_next_event();
  else bg_due();
}
void suspend();
// fast-forward hooks around each loop() pass (ff.cpp)
void ff_pass_begin();
void ff_pass_end();

[[noreturn]] void probe_abort();

// ------------------------------------------------- containment (guard.cpp)
void guard_enter();                            // run_until, before it switches into the fiber
bool guard_take_fault(std::string& msg);       // after: the fault that ended the fiber, if any
[[noreturn]] void guard_crash(const char* msg);   // end the fiber now with this message (abort(), assert())
[[noreturn]] void fiber_escape();              // core.cpp
const void* fiber_guard_begin();               // the fiber stack's guard page(s)
size_t fiber_guard_size();
size_t fiber_stack_size();
const char* image_name();                      // module.cpp: the firmware image of this module
void run_global_constructors();                // ctors.cpp: the firmware's, on the fiber at power-on
#if defined(RTOD_BOARD_HUZZAH32)
void power_on_image();                         // esp32/restart.cpp: keep the memory at power-on
[[noreturn]] void fiber_restart();             // core.cpp: start the fiber again (ESP.restart)
const std::vector<std::pair<uint8_t*, size_t>>& firmware_memory();   // ff.cpp
#endif

// Something observable is about to change (an output, an input consumed,
// core or heap state): the pass is not idle; a fast-forward probe stops
// here, before the change happens.
inline void mutate() {
  if (g.ff.probing) probe_abort();
  g.ff.mut++;
}

// Advance the clock by `c` ns of firmware work (extended by any ISR that runs
// meanwhile), applying queued inputs whose instant is crossed and pausing at
// the run_until horizon.
inline void charge_ns(uint64_t c) {
  Board& b = g;
  b.st.api_calls++;
  b.ff.hash = (b.ff.hash ^ c) * 0x100000001b3ull;
  uint64_t target = b.now + c;
  if (target < b.next_wake_t && target <= b.horizon) {
    b.now = target;
    return;
  }
  charge_slow(c);
}
inline void charge(CostId id) { charge_ns(g.costs[id]); }

// Block in virtual time until pred() holds or `deadline` (absolute) passes.
// Inputs are applied (and ISRs run) at their instants meanwhile. Returns
// true if pred() became true, false on timeout.
template <class P>
bool wait_alone(uint64_t deadline, P pred);
#if defined(RTOD_BOARD_HUZZAH32)
// FreeRTOS tasks (esp32/tasks.cpp): once the sketch created one, a blocking
// wait of a task lets the others run (each task is a fiber of this board)
extern bool tasks_on;
bool task_wait(uint64_t deadline, bool (*pred)(void*), void* ctx);
void task_yield();
#endif
template <class P>
bool wait_until(uint64_t deadline, P pred) {
#if defined(RTOD_BOARD_HUZZAH32)
  if (tasks_on && !g.in_isr) {
    if (pred()) return true;
    if (g.now >= deadline) return false;
    return task_wait(deadline, [](void* p) { return (bool)(*(P*)p)(); }, &pred);
  }
#endif
  return wait_alone(deadline, pred);
}
// the board's one thread of firmware waits (no other task to run meanwhile)
template <class P>
bool wait_alone(uint64_t deadline, P pred) {
  Board& b = g;
  for (;;) {
    if (pred()) return true;
    if (b.now >= deadline) return false;
    uint64_t te = b.next_wake_t;
    if (te <= deadline && te <= b.horizon) {
      if (te > b.now) b.now = te;
      wake();
      continue;
    }
    if (b.horizon < deadline) {
      b.now = b.horizon;
      b.ff.blocked_until = deadline;   // nothing happens before this but inputs (ff_idle_until)
      suspend();
      b.ff.blocked_until = 0;
      continue;
    }
    b.now = deadline;
  }
}

// ------------------------------------------------- ROMEO timing model (timing.cpp)
void bg_start();                  // at power-on: timer0's schedule (ROMEO)
void bg_service();                // run deferred ones, interrupts permitting
void bg_udre_at(uint64_t t);      // the core's TX ring will move a byte into UDR0 at t
void bg_rx();                     // a byte arrived: the RX complete ISR, now
uint64_t isr_ns_now();            // isr_ns_total including the ISR in progress
uint64_t avr_millis(uint64_t t);  // millis()/micros() of the ROMEO (timer0 from t0_start)
uint64_t avr_micros(uint64_t t);
// The fast-forward's time map: the CPU time of firmware passes (background
// ISR time excluded) and where it ends in virtual time.
struct BgCursor {
  uint64_t t0_next;
  size_t udre_i;
};
BgCursor bg_cursor();                                      // the state now
BgCursor bg_cursor_at(uint64_t t);                         // at a pass boundary t >= now
uint64_t bg_advance(BgCursor& c, uint64_t t, uint64_t cpu, uint64_t* bg_ns);   // end of cpu ns from t
uint64_t bg_passes_by(const BgCursor& c, uint64_t t, uint64_t d, uint64_t limit);   // passes of d ending by limit
void bg_commit(uint64_t t_to, const BgCursor& c, uint64_t bg_ns);   // move there (ff commit)
// An image's own calibration on top of its board's defaults (timing.cpp)
void apply_image_costs(const char* image);

// ------------------------------------------------------------------ pins
int pin_level(int pin);   // what digitalRead sees
void log_pin(int pin, int kind, int value);
void service_irqs();
// pending interrupts of other sources than pins (avr_regs.cpp: timer1), run by service_irqs
extern void (*vector_service)();
void run_handler(void (*fn)());   // run fn as an ISR now (isr_entry charged, interrupts masked)

// ------------------------------------------------------------------ uart
void uart_configure(int port, size_t rx_size, size_t rx_cap, size_t tx_size, size_t tx_cap);
void uart_begin(int port, uint32_t baud, uint32_t bits);
void uart_end(int port);
int uart_available(int port);
int uart_read(int port);
int uart_peek(int port);
size_t uart_write(int port, uint8_t c);
int uart_available_for_write(int port);
void uart_flush(int port);
size_t uart_set_rx_size(int port, size_t n);
size_t uart_set_tx_size(int port, size_t n);
void serial_events_begun(int port, uint32_t baud);   // HUZZAH32: onReceive's FIFO threshold (esp32/serial_events.cpp)

// ------------------------------------------------------------------ helpers
uint32_t parse_ip(const char* s, bool* ok);
std::string ip_to_string(uint32_t ip);

}  // namespace rtod
