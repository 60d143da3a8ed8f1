// ff.cpp - exact idle-pass fast-forward of the rig's native core.
//
// The firmware's loop() runs on the fiber as on the chip: pass after pass.
// Almost every pass of a polling sketch is idle: it reads the clock and a few
// inputs, finds nothing to do and returns. Executing them all is what caps
// the emulator's speed; skipping them must not change a single event.
//
// A pass is idle when, between its start and its end:
//   - nothing observable changed: no mutate() (every output, every input
//     consumed, every change of core state, heap allocation or rand() in the
//     firmware goes through it), no input changed from Python (epoch);
//   - the sketch's writable memory (this module's writable segment, minus
//     the core's own state and the fiber contexts) is the same;
//   - interrupts are enabled as before and no ISR ran.
// Two clean passes in a row with the same call sequence (hash of the costs
// charged) and the same duration d make the next pass a candidate: its
// memory is snapshotted and, if it is idle too, the passes after it are
// skipped up to the last one that ends before the next instant anything can
// change (the next input event, the run_until horizon): n passes. The skip
// is verified, not assumed: the last of them runs as a probe at its own
// start time (mutate() aborts it before any change; memory compared and
// restored). If the probe is idle too, time moves by n * d at once. If not,
// a bisection over the window (more probes) finds the first non-idle pass,
// and the passes before it are skipped; that pass then runs for real.
//
// What "exact" rests on: within one window the idle passes differ only in
// the time they read, and the firmware's idle decisions change at most once
// in a window (elapsed-time comparisons such as millis() - last >= period:
// true from some instant on). That is how Arduino sketches keep time; a
// sketch that flips a decision on and off within one window without any
// input (e.g. if (millis() % 100 < 50) ... with no output) can be skipped
// wrongly: run it with fast-forward off (set_config({"fast_forward": 0})).
// Heap and rand() state are outside the compared memory: a pass that
// touches them is never idle.
#include <link.h>
#include <setjmp.h>

#include <algorithm>
#include <cstring>

#include "Arduino.h"
#include "rtod_core.h"

namespace rtod {

void fiber_exclusions(std::vector<std::pair<const void*, size_t>>& out);   // core.cpp

// gcov's counters in a coverage build (tools/rtod_tools/coverage/counters.ld);
// undefined (null) in a normal build. They change in every pass and are no
// state of the sketch.
extern "C" __attribute__((weak, visibility("hidden"))) char __rtod_gcov_counters_start[];
extern "C" __attribute__((weak, visibility("hidden"))) char __rtod_gcov_counters_end[];

// the core objects outside `g` that are changed only after a mutate()
// (RTOD_CORE_STATE, rtod_core.h): restored at a reboot, never compared
extern "C" __attribute__((weak, visibility("hidden"))) char __start_rtod_core_state[];
extern "C" __attribute__((weak, visibility("hidden"))) char __stop_rtod_core_state[];
// the core's state that is neither compared nor restored (RTOD_CORE_PRIVATE)
extern "C" __attribute__((weak, visibility("hidden"))) char __start_rtod_core_private[];
extern "C" __attribute__((weak, visibility("hidden"))) char __stop_rtod_core_private[];
// the Python binding layer's objects (emu/core/binding.ld): neither compared
// nor restored, written by Python between passes, never by the firmware
extern "C" __attribute__((weak, visibility("hidden"))) char __rtod_binding_start[];
extern "C" __attribute__((weak, visibility("hidden"))) char __rtod_binding_end[];

static const uint64_t kHashSeed = 0xcbf29ce484222325ull;

// A probe stops at its first mutate() with a jump back to the probe driver,
// not an exception: most probes that find activity fail this way, and
// unwinding costs microseconds (more with every board copy loaded, as the
// unwinder searches the loaded objects). What the jump skips is firmware and
// core code between loop() and that mutate(): no change has been made (a
// mutate() comes before every change, and the heap is never touched in a
// pass that gets this far without one), and the memory is restored from the
// snapshot anyway. (The jump buffer is not part of the compared memory.)
static jmp_buf probe_jmp RTOD_CORE_PRIVATE;

[[noreturn]] void probe_abort() {
  g.ff.abort_pending = true;
  _longjmp(probe_jmp, 1);
}

// ------------------------------------------------------------------ memory
struct PhdrSearch {
  const void* probe;
  std::vector<std::pair<uintptr_t, uintptr_t>> rw, relro;
  bool found = false;
};

static int phdr_cb(struct dl_phdr_info* info, size_t, void* data) {
  PhdrSearch* s = static_cast<PhdrSearch*>(data);
  uintptr_t p = (uintptr_t)s->probe;
  bool mine = false;
  for (int i = 0; i < info->dlpi_phnum; i++) {
    const ElfW(Phdr)& ph = info->dlpi_phdr[i];
    if (ph.p_type != PT_LOAD) continue;
    uintptr_t a = info->dlpi_addr + ph.p_vaddr;
    if (p >= a && p < a + ph.p_memsz) mine = true;
  }
  if (!mine) return 0;
  for (int i = 0; i < info->dlpi_phnum; i++) {
    const ElfW(Phdr)& ph = info->dlpi_phdr[i];
    uintptr_t a = info->dlpi_addr + ph.p_vaddr;
    if (ph.p_type == PT_LOAD && (ph.p_flags & PF_W)) s->rw.push_back({a, a + ph.p_memsz});
    if (ph.p_type == PT_GNU_RELRO) s->relro.push_back({a, a + ph.p_memsz});
  }
  s->found = true;
  return 1;
}

// [a, b) minus every range in `cut`
static void subtract(std::vector<std::pair<uintptr_t, uintptr_t>>& v,
                     const std::vector<std::pair<uintptr_t, uintptr_t>>& cut) {
  for (const auto& c : cut) {
    std::vector<std::pair<uintptr_t, uintptr_t>> out;
    for (const auto& r : v) {
      if (c.second <= r.first || c.first >= r.second) {
        out.push_back(r);
        continue;
      }
      if (r.first < c.first) out.push_back({r.first, c.first});
      if (c.second < r.second) out.push_back({c.second, r.second});
    }
    v.swap(out);
  }
}

static void compute_regions() {
  FastForward& f = g.ff;
  PhdrSearch s;
  s.probe = (const void*)&g;
  dl_iterate_phdr(phdr_cb, &s);
  std::vector<std::pair<uintptr_t, uintptr_t>> v = s.rw, cut = s.relro;
  cut.push_back({(uintptr_t)&g, (uintptr_t)&g + sizeof(g)});
  std::vector<std::pair<const void*, size_t>> ex;
  fiber_exclusions(ex);
  ex.push_back({&probe_jmp, sizeof(probe_jmp)});
  if (__rtod_gcov_counters_start && __rtod_gcov_counters_end > __rtod_gcov_counters_start)
    ex.push_back({__rtod_gcov_counters_start, (size_t)(__rtod_gcov_counters_end - __rtod_gcov_counters_start)});
  for (const auto& e : ex) cut.push_back({(uintptr_t)e.first, (uintptr_t)e.first + e.second});
  if (__start_rtod_core_private && __stop_rtod_core_private > __start_rtod_core_private)   // with its padding
    cut.push_back({(uintptr_t)__start_rtod_core_private, (uintptr_t)__stop_rtod_core_private});
  if (__rtod_binding_start && __rtod_binding_end > __rtod_binding_start)
    cut.push_back({(uintptr_t)__rtod_binding_start, (uintptr_t)__rtod_binding_end});
  subtract(v, cut);
  for (const auto& r : v)
    if (r.second > r.first) f.image_regions.push_back({(uint8_t*)r.first, r.second - r.first});
  if (__start_rtod_core_state && __stop_rtod_core_state > __start_rtod_core_state)
    subtract(v, {{(uintptr_t)__start_rtod_core_state, (uintptr_t)__stop_rtod_core_state}});
  size_t total = 0;
  for (const auto& r : v) {
    if (r.second > r.first) {
      f.regions.push_back({(uint8_t*)r.first, r.second - r.first});
      total += r.second - r.first;
    }
  }
  f.snap.resize(total);
  f.regions_ready = true;
  if (!s.found) f.enabled = false;   // cannot see our own memory: no skipping
}

// the module's writable memory minus the board `g` and the fiber contexts
// (esp32/restart.cpp restores it at a reboot): the regions the fast-forward
// compares and the RTOD_CORE_STATE objects
const std::vector<std::pair<uint8_t*, size_t>>& firmware_memory() {
  if (!g.ff.regions_ready) compute_regions();
  return g.ff.image_regions;
}

// Copy src over dst where they differ, in chunks: between a snapshot and
// the memory only the few bytes a pass wrote differ (a pass's own variables,
// a probe's writes before its first mutate()), and comparing the rest costs
// less than copying it. A chunk of 2 KB that differs is copied whole: its
// compare in 256-byte blocks (eight memcmp calls, each with its copy) cost
// four times the instructions of one 2 KB memcpy (callgrind, e2_ramp's
// HUZZAH32: a snapshot or a failed probe's restore 1 300 instructions,
// the compare 900 of them). Copying equal bytes over equal bytes changes
// nothing, so the memory ends the same either way.
static void copy_changed(uint8_t* dst, const uint8_t* src, size_t n) {
  static const size_t kChunk = 2048;
  for (size_t c = 0; c < n; c += kChunk) {
    const size_t m = std::min(kChunk, n - c);
    if (memcmp(dst + c, src + c, m) != 0) memcpy(dst + c, src + c, m);
  }
}

static void snapshot() {
  FastForward& f = g.ff;
  uint8_t* d = f.snap.data();
  for (const auto& r : f.regions) {
    copy_changed(d, r.first, r.second);
    d += r.second;
  }
}

static bool memory_equal() {
  FastForward& f = g.ff;
  const uint8_t* d = f.snap.data();
  for (const auto& r : f.regions) {
    if (memcmp(d, r.first, r.second) != 0) return false;
    d += r.second;
  }
  return true;
}

static void memory_restore() {
  FastForward& f = g.ff;
  const uint8_t* d = f.snap.data();
  for (const auto& r : f.regions) {
    copy_changed(r.first, d, r.second);
    d += r.second;
  }
}

// ------------------------------------------------------------------ probes
// Run the pass that starts at `start` speculatively; true when it is idle
// with the reference signature (d ns of CPU time, same call hash; it ends
// where the time map puts it, background ISRs included). State is as before
// the call either way.
static bool probe(uint64_t start, uint64_t d, uint64_t h) {
  Board& b = g;
  FastForward& f = b.ff;
  const uint64_t now0 = b.now, hash0 = f.hash, mut0 = f.mut, api0 = b.st.api_calls, loops0 = b.st.loops;
  const bool irq0 = b.irq_enabled;
  const uint64_t horizon0 = b.horizon, isr0 = b.isr_ns_total, isr_t00 = b.isr_t0;
  // the background ISRs' state (scalars: a pass that writes to the UART is
  // not idle and aborts at its first write, so the UDRE list never grows here)
  const BgIsrs& bg = b.bg;
  const uint64_t bg_t0_next = bg.t0_next, bg_t0_taken = bg.t0_taken, bg_ns = bg.ns_total;
  const uint64_t bg_n0 = bg.t0_isrs, bg_nrx = bg.rx_isrs, bg_ntx = bg.udre_isrs;
  const size_t bg_head = bg.udre_head;
  const int bg_p0 = bg.pend_t0, bg_prx = bg.pend_rx, bg_ptx = bg.pend_udre;
  BgCursor c = bg_cursor_at(start);
  BgCursor cend = c;
  const uint64_t end = bg_advance(cend, start, d, nullptr);
  if (b.bg.on) {   // the background ISRs as they stand at that pass boundary
    b.bg.t0_taken += (c.t0_next - b.bg.t0_next) / 1024000ull;
    b.bg.t0_next = c.t0_next;
    b.bg.udre_head = c.udre_i;
  }
  b.now = start;
  update_wake();
  if (b.horizon < end) b.horizon = end;   // a probe may lie beyond the horizon: it is not committed
  f.hash = kHashSeed;
  f.probing = true;
  f.abort_pending = false;
  bool ok = true;
  if (_setjmp(probe_jmp) == 0) {
    try {
      loop();
      b.st.loops++;
      charge(C_loop);
    } catch (...) {   // a firmware error: the real pass will meet it again
      ok = false;
    }
  } else {
    ok = false;   // probe_abort()
  }
  f.probing = false;
  if (f.abort_pending) ok = false;
  f.abort_pending = false;
  if (ok)
    ok = b.now == end && f.hash == h && b.irq_enabled == irq0 && !b.in_isr && f.mut == mut0 &&
         !b.bg.pend_t0 && !b.bg.pend_rx && !b.bg.pend_udre && memory_equal();
  if (!ok) memory_restore();
  b.horizon = horizon0;
  b.now = now0;
  b.isr_ns_total = isr0;
  b.isr_t0 = isr_t00;
  b.bg.t0_next = bg_t0_next;
  b.bg.t0_taken = bg_t0_taken;
  b.bg.udre_head = bg_head;
  b.bg.pend_t0 = bg_p0;
  b.bg.pend_rx = bg_prx;
  b.bg.pend_udre = bg_ptx;
  b.bg.ns_total = bg_ns;
  b.bg.t0_isrs = bg_n0;
  b.bg.rx_isrs = bg_nrx;
  b.bg.udre_isrs = bg_ntx;
  f.hash = hash0;
  f.mut = mut0;
  b.irq_enabled = irq0;
  b.in_isr = false;
  b.st.api_calls = api0;
  b.st.loops = loops0;
  update_wake();
  f.probes++;
  if (!ok) f.probe_fails++;
  return ok;
}

// Skip n passes of CPU time d from now (their effects are none; the
// background ISRs in between are taken, timing.cpp).
static void commit(uint64_t n, uint64_t d, uint64_t calls) {
  BgCursor c = bg_cursor();
  uint64_t bg_ns = 0;
  const uint64_t to = bg_advance(c, g.now, n * d, &bg_ns);
  bg_commit(to, c, bg_ns);
  g.st.api_calls += n * calls;
  g.ff.skipped += n;
}

// The passes that may be skipped from t0 end by this instant: before the next
// input event, and by the horizon (commit) or the peek limit (verification).
static uint64_t event_limit(uint64_t t0) {
  uint64_t ev = g.next_event_t == kNever ? kNever : g.next_event_t - 1;
  return ev < t0 ? t0 : ev;
}

static uint64_t signature_key(uint64_t d, uint64_t h) { return h ^ (d * 0x9e3779b97f4a7c15ull); }

// The predictor's slot of the signature (d, h) (FastForward::pred_*), -1
// when no window of it was searched yet.
static int find_slot(uint64_t d, uint64_t h) {
  const FastForward& f = g.ff;
  const uint64_t key = signature_key(d, h);
  for (int i = 0; i < FastForward::kPred; i++)
    if (f.pred_key[i] == key && f.pred_used[i]) return i;
  return -1;
}

// Where the last window of the same signature (d, h) ended: its slot in the
// predictor (inserted when new).
static int prediction_slot(uint64_t d, uint64_t h) {
  FastForward& f = g.ff;
  const int found = find_slot(d, h);
  if (found >= 0) return found;
  int i = f.pred_next;
  f.pred_next = (f.pred_next + 1) % FastForward::kPred;
  f.pred_key[i] = signature_key(d, h);
  f.pred_used[i] = true;
  f.pred_off[i] = 0;
  f.pred_at[i] = 0;
  f.pred_period[i] = 0;
  f.pred_cut[i] = true;
  f.pred_by_off[i] = false;
  return i;
}

// The first pass in [0, n) of the window (pass i starts where i d of CPU
// time from t0 end, bg_advance) that is not idle, n when all are. Passes are
// idle up to some index and not from there (the monotone-window assumption
// above), so a search finds it, with as few probes as the guess allows:
//  - the guess: the busy pass the last window of this signature found, if
//    that instant still lies ahead (a window cut short by an input and
//    resumed after it meets the same timer); else that instant moved on by
//    the time between the last two busy passes (a periodic timer: the
//    bridge's status, the next ping 40 ms after the last), else as far from
//    the start as then (a timer restarted by the wake: the next ping 60 ms
//    after the last);
//  - a window that ends at the next input event: its end first (idle there,
//    the whole window is: one probe), then the guess;
//  - a guess inside the window is probed first: busy, the idle pass is
//    searched for below it (a right guess: two probes, the busy pass and
//    the idle one before it; then bisection for a guess at an instant,
//    doubling steps for a moved-on one); idle, the window's end is
//    probed (a window cut short by an input is idle to its end: two
//    probes), or first the next pass when the signature's last early guess
//    had its busy pass there, then the busy pass searched for above the
//    guess. A moved-on guess is most often one pass off either way (the
//    passes' grid starts anew with each window; measured on e5_corridor's
//    HUZZAH32: 12 837 one late, 647 right, 12 967 one early): two or three
//    probes;
//  - without one, a probe at the end first (a window idle to its end costs
//    one probe), then bisection.
static uint64_t pass_start(uint64_t t0, uint64_t i, uint64_t d) {
  BgCursor c = bg_cursor();
  return bg_advance(c, t0, i * d, nullptr);
}

// a search range (passes) from which doubling steps from the start come
// before bisection (below: bisection takes no more probes)
static const int64_t kGallopFrom = 64;

static uint64_t first_busy(uint64_t t0, uint64_t n, uint64_t d, uint64_t h, bool input_bounded) {
  FastForward& f = g.ff;
  auto idle_at = [&](int64_t i) { return probe(pass_start(t0, (uint64_t)i, d), d, h); };
  const int slot = prediction_slot(d, h);
  const int64_t N = (int64_t)n;
  int64_t guess = 0;
  bool ahead = f.pred_at[slot] > t0;
  if (ahead) {
    guess = (int64_t)bg_passes_by(bg_cursor(), t0, d, f.pred_at[slot]);
  } else if (f.pred_period[slot] > 0) {
    const uint64_t P = f.pred_period[slot];
    guess = (int64_t)bg_passes_by(bg_cursor(), t0, d, f.pred_at[slot] + ((t0 - f.pred_at[slot]) / P + 1) * P);
  }
  // the offset guess (a timer restarted by the wake: the spike pulse's end
  // after a datagram) where it, not the instant, met the last window's
  // busy pass: the instants of the bridge's pulses follow the host's
  // spikes, no period
  const int64_t off_guess = f.pred_off[slot] > 0 ? (int64_t)(f.pred_off[slot] / d) : 0;
  const int64_t main_guess = guess;
  if (off_guess > 0 && (guess == 0 || f.pred_by_off[slot])) {
    guess = off_guess;
    ahead = false;
  }
  int64_t good = -1, bad = N;   // passes <= good: idle; >= bad: not (n: none in the window)
  // a window that ends at the next input (a UART byte of a frame on its
  // way) is most often idle to its end: that is probed first, one probe
  // where the guess took two (e2_ramp's HUZZAH32: 10 548 of its 21 990
  // windows); the guess when it is not
  if (input_bounded && guess > 0 && guess < N - 1) {
    if (idle_at(N - 1)) return n;
    bad = N - 1;
  }
  if (guess > 0 && guess < N) {
    if (idle_at(guess)) {
      // the guess was early: the window is idle to its end (cut by an
      // input), or the busy pass is the next one (a moved-on guess a pass
      // early): first what the last early guess of the signature met
      good = guess;
      if (!f.pred_cut[slot] && guess + 1 < N - 1) {
        if (!idle_at(guess + 1)) bad = guess + 1;
        else good = guess + 1;
      }
      if (bad == N) {
        f.pred_cut[slot] = idle_at(N - 1);
        if (f.pred_cut[slot]) return n;
        bad = N - 1;
      } else {
        f.pred_cut[slot] = false;
      }
      for (int64_t step = 1; good + step < bad; step *= 2) {
        if (idle_at(good + step)) good += step;
        else { bad = good + step; break; }
      }
    } else {
      // a guess at the instant is exact or far off: the pass before it, then
      // bisection (from it in doubling steps down, a guess far off cost
      // twice the probes: e2_ramp's HUZZAH32, 17 per such window); a
      // moved-on guess (a pass or two off: the passes' grid starts anew
      // with each window), 1, 2, 4 ... below it
      bad = guess;
      if (ahead) {
        const int64_t j = guess - 1;
        if (j > good) {
          if (!idle_at(j)) bad = j;
          else good = j;
        }
      } else {
        for (int64_t step = 1;; step *= 2) {
          const int64_t j = guess - step;
          if (j <= good) break;
          if (!idle_at(j)) bad = j;
          else { good = j; break; }
        }
      }
    }
  } else {
    if (idle_at(N - 1)) return n;
    bad = N - 1;
  }
  if (!input_bounded && good < 0 && bad > kGallopFrom) {
    // a window searched to the peek limit (the run's end, seconds ahead)
    // with no idle pass found yet is most often cut a few passes from its
    // start (e2_ramp's HUZZAH32: 334 of 756 such windows busy at pass 5,
    // after a guess or an end seconds ahead): doubling steps up from the
    // start find it in a few probes where bisection over millions of
    // passes took 18 to 38; the same first busy pass (monotone window),
    // then bisection below it
    for (int64_t step = 1; good + step < bad; step *= 2) {
      if (idle_at(good + step)) good += step;
      else { bad = good + step; break; }
    }
  }
  while (bad - good > 1) {
    int64_t mid = good + (bad - good) / 2;
    if (idle_at(mid)) good = mid;
    else bad = mid;
  }
  if (bad < N) {
    // which guess would have met it (within a pass): the offset one, and
    // not the instant's, is taken first next time
    auto near = [&](int64_t g) { return g > 0 && g >= bad - 1 && g <= bad + 1; };
    f.pred_by_off[slot] = near(off_guess) && !near(main_guess);
    const uint64_t at = pass_start(t0, (uint64_t)bad, d);
    f.pred_period[slot] = f.pred_at[slot] && at > f.pred_at[slot] ? at - f.pred_at[slot] : 0;
    f.pred_off[slot] = (uint64_t)bad * d;
    f.pred_at[slot] = at;
  }
  return (uint64_t)bad;
}

// After a verified idle pass of duration d and hash h: verify the window of
// idle passes ahead (up to the next input, and as far as the kernel can use
// it: max(horizon, peek_until)), remember it, and skip the part of it that
// lies before the horizon.
static void skip(uint64_t d, uint64_t h, uint64_t calls) {
  Board& b = g;
  FastForward& f = b.ff;
  const uint64_t t0 = b.now;
  if (d == 0) return;
  uint64_t vlimit = std::min(event_limit(t0), std::max(b.horizon, f.peek_until));
  if (vlimit <= t0) return;
  const BgCursor c0 = bg_cursor();
  uint64_t n = bg_passes_by(c0, t0, d, vlimit);   // passes that end by vlimit
  if (n < 2) return;
  f.attempts++;
  const uint64_t idle = first_busy(t0, n, d, h, event_limit(t0) <= std::max(b.horizon, f.peek_until));
  f.win_valid = true;
  f.win_t0 = t0;
  f.win_d = d;
  f.win_h = h;
  f.win_end = pass_start(t0, idle, d);
  f.win_mut = f.mut;
  f.win_epoch = f.epoch;
  f.win_bg0 = b.bg.ns_total;
  uint64_t climit = std::min(f.win_end, std::min(event_limit(t0), b.horizon));
  if (climit > t0) commit(bg_passes_by(c0, t0, d, climit), d, calls);
}

// A clean pass just ended at now inside a remembered window: skip on in it.
static bool skip_in_window(uint64_t dur, uint64_t h, uint64_t calls) {
  Board& b = g;
  FastForward& f = b.ff;
  if (!f.win_valid || f.mut != f.win_mut || f.epoch != f.win_epoch || dur != f.win_d || h != f.win_h)
    return false;
  const uint64_t t0 = b.now;
  if (t0 < f.win_t0 || t0 >= f.win_end) return false;
  const uint64_t cpu = (t0 - f.win_t0) - (b.bg.ns_total - f.win_bg0);   // CPU time since the window's start
  if (cpu % f.win_d != 0) return false;
  uint64_t climit = std::min(f.win_end, std::min(event_limit(t0), b.horizon));
  if (climit > t0) commit(bg_passes_by(bg_cursor(), t0, f.win_d, climit), f.win_d, calls);
  f.window_hits++;
  return true;
}

uint64_t ff_idle_until() {
  const FastForward& f = g.ff;
  const uint64_t now = g.now;
  if (!f.enabled) return now;
  uint64_t end = now;
  if (f.blocked_until > now) end = f.blocked_until;   // inside a wait or a charge: it ends then
  if (f.win_valid && f.mut == f.win_mut && f.epoch == f.win_epoch && f.win_end > end) end = f.win_end;
  end = std::min(end, g.next_event_t);   // an input is activity at its instant
  return end > now ? end : now;
}

// ------------------------------------------------------------------ hooks
// UART bytes received so far, all ports (Uart::rx_bytes)
static inline uint64_t uart_rx_total() {
  uint64_t n = 0;
  for (int p = 0; p < kNumUarts; p++) n += g.uarts[p].rx_bytes;
  return n;
}

// A UART byte arrived during the pass that just ended and waits unread.
static inline bool unread_arrival() {
  if (uart_rx_total() == g.ff.p_rx) return false;
  for (int p = 0; p < kNumUarts; p++)
    if (!g.uarts[p].rx.empty()) return true;
  return false;
}

void ff_pass_begin() {
  Board& b = g;
  FastForward& f = b.ff;
  f.p_start = b.now;
  f.p_mut = f.mut;
  f.p_epoch = f.epoch;
  f.p_api = b.st.api_calls;
  f.p_bg = b.bg.ns_total;
  f.p_irq = b.irq_enabled;
  f.p_rx = uart_rx_total();
  f.hash = kHashSeed;
  f.p_snap = false;
  if (f.enabled && f.want_snap) {
    if (!f.regions_ready) compute_regions();
    if (f.enabled) {
      // nothing ran since the last verified pass matched the snapshot (any
      // firmware code that can write memory between passes, an ISR, a
      // restart, goes through mutate(); a change from Python moves epoch)
      if (!(f.snap_fresh && f.mut == f.snap_mut && f.epoch == f.snap_epoch)) {
        snapshot();
        f.snapshots++;
      }
      f.p_snap = true;
    }
    f.want_snap = false;
  }
  f.snap_fresh = false;   // this pass runs: the memory may move away from it
}

void ff_pass_end() {
  Board& b = g;
  FastForward& f = b.ff;
  if (!f.enabled) return;
  const uint64_t dur = (b.now - f.p_start) - (b.bg.ns_total - f.p_bg), h = f.hash, calls = b.st.api_calls - f.p_api;
  const bool clean = f.mut == f.p_mut && f.epoch == f.p_epoch && b.irq_enabled == f.p_irq && !b.in_isr &&
                     !b.bg.pend_t0 && !b.bg.pend_rx && !b.bg.pend_udre;
  if (!clean) {
    f.prev_clean = false;
    f.win_valid = false;
    // the pass after a busy one is snapshotted: when it is idle with a
    // signature skipped before, the window after it is searched at once
    // (the pass after each UART byte or datagram that wakes the board;
    // the copy is of the blocks the busy pass changed). Not when a UART
    // byte arrived during this pass and is still unread: the next pass
    // reads it, so it is busy and its snapshot (a compare of the whole
    // memory) would be wasted; the pass after it is snapshotted instead.
    // (Which passes are snapshotted only decides where a skip can start,
    // never what a pass does.)
    f.want_snap = !unread_arrival();
    if (!f.want_snap) f.snaps_deferred++;
    return;
  }
  if (skip_in_window(dur, h, calls)) return;
  const bool same = f.prev_clean && f.prev_hash == h && f.prev_dur == dur;
  f.prev_clean = true;
  f.prev_hash = h;
  f.prev_dur = dur;
  if (!f.p_snap) {
    // a candidate: verify the next pass against a snapshot; after one clean
    // pass already when windows of its signature were skipped before (the
    // idle pass after a wake: the skip still needs two passes alike, the
    // second verified, so this only saves the pass that waited for the
    // second before the snapshot)
    f.want_snap = same || find_slot(dur, h) >= 0;
    return;
  }
  if (!memory_equal()) {   // the sketch changed its state: not idle
    f.prev_clean = false;
    f.win_valid = false;
    return;
  }
  f.verified++;
  // its probes leave the memory equal to the snapshot; what makes the skip
  // exact is the verified pass and the probes, not the pass before it
  if (same || find_slot(dur, h) >= 0) skip(dur, h, calls);
  f.want_snap = true;   // still idle: the pass after the window is a candidate again
  f.snap_fresh = true;
  f.snap_mut = f.mut;
  f.snap_epoch = f.epoch;
}

}  // namespace rtod
