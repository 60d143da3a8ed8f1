// core.cpp - virtual time, the firmware fiber, pins, interrupts and the UART
// line model of the rig's native Arduino core.
#include <errno.h>
#include <sys/mman.h>
#include <ucontext.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>

#include "Arduino.h"
#include "library_state.h"
#include "rtod_core.h"

// the sketch's serialEvent handlers, if it defines them (weak: fiber_main)
void serialEvent() __attribute__((weak, visibility("hidden")));
#if defined(RTOD_BOARD_HUZZAH32)
void serialEvent1() __attribute__((weak, visibility("hidden")));
void serialEvent2() __attribute__((weak, visibility("hidden")));
#endif

namespace rtod {

// Constructed before the sketch's globals (whose constructors may touch it).
Board g __attribute__((init_priority(101))) RTOD_CORE_PRIVATE;
void (*vector_service)() = nullptr;

static const uint64_t kDefaultCosts[C_COUNT] = {
#if defined(RTOD_BOARD_ROMEO)
#define RTOD_X(n, a, e) a,
#else
#define RTOD_X(n, a, e) e,
#endif
    RTOD_COSTS(RTOD_X)
#undef RTOD_X
};

Board::Board() {
  for (int i = 0; i < C_COUNT; i++) costs[i] = kDefaultCosts[i];
#if defined(RTOD_BOARD_ROMEO)
  uarts[0].rx_size = 64;
  uarts[0].rx_cap = 63;   // AVR ring buffer: one slot always empty
  uarts[0].tx_size = 64;
  uarts[0].tx_cap = 64;   // 63 in the ring + UDR
#else
  for (int p = 0; p < kNumUarts; p++) {
    uarts[p].rx_size = uarts[p].rx_cap = 256;
    uarts[p].tx_size = uarts[p].tx_cap = 128;
  }
  wifi.ap_ip = parse_ip("192.168.4.1", nullptr);
  wifi.sta_ip_cfg = parse_ip("192.168.1.50", nullptr);
#endif
}

// ------------------------------------------------------------------ fiber
// The switch between run_until (the Python thread's stack) and the fiber.
// x86-64: a switch of the callee-saved registers and the stack pointer
// (rtod_fiber_switch below), without the signal mask: glibc's swapcontext
// saves and sets it with a system call on every switch, two per run_until,
// which cost more than the rest of a short step (bench_firmware: 868 per
// simulated 10 s). Nothing in the core changes the signal mask on the fiber;
// the one way out of a signal handler (fiber_escape, guard.cpp) unblocks its
// signal first. Elsewhere: ucontext, as before.
static void* fiber_stack RTOD_CORE_PRIVATE = nullptr;
static const size_t kStackSize = 512 * 1024;
static const size_t kGuard = 64 * 1024;
static void fiber_main();

#if defined(__x86_64__)
// rtod_fiber_switch(save, to): push the callee-saved registers, MXCSR and the
// x87 control word, store the stack pointer in *save, load `to` and pop the
// same from there (a stack another switch saved, or fiber_start_frame's). No
// unwind info: no exception crosses it (the fiber catches its own), and a
// stack that changes midway has none a debugger could use.
extern "C" void rtod_fiber_switch(void** save, void* to);
asm(R"(
  .text
  .p2align 4
  .hidden rtod_fiber_switch
  .type rtod_fiber_switch, @function
rtod_fiber_switch:
  pushq %rbp
  pushq %rbx
  pushq %r12
  pushq %r13
  pushq %r14
  pushq %r15
  subq $8, %rsp
  stmxcsr (%rsp)
  fnstcw 4(%rsp)
  movq %rsp, (%rdi)
  movq %rsi, %rsp
  ldmxcsr (%rsp)
  fldcw 4(%rsp)
  addq $8, %rsp
  popq %r15
  popq %r14
  popq %r13
  popq %r12
  popq %rbx
  popq %rbp
  ret
  .size rtod_fiber_switch, .-rtod_fiber_switch
)");

static void* main_sp RTOD_CORE_PRIVATE = nullptr;    // run_until's side while the fiber runs
static void* fiber_sp RTOD_CORE_PRIVATE = nullptr;   // the fiber's while run_until has it suspended
static void* dead_sp RTOD_CORE_PRIVATE = nullptr;    // where a fiber left for good saves its stack pointer

[[noreturn]] static void fiber_entry() {
  fiber_main();
  __builtin_unreachable();
}

// the fiber's first frame at the top of its stack: what rtod_fiber_switch pops
// (the FP control state as it is now, as makecontext would inherit it), then
// fiber_entry entered as if called (the stack 16-byte aligned at the call)
static void* fiber_start_frame() {
  uintptr_t top = ((uintptr_t)fiber_stack + kGuard + kStackSize) & ~(uintptr_t)15;
  void** sp = (void**)top;
  *--sp = nullptr;                    // fiber_entry's return address: it never returns
  *--sp = (void*)&fiber_entry;
  for (int i = 0; i < 6; i++) *--sp = nullptr;   // rbp rbx r12 r13 r14 r15
  uint32_t fp[2];
  __asm__ volatile("stmxcsr %0\n\tfnstcw %1" : "=m"(fp[0]), "=m"(*(uint16_t*)&fp[1]));
  fp[1] &= 0xffff;
  *--sp = nullptr;
  memcpy((void*)sp, fp, sizeof fp);
  return (void*)sp;
}

static void fiber_init() { fiber_sp = fiber_start_frame(); }
static inline void switch_to_fiber() { rtod_fiber_switch(&main_sp, fiber_sp); }
static inline void switch_to_main() { rtod_fiber_switch(&fiber_sp, main_sp); }
[[noreturn]] static void leave_fiber() {
  rtod_fiber_switch(&dead_sp, main_sp);
  __builtin_unreachable();
}
static void fiber_exclude_switch(std::vector<std::pair<const void*, size_t>>& out) {
  out.push_back({&main_sp, sizeof(main_sp)});
  out.push_back({&fiber_sp, sizeof(fiber_sp)});
  out.push_back({&dead_sp, sizeof(dead_sp)});
}
#else
static ucontext_t main_ctx RTOD_CORE_PRIVATE, fiber_ctx RTOD_CORE_PRIVATE;

static void fiber_init() {
  getcontext(&fiber_ctx);
  fiber_ctx.uc_stack.ss_sp = (char*)fiber_stack + kGuard;
  fiber_ctx.uc_stack.ss_size = kStackSize;
  fiber_ctx.uc_link = nullptr;
  makecontext(&fiber_ctx, fiber_main, 0);
}
static inline void switch_to_fiber() { swapcontext(&main_ctx, &fiber_ctx); }
static inline void switch_to_main() { swapcontext(&fiber_ctx, &main_ctx); }
[[noreturn]] static void leave_fiber() {
  setcontext(&main_ctx);
  __builtin_unreachable();
}
static void fiber_exclude_switch(std::vector<std::pair<const void*, size_t>>& out) {
  out.push_back({&main_ctx, sizeof(main_ctx)});
  out.push_back({&fiber_ctx, sizeof(fiber_ctx)});
}
#endif

void suspend() {
  if (g.ff.probing) probe_abort();   // a probe never leaves the window it was given
  g.st.yields++;
  g.ff.in_fiber = false;
  switch_to_main();
  g.ff.in_fiber = true;
  g.st.resumes++;
}

// leave the fiber for good (a fault, a hang, abort(): guard.cpp), back
// into run_until as if the fiber had switched back (from a signal handler:
// its signal unblocked first, guard.cpp)
[[noreturn]] void fiber_escape() {
  g.ff.in_fiber = false;
  leave_fiber();
}
const void* fiber_guard_begin() { return fiber_stack; }
size_t fiber_guard_size() { return kGuard; }
size_t fiber_stack_size() { return kStackSize; }

#if defined(RTOD_BOARD_HUZZAH32)
// ESP.restart()'s fresh context (fiber_restart): set up anew at each
// restart, after the memory is restored (esp32/restart.cpp), and no state
// of the sketch: outside the compared (and restored) memory, which it would
// otherwise add 968 bytes to
static ucontext_t restart_ctx RTOD_CORE_PRIVATE;
#endif

// what the fast-forward's memory comparison must not look at (ff.cpp)
void fiber_exclusions(std::vector<std::pair<const void*, size_t>>& out) {
  fiber_exclude_switch(out);
#if defined(RTOD_BOARD_HUZZAH32)
  out.push_back({&restart_ctx, sizeof(restart_ctx)});
#endif
  out.push_back({&fiber_stack, sizeof(fiber_stack)});
  out.push_back({&lib, sizeof(lib)});   // the libraries' models (library_state.h)
}

// serialEvent(): a sketch may define it; the core's main loop calls it after
// each loop() while its port has bytes waiting, as the AVR core's main()
// (serialEventRun) and arduino-esp32's loopTask do. Weak, so a sketch
// without one costs nothing here.
static void serial_event_run() {
  if (serialEvent && Serial.available()) serialEvent();
#if defined(RTOD_BOARD_HUZZAH32)
  if (serialEvent1 && Serial1.available()) serialEvent1();
  if (serialEvent2 && Serial2.available()) serialEvent2();
#endif
}

static bool has_serial_event() {
#if defined(RTOD_BOARD_HUZZAH32)
  return serialEvent || serialEvent1 || serialEvent2;
#else
  return serialEvent;
#endif
}

// The main loop, instantiated without the serialEvent check for a sketch
// that has none: its passes cost what they did before serialEvent existed.
template <bool kSerialEvents>
[[noreturn]] static void main_loop() {
  for (;;) {
    ff_pass_begin();
    loop();
    if (kSerialEvents) serial_event_run();
#if defined(RTOD_BOARD_HUZZAH32)
    if (tasks_on) task_yield();   // loopTask's pass ends: equal-priority tasks get their turn
#endif
    g.st.loops++;
    charge(C_loop);
    ff_pass_end();
  }
}

static void fiber_main() {
  try {
#if defined(RTOD_BOARD_HUZZAH32)
    power_on_image();   // the memory a reboot restores (esp32/restart.cpp)
#endif
    run_global_constructors();   // the C runtime's, before init() (ctors.cpp)
    bg_start();
    if (g.costs[C_boot]) charge(C_boot);   // the C runtime and init() before setup() (ROMEO)
    setup();
    if (has_serial_event())
      main_loop<true>();
    else
      main_loop<false>();
  } catch (const std::exception& e) {
    g.crash_msg = e.what();
  } catch (...) {
    g.crash_msg = "unknown C++ exception";
  }
  g.crashed = true;
  for (;;) switch_to_main();
}

#if defined(RTOD_BOARD_HUZZAH32)
// ESP.restart(): the firmware starts again on a fresh fiber stack (the old
// frames, of whichever task called it, are abandoned)
[[noreturn]] void fiber_restart() {
  ucontext_t& fresh = restart_ctx;
  getcontext(&fresh);
  fresh.uc_stack.ss_sp = (char*)fiber_stack + kGuard;
  fresh.uc_stack.ss_size = kStackSize;
  fresh.uc_link = nullptr;
  makecontext(&fresh, fiber_main, 0);
  setcontext(&fresh);
  __builtin_unreachable();
}
#endif

static std::string crash_text() {
  char buf[64];
  snprintf(buf, sizeof(buf), "%.6f", (double)g.now / 1e9);
  return std::string("firmware image ") + image_name() + " (" + kBoardName + ", native core) crashed at t=" + buf +
         " s (virtual): " + g.crash_msg;
}

int run_until(uint64_t t) {
  if (g.crashed) throw std::runtime_error(crash_text());
  g.st.steps++;
  if (t <= g.now) return 0;
  if (!g.started) {
    size_t total = kStackSize + kGuard;
    void* mem = mmap(nullptr, total, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (mem == MAP_FAILED) throw std::runtime_error("rtod: cannot allocate the firmware stack");
    mprotect(mem, kGuard, PROT_NONE);   // stack grows down into the guard: SIGSEGV, not corruption
    fiber_stack = mem;
    fiber_init();
    g.started = true;
  }
  g.horizon = t;
  g.watch_hit = false;
  guard_enter();
  g.ff.in_fiber = true;
  switch_to_fiber();
  g.ff.in_fiber = false;
  if (guard_take_fault(g.crash_msg)) g.crashed = true;
  if (g.crashed) throw std::runtime_error(crash_text());
  return g.watch_hit ? 1 : 0;
}

// ------------------------------------------------------------------ time
void charge_slow(uint64_t remaining) {
  Board& b = g;
  for (;;) {
    uint64_t target = b.now + remaining;
    uint64_t te = b.next_wake_t;
    if (te <= target && te <= b.horizon) {
      uint64_t t = te > b.now ? te : b.now;
      remaining = target - t;
      b.now = t;
      wake();   // an input (its ISR) or a background ISR: it extends this charge
      continue;
    }
    if (b.horizon < target) {
      remaining = target - b.horizon;
      b.now = b.horizon;
      b.ff.blocked_until = target;
      suspend();
      b.ff.blocked_until = 0;
      continue;
    }
    b.now = target;
    return;
  }
}

static void update_next_event() {
  g.next_event_t = g.events.empty() ? kNever : g.events.begin()->first.first;
  update_wake();
}

void push_event(uint64_t t, Event&& e) {
  g.events.emplace(std::make_pair(t, g.event_seq++), std::move(e));
  update_next_event();
}

// ------------------------------------------------------------------ pins
static bool pullup(const Pin& p) { return p.mode == RM_INPUT_PULLUP; }

int pin_level(int pin) {
  const Pin& p = g.pins[pin];
  if (p.mode == RM_OUTPUT) return p.out;
  if (p.driven) return p.ext;
  return pullup(p) ? 1 : 0;
}

void log_pin(int pin, int kind, int value) { g.pin_events.push_back(PinEvent{g.now, pin, kind, value}); }   // after mutate()

// The sketch's observation hook (firmware/romeo_ble/observe.h): charges no
// time. A fast-forward probe stops here (mutate), so a probe never records;
// the hook sits in passes that change the sketch's state anyway (a ping, a
// maxHits push), so no pass becomes non-idle because of it.
extern "C" void rtod_observe(uint8_t point, uint32_t a, uint32_t b, uint32_t c) {
  mutate();
  g.observations.push_back(Observation{g.now, point, a, b, c});
}

static void run_isr(int pin) {
  Board& b = g;
  Irq& q = b.irqs[pin];
  if (!q.fn) return;
  mutate();
  b.st.isr_calls++;
  b.in_isr = true;
  b.isr_t0 = b.now;
  uint64_t t0 = b.now;
  charge(C_isr_entry);
  if (q.fn_arg) q.fn_arg(q.arg);
  else q.fn();
  b.isr_ns_total += b.now - t0;
  b.in_isr = false;
  b.irq_enabled = true;   // RETI
}

// an interrupt handler that is not a pin's (AVR vectors, ESP32 timers): as run_isr
void run_handler(void (*fn)()) {
  Board& b = g;
  mutate();
  b.st.isr_calls++;
  b.in_isr = true;
  b.isr_t0 = b.now;
  uint64_t t0 = b.now;
  charge(C_isr_entry);
  fn();
  b.isr_ns_total += b.now - t0;
  b.in_isr = false;
  b.irq_enabled = true;   // RETI
}

void service_irqs() {
  Board& b = g;
  while (b.npending > 0 && b.irq_enabled && !b.in_isr) {
    // lowest pin first (INT0 before INT1 on the AVR)
    for (int i = 0; i < kNumPins; i++) {
      if (b.irqs[i].pending) {
        b.irqs[i].pending = false;
        b.npending--;
        run_isr(i);
        break;
      }
    }
  }
  if (vector_service && b.irq_enabled && !b.in_isr) vector_service();   // timer1 (avr_regs.cpp)
  if (b.bg.on && b.npending == 0) bg_service();   // then the core's own ISRs (timing.cpp)
}

static void apply_edge(int pin, int level) {
  Board& b = g;
  Pin& p = b.pins[pin];
  int old = pin_level(pin);
  int old_in = p.driven ? p.ext : (pullup(p) ? 1 : 0);
  p.driven = true;
  p.ext = (uint8_t)(level ? 1 : 0);
  if (p.ext == old_in) return;
  p.last_edge_t = b.now;
  p.last_edge_isr_ns = isr_ns_now();
  if (p.mode == RM_OUTPUT) return;   // an output pin does not see the external driver
  (void)old;
  if (lib.edge_hook) lib.edge_hook(pin, p.ext);   // SoftwareSerial's receiver (library_state.h)
  Irq& q = b.irqs[pin];
  if (!q.fn) return;
  bool rising = p.ext == 1;
  bool fire = (q.mode == 3) || (q.mode == 1 && rising) || (q.mode == 2 && !rising);
  if (!fire) return;
  if (b.irq_enabled && !b.in_isr && b.npending == 0) {
    run_isr(pin);
    service_irqs();
  } else {
    if (q.pending) {
      b.st.isr_merged++;   // one flag per interrupt: edges while pending merge
    } else {
      q.pending = true;
      b.npending++;
    }
    b.st.isr_deferred++;
    service_irqs();
  }
}

static void apply_uart(int port, uint8_t byte) {
  Uart& u = g.uarts[port];
  if (u.baud == 0) {
    u.rx_dropped_closed++;
    return;
  }
  if (u.rx.size() >= u.rx_cap) {
    u.rx_overflows++;
  } else {
    u.rx.push_back(byte);
    u.rx_bytes++;
  }
  bg_rx();   // the AVR core's RX complete ISR takes the byte (or drops it: ring full)
}

void apply_udp(UdpDatagram&& d);   // WiFi.cpp

void apply_next_event() {
  Board& b = g;
  mutate();   // an input is consumed
  auto node = b.events.extract(b.events.begin());
  update_next_event();
  b.st.events++;
  Event& e = node.mapped();
  switch (e.type) {
    case EV_EDGE: apply_edge(e.a, e.b); break;
    case EV_UART: apply_uart(e.a, (uint8_t)e.b); break;
    case EV_UDP: apply_udp(std::move(e.dg)); break;
    case EV_CALL: e.fn(e.a, e.b); break;
    default: break;
  }
}

// ------------------------------------------------------------------ uart line
void uart_begin(int port, uint32_t baud, uint32_t bits) {
  mutate();
  Uart& u = g.uarts[port];
  if (baud == 0) baud = 1;
  u.baud = baud;
  u.bits = bits;
  u.byte_ns = ((uint64_t)bits * 1000000000ull + baud / 2) / baud;
}

// Bytes still waiting in the TX buffer at `now` (their start lies ahead).
// A pure function of time: a fast-forward probe runs at a future instant and
// must leave nothing behind, so only real (non-probe) calls drop the bytes
// that have left (tx_prune).
static size_t tx_waiting(const Uart& u) {
  // the common cases without a search over the deque: none waits (an idle
  // console), or all do (a real call: tx_prune dropped those that left)
  if (u.tx_start.empty() || u.tx_start.back() <= g.now) return 0;
  if (u.tx_start.front() > g.now) return u.tx_start.size();
  return (size_t)(u.tx_start.end() - std::upper_bound(u.tx_start.begin(), u.tx_start.end(), g.now));
}

static void tx_prune(Uart& u) {
  if (g.ff.probing) return;
  while (!u.tx_start.empty() && u.tx_start.front() <= g.now) u.tx_start.pop_front();
}

void uart_flush(int port) {
  Uart& u = g.uarts[port];
  uint64_t end = u.line_free;
  wait_until(end, [] { return false; });
  tx_prune(u);
}

void uart_end(int port) {
  mutate();
  Uart& u = g.uarts[port];
  if (u.baud) uart_flush(port);   // both cores drain TX before disabling
  u.baud = 0;
  u.rx.clear();
}

int uart_available(int port) { return (int)g.uarts[port].rx.size(); }

int uart_read(int port) {
  Uart& u = g.uarts[port];
  if (u.rx.empty()) return -1;
  mutate();
  int c = u.rx.front();
  u.rx.pop_front();
  return c;
}

int uart_peek(int port) {
  Uart& u = g.uarts[port];
  return u.rx.empty() ? -1 : u.rx.front();
}

int uart_available_for_write(int port) {
  Uart& u = g.uarts[port];
  tx_prune(u);
  size_t waiting = tx_waiting(u);
  if (waiting >= u.tx_cap) return 0;
#if defined(RTOD_BOARD_ROMEO)
  // the AVR core reports free ring slots (63 max); UDR is not counted
  size_t room = u.tx_cap - waiting;
  return (int)(room > 63 ? 63 : room);
#else
  return (int)(u.tx_cap - waiting);
#endif
}

size_t uart_write(int port, uint8_t c) {
  Board& b = g;
  Uart& u = b.uarts[port];
  mutate();
  if (u.baud == 0) {
    u.tx_dropped++;
    return 0;
  }
  tx_prune(u);
  if (u.tx_start.size() >= u.tx_cap) {
    u.tx_blocked++;
    uint64_t t0 = b.now;
    // block until the oldest waiting byte moves onto the line (an ISR may
    // write meanwhile, so re-check)
    while (u.tx_start.size() >= u.tx_cap) {
      uint64_t free_at = u.tx_start.front();
      wait_until(free_at, [] { return false; });
      tx_prune(u);
      if (u.baud == 0) return 0;
    }
    u.tx_blocked_ns += b.now - t0;
  }
  uint64_t start = u.line_free > b.now ? u.line_free : b.now;
  uint64_t end = start + u.byte_ns;
  // a byte behind one that still waits for the line sits in the AVR core's
  // TX ring: its UDRE ISR moves it into UDR0 when the one before it starts
  if (!u.tx_start.empty()) bg_udre_at(u.tx_start.back());
  u.line_free = end;
  if (start > b.now) u.tx_start.push_back(start);
  u.tx_log.push_back(TxByte{end, c});
  u.tx_bytes++;
  if (u.loopback) {   // the byte reaches the port's own RX when its stop bit ends
    Event e;
    e.type = EV_UART;
    e.a = port;
    e.b = c;
    push_event(end, std::move(e));
  }
  return 1;
}

size_t uart_set_rx_size(int port, size_t n) {
  mutate();
  Uart& u = g.uarts[port];
  if (u.baud) return 0;   // arduino-esp32: only before begin()
  u.rx_size = u.rx_cap = n;
  return n;
}

size_t uart_set_tx_size(int port, size_t n) {
  mutate();
  Uart& u = g.uarts[port];
  if (u.baud) return 0;
  if (n == 0) n = 128;    // 0 = FIFO only
  u.tx_size = u.tx_cap = n;
  return n;
}

// ------------------------------------------------------------------ ip helpers
uint32_t parse_ip(const char* s, bool* ok) {
  unsigned v[4];
  char tail;
  if (ok) *ok = false;
  if (!s) return 0;
  if (sscanf(s, "%u.%u.%u.%u%c", &v[0], &v[1], &v[2], &v[3], &tail) != 4) return 0;
  for (int i = 0; i < 4; i++)
    if (v[i] > 255) return 0;
  if (ok) *ok = true;
  return (uint32_t)v[0] | ((uint32_t)v[1] << 8) | ((uint32_t)v[2] << 16) | ((uint32_t)v[3] << 24);
}

std::string ip_to_string(uint32_t ip) {
  char buf[20];
  snprintf(buf, sizeof(buf), "%u.%u.%u.%u", ip & 255, (ip >> 8) & 255, (ip >> 16) & 255, (ip >> 24) & 255);
  return buf;
}

}  // namespace rtod

// ====================================================================
// Arduino API
// ====================================================================
using namespace rtod;

static inline bool valid_pin(uint8_t pin) {
  if (pin < kNumPins) return true;
  g.st.bad_pin_calls++;
  return false;
}

static uint8_t rig_mode(uint8_t mode) {
#if defined(RTOD_BOARD_ROMEO)
  switch (mode) {
    case OUTPUT: return RM_OUTPUT;
    case INPUT_PULLUP: return RM_INPUT_PULLUP;
    default: return RM_INPUT;
  }
#else
  if ((mode & OUTPUT) == OUTPUT) return RM_OUTPUT;
  if (mode & PULLUP) return RM_INPUT_PULLUP;
  if (mode & PULLDOWN) return RM_INPUT_PULLDOWN;
  return RM_INPUT;
#endif
}

void pinMode(uint8_t pin, uint8_t mode) {
  if (valid_pin(pin)) {
    Pin& p = g.pins[pin];
    uint8_t m = rig_mode(mode);
    if (m != p.mode) {
      mutate();
      p.mode = m;
      log_pin(pin, K_MODE, m);
    }
  }
  charge(C_pin_mode);
}

static void set_level(uint8_t pin, uint8_t level) {
  Pin& p = g.pins[pin];
  if (p.pwm_on || p.out != level) mutate();
  if (p.pwm_on) {   // digitalWrite turns PWM off (AVR turnOffPWM)
    p.pwm_on = false;
    p.pwm = 0;
    log_pin(pin, K_PWM, 0);
  }
  if (p.out != level) {
    p.out = level;
    log_pin(pin, K_LEVEL, level);
    if (p.watch) {
      g.watch_hit = true;
      g.st.watch_stops++;
      suspend();   // run_until returns now, with now_ns() = the change instant
    }
  }
}

void digitalWrite(uint8_t pin, uint8_t val) {
  const uint64_t lead = g.costs[C_digital_write_lead];   // the AVR writes the port this far into the call
  if (lead == 0) {
    if (valid_pin(pin)) set_level(pin, val ? 1 : 0);
    charge(C_digital_write);
    return;
  }
  charge_ns(lead);
  if (valid_pin(pin)) set_level(pin, val ? 1 : 0);
  const uint64_t c = g.costs[C_digital_write];
  charge_ns(c > lead ? c - lead : 0);
}

int digitalRead(uint8_t pin) {
  int v = valid_pin(pin) ? pin_level(pin) : LOW;
  charge(C_digital_read);
  return v;
}

void analogWrite(uint8_t pin, int val) {
  if (valid_pin(pin)) {
    Pin& p = g.pins[pin];
#if defined(RTOD_BOARD_HUZZAH32)
    val = rtod_esp32_pwm_duty(pin, val);   // analogWriteResolution (esp32_api.cpp)
#endif
    if (val < 0) val = 0;
    if (val > 255) val = 255;
    mutate();   // conservative: analogWrite is not an idle call
#if defined(RTOD_BOARD_ROMEO)
    // AVR: pinMode(OUTPUT) first; 0 and 255 are plain digital levels, non-PWM
    // pins get a digital level too
    if (p.mode != RM_OUTPUT) {
      p.mode = RM_OUTPUT;
      log_pin(pin, K_MODE, RM_OUTPUT);
    }
    if (val == 0 || val == 255 || !digitalPinHasPWM(pin)) {
      set_level(pin, val < 128 ? 0 : 1);
      // the duty is still reported so motor models see analogWrite(0/255)
      if (digitalPinHasPWM(pin) && p.pwm != (uint8_t)val) {
        p.pwm = (uint8_t)val;
        log_pin(pin, K_PWM, val);
      }
    } else
#endif
    {
      if (!p.pwm_on || p.pwm != (uint8_t)val) {
        p.pwm_on = true;
        p.pwm = (uint8_t)val;
        log_pin(pin, K_PWM, val);
      }
    }
  }
  charge(C_analog_write);
}

#if defined(RTOD_BOARD_ROMEO)
int analogRead(uint8_t pin) {
  if (pin < 14) pin += 14;   // channel numbers 0..5 mean A0..A5
  int v = valid_pin(pin) ? g.pins[pin].analog : 0;
  charge(C_analog_read);
  return v;
}
#else
uint16_t analogRead(uint8_t pin) {
  uint16_t v = valid_pin(pin) ? (uint16_t)rtod_esp32_adc_value(pin, g.pins[pin].analog) : 0;
  charge(C_analog_read);
  return v;
}
#endif

unsigned long millis(void) {
  uint64_t t = g.now;
#if defined(RTOD_BOARD_ROMEO)
  // timer0 overflows every 1024 us; the AVR core adds 1 ms per overflow and
  // an extra 1 ms each time the 24 us remainders reach 1000 us (timing.cpp)
  uint64_t ms = avr_millis(t);
#else
  uint64_t ms = t / 1000000ull;
#endif
  charge(C_millis);
  return (unsigned long)(uint32_t)ms;
}

unsigned long micros(void) {
  uint64_t t = g.now;
#if defined(RTOD_BOARD_ROMEO)
  uint64_t us = avr_micros(t);   // timer0 tick: 4 us at 16 MHz / 64, from timer0's start
#else
  uint64_t us = t / 1000ull;
#endif
  charge(C_micros);
  return (unsigned long)(uint32_t)us;
}

static void delay_ns(uint64_t d, CostId c) {
  uint64_t start = g.now;
  charge(c);
  wait_until(start + d, [] { return false; });
}

#if defined(RTOD_BOARD_ROMEO)
// util/delay.h's _delay_us/_delay_ms
void rtod_delay_ns(uint64_t ns) { delay_ns(ns, C_delay_us); }

void delay(unsigned long ms) {
#else
void delay(uint32_t ms) {
#endif
  if (g.in_isr) throw FirmwareError("delay() called inside an ISR (hangs/crashes the real board)");
  delay_ns((uint64_t)(uint32_t)ms * 1000000ull, C_delay);
}

#if defined(RTOD_BOARD_ROMEO)
void delayMicroseconds(unsigned int us) {
  delay_ns((uint64_t)(uint16_t)us * 1000ull, C_delay_us);   // 16-bit argument on the AVR
}
#else
void delayMicroseconds(uint32_t us) { delay_ns((uint64_t)us * 1000ull, C_delay_us); }
#endif

static unsigned long pulse_in(uint8_t pin, uint8_t state, unsigned long timeout, bool avr_loop) {
  Board& b = g;
  uint64_t start = b.now;
  charge(C_pulse_in);
  if (!valid_pin(pin)) return 0;
  uint64_t deadline = start + (uint64_t)(uint32_t)timeout * 1000ull;
  int want = state ? 1 : 0;
  auto level_is = [pin](int v) { return [pin, v] { return pin_level(pin) == v; }; };
  auto done = [](unsigned long us) {
    if (g.costs[C_pulse_in_exit]) charge(C_pulse_in_exit);   // the AVR's loop exit and return (ROMEO)
    return us;
  };
  if (!wait_until(deadline, level_is(!want))) return done(0);   // a pulse in progress ends
  if (!wait_until(deadline, level_is(want))) return done(0);    // the pulse starts
  uint64_t t0 = b.pins[pin].last_edge_t, i0 = b.pins[pin].last_edge_isr_ns;
  if (!wait_until(deadline, level_is(!want))) return done(0);   // ... and ends
  uint64_t t1 = b.pins[pin].last_edge_t, i1 = b.pins[pin].last_edge_isr_ns;
  uint64_t w = t1 - t0;
  // AVR pulseIn counts loop iterations: time spent in ISRs is not counted,
  // and it returns one microsecond more than it counted (loops * 16 + 16 cycles)
  if (avr_loop) w = w - (i1 - i0) + g.costs[C_pulse_in_offset];
  return done((unsigned long)(w / 1000ull));
}

unsigned long pulseIn(uint8_t pin, uint8_t state, unsigned long timeout) {
  return pulse_in(pin, state, timeout, kAvr);
}

unsigned long pulseInLong(uint8_t pin, uint8_t state, unsigned long timeout) {
  return pulse_in(pin, state, timeout, false);
}

void yield(void) {
  charge(C_yield);
#if defined(RTOD_BOARD_HUZZAH32)
  if (tasks_on && !g.in_isr) task_yield();   // arduino-esp32's yield() is vPortYield
#endif
}

void interrupts(void) {
  if (!g.in_isr) {
    g.irq_enabled = true;
    service_irqs();
  }
  charge(C_irq_toggle);
}

void noInterrupts(void) {
  if (!g.in_isr) g.irq_enabled = false;
  charge(C_irq_toggle);
}

uint8_t rtod_irq_enabled(void) { return (g.irq_enabled && !g.in_isr) ? 1 : 0; }

#if defined(RTOD_BOARD_HUZZAH32)
void rtod_enter_critical(portMUX_TYPE* mux) {
  if (mux->count++ == 0) mux->owner = rtod_irq_enabled();
  noInterrupts();
}
void rtod_exit_critical(portMUX_TYPE* mux) {
  if (mux->count > 0 && --mux->count == 0) {
    if (mux->owner) interrupts();
  }
}
#endif

static int irq_pin(uint8_t num) {
#if defined(RTOD_BOARD_ROMEO)
  if (num == 0) return 2;
  if (num == 1) return 3;
  return -1;
#else
  return num < kNumPins ? num : -1;
#endif
}

void attachInterrupt(uint8_t num, void (*fn)(void), int mode) {
  int pin = irq_pin(num);
  if (pin >= 0) {
    int m = 0;
    if (mode == RISING) m = 1;
    else if (mode == FALLING) m = 2;
    else if (mode == CHANGE) m = 3;
    else throw FirmwareError("attachInterrupt: level-triggered modes are not modelled by the rig core");
    mutate();
    Irq& q = g.irqs[pin];
    q.fn = fn;
    q.mode = m;
    q.fn_arg = nullptr;
  }
  charge(C_attach_interrupt);
}

#if defined(RTOD_BOARD_HUZZAH32)
static void irq_with_arg() {}   // a non-null fn: the pin has a handler (fn_arg is called)

void attachInterruptArg(uint8_t pin, void (*fn)(void*), void* arg, int mode) {
  attachInterrupt(pin, irq_with_arg, mode);
  if (irq_pin(pin) >= 0) {
    g.irqs[pin].fn_arg = fn;
    g.irqs[pin].arg = arg;
  }
}
#endif

void detachInterrupt(uint8_t num) {
  int pin = irq_pin(num);
  if (pin >= 0) {
    mutate();
    Irq& q = g.irqs[pin];
    q.fn = nullptr;
    q.fn_arg = nullptr;
    if (q.pending) {
      q.pending = false;
      g.npending--;
    }
  }
  charge(C_attach_interrupt);
}
