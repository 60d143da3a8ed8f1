// timing.cpp - the ROMEO timing model: what the native core adds so that a
// Romeo image keeps the time its AVR ELF keeps (calibrated with `rtod
// conformance`, docs/fidelity.md; the numbers are in the cost table,
// rtod_core.h, and come from tools/bench/avr_profile.py):
//
//  * timer0 starts at `timer0_start` (init() in the AVR core's main(), after
//    the C runtime) and overflows every 1.024 ms; millis() counts the
//    overflow ISRs taken, micros() the 4 us ticks since the start;
//  * background ISRs: the AVR core's handlers that run no sketch code but
//    take CPU time from it: timer0 overflow (`timer0_isr`), USART RX complete
//    per byte received (`uart_rx_isr`), USART data register empty per byte
//    the TX ring moves into UDR0 (`uart_tx_isr`; the first two bytes of a
//    burst go straight into UDR0 and the shift register, as on the chip). An
//    ISR runs at its instant when interrupts are enabled and no ISR runs,
//    else when they are, in vector order; it extends the firmware's charge
//    or wait in progress and counts as ISR time for pulseIn;
//  * boot: setup() starts `boot` after power-on (the C runtime and init());
//  * the link library's work: rtod::encode_frame() and FrameDecoder::poll()
//    (firmware/rtod_link) charge the AVR's CRC-16 time per byte
//    (`link_crc_byte`) plus `link_frame` per frame, through the linker
//    (--wrap in CMakeLists.txt): the sources stay as they are.
//
// The fast-forward (ff.cpp) skips idle loop() passes of equal CPU time; the
// background ISRs make their virtual durations differ, so it measures passes
// in CPU time and maps CPU time to virtual time with bg_advance(): the ISR
// instants are known ahead (timer0 is periodic, UDRE instants are committed
// with the bytes; RX ISRs come with input events, which end every window),
// so a skipped window is exactly the passes the firmware would have run.
#include <algorithm>
#include <cstring>

#include "Arduino.h"
#include "rtod_core.h"
#include "rtod_link.h"

namespace rtod {

static const uint64_t kT0Period = 1024000;   // 256 timer0 ticks of 64 cycles at 16 MHz

void update_wake() {
  Board& b = g;
  uint64_t w = b.next_event_t;
  const BgIsrs& bg = b.bg;
  if (bg.on) {
    w = std::min(w, bg.t0_next);
    if (bg.udre_head < bg.udre.size()) w = std::min(w, bg.udre[bg.udre_head]);
  }
  b.next_wake_t = w;
}

void bg_start() {
#if defined(RTOD_BOARD_ROMEO)
  BgIsrs& bg = g.bg;
  bg.on = true;
  bg.t0_start = g.costs[C_timer0_start];
  bg.t0_next = bg.t0_start + kT0Period;
  update_wake();
#endif
}

uint64_t isr_ns_now() { return g.isr_ns_total + (g.in_isr ? g.now - g.isr_t0 : 0); }

uint64_t avr_millis(uint64_t) { return g.bg.t0_taken * 1024ull / 1000ull; }

uint64_t avr_micros(uint64_t t) {
  const uint64_t s = g.bg.t0_start;
  return t < s ? 0 : ((t - s) / 4000ull) * 4ull;
}

// ------------------------------------------------------------------ running
static inline bool can_run() { return g.irq_enabled && !g.in_isr; }

// charge without touching the call hash (background ISRs are not calls of
// the pass) or the api_calls counter
static void charge_quiet(uint64_t c) {
  Board& b = g;
  uint64_t target = b.now + c;
  if (target < b.next_wake_t && target <= b.horizon) {
    b.now = target;
    return;
  }
  charge_slow(c);
}

static void run_bg(CostId c) {
  Board& b = g;
  b.in_isr = true;
  b.isr_t0 = b.now;
  const uint64_t t0 = b.now;
  if (c == C_timer0_isr) b.bg.t0_taken++;
  charge_quiet(b.costs[c]);
  b.isr_ns_total += b.now - t0;
  b.bg.ns_total += b.now - t0;
  b.in_isr = false;
  b.irq_enabled = true;   // RETI
}

void bg_service() {
  BgIsrs& bg = g.bg;
  while (can_run() && (bg.pend_t0 || bg.pend_rx || bg.pend_udre)) {
    // vector order: TIMER0_OVF (16), USART_RX (18), USART_UDRE (19)
    if (bg.pend_t0) {
      bg.pend_t0--;
      run_bg(C_timer0_isr);
    } else if (bg.pend_rx) {
      bg.pend_rx--;
      run_bg(C_uart_rx_isr);
    } else {
      bg.pend_udre--;
      run_bg(C_uart_tx_isr);
    }
    service_irqs();   // edges that came meanwhile
  }
}

void bg_due() {
  Board& b = g;
  BgIsrs& bg = b.bg;
  for (;;) {
    if (bg.t0_next <= b.now) {
      bg.t0_next += kT0Period;
      bg.t0_isrs++;
      update_wake();
      if (can_run()) run_bg(C_timer0_isr);
      else bg.pend_t0++;
    } else if (bg.udre_head < bg.udre.size() && bg.udre[bg.udre_head] <= b.now) {
      bg.udre_head++;
      bg.udre_isrs++;
      update_wake();
      if (can_run()) run_bg(C_uart_tx_isr);
      else bg.pend_udre++;
    } else {
      break;
    }
  }
  update_wake();
  service_irqs();
}

void bg_udre_at(uint64_t t) {
  BgIsrs& bg = g.bg;
  if (!bg.on) return;
  if (bg.udre_head > 256 && bg.udre_head == bg.udre.size() && !g.ff.probing) {
    bg.udre.clear();
    bg.udre_head = 0;
  }
  bg.udre.push_back(t);
  update_wake();
}

void bg_rx() {
  BgIsrs& bg = g.bg;
  if (!bg.on) return;
  bg.rx_isrs++;
  if (can_run()) {
    run_bg(C_uart_rx_isr);
    service_irqs();
  } else {
    bg.pend_rx++;
  }
}

// ------------------------------------------------------------------ images
// Per image: what differs from the board's defaults. `loop` is the sketch's
// own work in an idle pass (the AVR's idle pass minus the Arduino calls in
// it, avr_profile): the test build's serviceSpikes() checks its telemetry
// mask on every pass. Idle passes (avr_profile --quick, most often): after
// protocol 3, CMD_RESET and the maxHits probe 636 cycles (test build) and
// 494 (production); 589 and 487 after protocol v2; 507 and 341 before.
struct ImageCost {
  const char* image;
  CostId id;
  uint64_t ns;
};
static const ImageCost kImageCosts[] = {
    {"romeo_ble_test", C_loop, 28875},   // 25938 (after protocol v2) + the 47 cycles its idle pass grew by since
    // the three-sonar robot's Romeo, calibrated with `rtod conformance --image
    // romeo_multi` (ping period, spike -> turn, timeout: the medians move by a
    // few us with where the passes fall, so these sit inside the tolerances,
    // not on a measured cycle count): its loop pass (one serviceSpikes(), no
    // stamp ring) and its spike path (the side lines read in the ISR, SideDrive)
    {"romeo_multi", C_loop, 11500},
    {"romeo_multi", C_sketch_spike, 8000},
};

void apply_image_costs(const char* image) {
  for (const ImageCost& c : kImageCosts)
    if (strcmp(c.image, image) == 0) g.costs[c.id] = c.ns;
}

// ------------------------------------------------------------------ time map
BgCursor bg_cursor() { return BgCursor{g.bg.t0_next, g.bg.udre_head}; }

BgCursor bg_cursor_at(uint64_t t) {
  const BgIsrs& bg = g.bg;
  BgCursor c = bg_cursor();
  if (!bg.on) return c;
  c.t0_next = t < bg.t0_start ? bg.t0_start + kT0Period : bg.t0_start + ((t - bg.t0_start) / kT0Period + 1) * kT0Period;
  while (c.udre_i < bg.udre.size() && bg.udre[c.udre_i] <= t) c.udre_i++;
  return c;
}

// Timer0 overflow ISRs due at or before `upto`, taken as bg_advance does
// (each at its instant when it comes after the work so far, else right
// after it; one is taken when its instant is at most cur + rem). Closed
// form over the periodic ones, so that a window of minutes costs a few
// operations: after an ISR that ran at its instant, the next ones are
// period apart and each needs (period - cost) of work before it.
static void take_t0(uint64_t& cur, uint64_t& rem, uint64_t& next, uint64_t upto, uint64_t cost, uint64_t& taken) {
  while (next <= upto && next <= cur + rem) {
    const bool on_time = next >= cur;
    if (next > cur) {
      rem -= next - cur;
      cur = next;
    }
    cur += cost;
    taken += cost;
    next += kT0Period;
    if (!on_time || cost >= kT0Period) continue;
    // cur = the last instant + cost; the following ISRs each need (period - cost) of rem
    const uint64_t gap = kT0Period - cost;
    uint64_t k = rem / gap;
    const uint64_t by_upto = upto >= next ? (upto - next) / kT0Period + 1 : 0;
    if (by_upto < k) k = by_upto;
    if (k == 0) continue;
    cur += k * kT0Period;
    rem -= k * gap;
    taken += k * cost;
    next += k * kT0Period;
  }
}

// The instant at which `cpu` ns of firmware work starting at t (a pass
// boundary: every ISR instant <= t has been taken) end: each background ISR
// due by then runs at its instant, or right after the one before it (timer0
// first when two are due at one instant: vector order).
uint64_t bg_advance(BgCursor& c, uint64_t t, uint64_t cpu, uint64_t* bg_ns) {
  const BgIsrs& bg = g.bg;
  uint64_t cur = t, rem = cpu, taken = 0;
  if (bg.on) {
    const uint64_t c_t0 = g.costs[C_timer0_isr], c_tx = g.costs[C_uart_tx_isr];
    for (;;) {
      const uint64_t u = c.udre_i < bg.udre.size() ? bg.udre[c.udre_i] : kNever;
      take_t0(cur, rem, c.t0_next, u, c_t0, taken);   // the timer0 ISRs before the next UDRE one
      if (u == kNever || u > cur + rem) break;
      if (u > cur) {
        rem -= u - cur;
        cur = u;
      }
      cur += c_tx;
      taken += c_tx;
      c.udre_i++;
    }
  }
  if (bg_ns) *bg_ns += taken;
  return cur + rem;
}

// How many passes of CPU time d, one after the other from t, end by limit
// (the most n with bg_advance(n d) <= limit; a pass that ends exactly on
// an ISR instant runs that ISR too).
uint64_t bg_passes_by(const BgCursor& c0, uint64_t t, uint64_t d, uint64_t limit) {
  if (d == 0 || limit <= t) return 0;
  if (!g.bg.on) return (limit - t) / d;
  auto isr_time = [&](uint64_t cpu) {
    BgCursor c = c0;
    uint64_t ns = 0;
    bg_advance(c, t, cpu, &ns);
    return ns;
  };
  // the most CPU time that ends by limit, cpu + isr_time(cpu) <= limit - t:
  // a fixpoint iteration (the ISRs take < 1 % of the time, so it settles in
  // a few steps), then the overshoot of the last step taken back
  // (isr_time is nondecreasing in cpu, and each call walks the window's ISRs:
  // the value of the last step is reused, and a fixpoint that fills the
  // span exactly leaves no room for one more pass, as more CPU time takes
  // no less ISR time)
  const uint64_t span = limit - t;
  uint64_t cpu = span, isr = isr_time(cpu);
  for (int i = 0; i < 64; i++) {
    const uint64_t next = isr < span ? span - isr : 0;
    if (next == cpu) break;
    cpu = next;
    isr = isr_time(cpu);
  }
  while (cpu + isr > span) {
    cpu = isr < span ? span - isr : 0;
    isr = isr_time(cpu);
  }
  uint64_t n = cpu / d;
  if (cpu + isr == span) return n;   // (n + 1) d > cpu
  while ((n + 1) * d + isr_time((n + 1) * d) <= span) n++;
  return n;
}

void bg_commit(uint64_t t_to, const BgCursor& c, uint64_t bg_ns) {
  Board& b = g;
  BgIsrs& bg = b.bg;
  if (bg.on) {
    const uint64_t n0 = (c.t0_next - bg.t0_next) / kT0Period;
    bg.t0_taken += n0;
    bg.t0_isrs += n0;
    bg.udre_isrs += c.udre_i - bg.udre_head;
    bg.t0_next = c.t0_next;
    bg.udre_head = c.udre_i;
    bg.ns_total += bg_ns;
    b.isr_ns_total += bg_ns;
  }
  b.now = t_to;
  update_wake();
}

}  // namespace rtod

// ---------------------------------------------------------- link library work
// Linker wraps (CMakeLists.txt RTOD_WRAPPED): the sketch's calls into
// firmware/rtod_link charge the AVR's time for them. The library's CRC-16 is
// bitwise: 111 cycles a byte on the AVR (avr_profile: rtod::crc16).
using namespace rtod;

extern "C" size_t __real__ZN4rtod12encode_frameEhhPKhhPhm(uint8_t type, uint8_t seq, const uint8_t* payload,
                                                          uint8_t len, uint8_t* out, size_t out_size);
extern "C" bool __real__ZN4rtod12FrameDecoder4pollEPNS_7MessageE(rtod::FrameDecoder* self, rtod::Message* out);

static void charge_work(uint64_t ns) {
  if (ns) charge_ns(ns);
}

extern "C" size_t __wrap__ZN4rtod12encode_frameEhhPKhhPhm(uint8_t type, uint8_t seq, const uint8_t* payload,
                                                          uint8_t len, uint8_t* out, size_t out_size) {
  size_t n = __real__ZN4rtod12encode_frameEhhPKhhPhm(type, seq, payload, len, out, out_size);
  if (n) charge_work(g.costs[C_link_frame] + (uint64_t)(3 + len) * g.costs[C_link_crc_byte]);   // CRC over len, type, seq, payload
  return n;
}

extern "C" bool __wrap__ZN4rtod12FrameDecoder4pollEPNS_7MessageE(rtod::FrameDecoder* self, rtod::Message* out) {
  bool got = __real__ZN4rtod12FrameDecoder4pollEPNS_7MessageE(self, out);
  if (got) charge_work(g.costs[C_link_frame] + (uint64_t)(3 + out->len) * g.costs[C_link_crc_byte]);
  return got;
}

// The Romeo sketch's drive unit (firmware/romeo_ble/drive.cpp), the one
// piece of sketch logic on a measured path (spike -> turn): Drive::spike
// and the drive_outputs() that follows it, 85 cycles on the AVR (avr_profile:
// serviceSpikes entry to its first digitalWrite, minus the pass's own part).
// Weak: images without the drive unit never call it.
extern "C" __attribute__((weak)) bool __real__ZN5Drive5spikeEj(void* self, uint32_t t_ms);

extern "C" bool __wrap__ZN5Drive5spikeEj(void* self, uint32_t t_ms) {
  bool turned = __real__ZN5Drive5spikeEj(self, t_ms);
  charge_work(g.costs[C_sketch_spike]);
  return turned;
}
