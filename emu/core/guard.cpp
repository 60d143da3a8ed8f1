// guard.cpp - a firmware that crashes or hangs ends its board, not the process.
//
// The firmware runs on the board's fiber (core.cpp). Three ways it can fail
// without a C++ exception, each turned into the board's crash (run_until
// raises "firmware image ... crashed at t=... s (virtual): ...", the Python
// process goes on and can report it):
//
// * a fault: SIGSEGV (a wild pointer, or the fiber's stack overflowing into
//   its guard page), SIGBUS, SIGFPE (an integer division by zero), SIGILL,
//   SIGABRT from inside a library. The handler runs on an alternate signal
//   stack; if the fault is this board's (its fiber runs on this thread) it
//   records the signal, unblocks it and leaves the fiber for good (back to
//   where run_until switched from, core.cpp's fiber switch). Any other
//   fault goes to the handler that was there before (another board's copy
//   of this module, Python's faulthandler, or the default action), so
//   nothing else changes.
// * abort() and a failed assert() in the firmware's own code: wrapped
//   (-Wl,--wrap, wrap.cpp) into a C++ exception on the fiber, as the core's
//   own errors are.
// * a hang: a loop that never calls the Arduino API never gives the fiber
//   back. A watchdog thread (one per module copy, only while its board is
//   being run: it ends after 5 s without a run_until) samples the board's
//   clock and switch counters every 0.2 s; when they have not moved for
//   RTOD_FIRMWARE_HANG_S seconds of wall time (default 10, 0 = no watchdog)
//   while the fiber runs, it sends the runner thread SIGRTMIN+7 and the
//   handler ends the fiber like a fault. Any Arduino call advances the clock,
//   so only code that makes none for that long is taken for a hang. A
//   speculative pass of the fast-forward (ff.cpp's probe) that is stuck for
//   one sample is only aborted, as at a change: the pass then runs for real
//   at its own instant, and the hang is reported there, at the right
//   virtual time (so a hang found while skipping takes a few samples more).
//   A fault inside a probe is handled the same way.
//
// Cost on the hot path: run_until compares its thread pointer and the
// watchdog's state (callgrind on E4: +0.24 % of the native modules'
// instructions with the fast-forward, +0.03 % without; docs/benchmarks.md);
// the watchdog reads the board's fields without locks (a torn read can only
// delay a verdict by one sample). Nothing here runs inside loop() passes,
// and its state is on the heap, outside the memory the fast-forward compares.
//
// Limits: a fault inside malloc or another lock-holding libc call of the
// firmware's can leave that lock held (the process may then deadlock later);
// a crashed board's fiber stack is not reused. Signals are process-wide:
// handlers chain over every loaded board module, in load order.
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>
#include <ucontext.h>

#include <atomic>
#include <string>

#include "rtod_core.h"

namespace rtod {

namespace {

const int kFaults[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};
const int kNumFaults = sizeof(kFaults) / sizeof(kFaults[0]);
const long kSampleNs = 200L * 1000 * 1000;   // watchdog period
const int kIdleSamples = 25;                 // 5 s without a run_until: the watchdog ends

enum WatchState { WD_STOPPED = 0, WD_RUNNING = 1, WD_OFF = 2 };

struct Guard {
  bool installed = false;
  pthread_t runner{};
  void* runner_tp = nullptr;   // its thread pointer (%fs): one instruction to compare
  struct sigaction prev[kNumFaults + 1];   // + the hang signal
  int hang_sig = 0;
  double hang_s = 10.0;
  // set by the handler (async-signal-safe: plain fields), read by run_until
  volatile sig_atomic_t fault_sig = 0;
  void* fault_addr = nullptr;
  volatile sig_atomic_t hang_pending = 0;
  char text[200] = {0};   // guard_crash's message (fault_sig -1)
  // watchdog (it counts run_until calls on g.st.steps)
  std::atomic<int> wd_state{WD_STOPPED};
};

// On the heap, made at the first run_until: the fast-forward compares the
// module's writable memory, where only this pointer is, set before the
// first pass and constant after (the watchdog's writes land on the heap).
Guard* G_ = nullptr;

int slot(int sig) {
  for (int i = 0; i < kNumFaults; i++)
    if (kFaults[i] == sig) return i;
  return kNumFaults;   // the hang signal
}

bool this_boards(int sig) {
  if (G_ == nullptr) return false;
  if (!__atomic_load_n(&g.ff.in_fiber, __ATOMIC_RELAXED)) return false;
  if (G_->runner_tp == nullptr || __builtin_thread_pointer() != G_->runner_tp) return false;
  return sig != G_->hang_sig || G_->hang_pending;
}

void on_signal(int sig, siginfo_t* si, void* uc) {
  if (this_boards(sig)) {
    if (g.ff.probing) {
      // a speculative pass (ff.cpp) ran into it: the probe fails like at a
      // change, and the pass runs for real at its own instant (and fails
      // there, at the right virtual time). The jump leaves the handler, so
      // the signal is unblocked first.
      G_->hang_pending = 0;
      sigset_t s;
      sigemptyset(&s);
      sigaddset(&s, sig);
      pthread_sigmask(SIG_UNBLOCK, &s, nullptr);
      probe_abort();
    }
    G_->fault_addr = si ? si->si_addr : nullptr;
    G_->fault_sig = sig;
    // the jump leaves the handler (the fiber switch keeps no signal mask)
    sigset_t s;
    sigemptyset(&s);
    sigaddset(&s, sig);
    pthread_sigmask(SIG_UNBLOCK, &s, nullptr);
    fiber_escape();   // does not return
  }
  const struct sigaction& p = G_->prev[slot(sig)];
  if (p.sa_flags & SA_SIGINFO) {
    if (p.sa_sigaction) p.sa_sigaction(sig, si, uc);
    return;
  }
  if (p.sa_handler == SIG_IGN) return;
  if (p.sa_handler == SIG_DFL) {
    if (sig == G_->hang_sig) return;   // a late hang signal (the fiber moved on): nothing to do
    // the default action, as if no board were loaded: re-raised, it is
    // delivered when this handler returns (a fault re-executes and traps again)
    sigaction(sig, &p, nullptr);
    raise(sig);
    return;
  }
  p.sa_handler(sig);
}

// an alternate signal stack on the runner thread, unless it has one (Python's
// faulthandler gives the main thread one): a stack overflow lands in the
// guard page with no stack left to run a handler on
void ensure_altstack() {
  stack_t cur;
  if (sigaltstack(nullptr, &cur) == 0 && !(cur.ss_flags & SS_DISABLE)) return;
  const size_t size = 64 * 1024;
  void* mem = mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (mem == MAP_FAILED) return;   // then a stack overflow kills the process, as before
  stack_t ss;
  ss.ss_sp = mem;
  ss.ss_size = size;
  ss.ss_flags = 0;
  if (sigaltstack(&ss, nullptr) != 0) munmap(mem, size);
}

uint64_t progress() {
  return __atomic_load_n(&g.now, __ATOMIC_RELAXED) + __atomic_load_n(&g.st.yields, __ATOMIC_RELAXED) +
         __atomic_load_n(&g.st.isr_calls, __ATOMIC_RELAXED);
}

void* watchdog(void*) {
  uint64_t seen = progress(), enters = __atomic_load_n(&g.st.steps, __ATOMIC_RELAXED);
  int still = 0, idle = 0;
  const int limit = (int)(G_->hang_s * 1e9 / kSampleNs + 0.5);
  for (;;) {
    struct timespec ts = {0, kSampleNs};
    nanosleep(&ts, nullptr);
    uint64_t e = __atomic_load_n(&g.st.steps, __ATOMIC_RELAXED);
    if (!__atomic_load_n(&g.ff.in_fiber, __ATOMIC_RELAXED)) {
      still = 0;
      idle = (e == enters) ? idle + 1 : 0;
      enters = e;
      if (idle >= kIdleSamples) {
        G_->wd_state.store(WD_STOPPED);
        // a run that started meanwhile may have seen RUNNING and not started
        // a new watchdog: carry on for it
        if (__atomic_load_n(&g.st.steps, __ATOMIC_SEQ_CST) == enters) return nullptr;
        int expect = WD_STOPPED;
        if (!G_->wd_state.compare_exchange_strong(expect, WD_RUNNING)) return nullptr;   // a new one runs
        idle = 0;
      }
      continue;
    }
    idle = 0;
    enters = e;
    uint64_t p = progress();
    if (p != seen) {
      seen = p;
      still = 0;
      G_->hang_pending = 0;   // it moved: a hang signal still on its way is late
      continue;
    }
    // A probe (ff.cpp: a speculative pass) stuck for a sample is aborted,
    // which is always safe (the pass is then taken as not idle and runs for
    // real at its instant); a real pass is ended after `limit` samples. Again
    // every `limit` while stuck: the stuck pass may follow aborted probes
    // with no progress in between.
    bool probing = __atomic_load_n(&g.ff.probing, __ATOMIC_RELAXED);
    ++still;
    if ((probing || still % limit == 0) && G_->runner_tp) {
      G_->hang_pending = 1;
      pthread_kill(G_->runner, G_->hang_sig);
    }
  }
}

void start_watchdog() {
  int expect = WD_STOPPED;
  if (!G_->wd_state.compare_exchange_strong(expect, WD_RUNNING)) return;
  pthread_attr_t a;
  pthread_attr_init(&a);
  pthread_attr_setdetachstate(&a, PTHREAD_CREATE_DETACHED);
  pthread_attr_setstacksize(&a, 64 * 1024);
  pthread_t t;
  if (pthread_create(&t, &a, watchdog, nullptr) != 0) G_->wd_state.store(WD_STOPPED);
  pthread_attr_destroy(&a);
}

// a child of fork() has no watchdog thread: its first run_until starts one
void after_fork_in_child() {
  if (G_ && G_->wd_state.load() == WD_RUNNING) G_->wd_state.store(WD_STOPPED);
}

void install() {
  G_->installed = true;
  pthread_atfork(nullptr, nullptr, after_fork_in_child);
  const char* h = getenv("RTOD_FIRMWARE_HANG_S");
  if (h && *h) {
    char* end = nullptr;
    double v = strtod(h, &end);
    if (end && *end == '\0' && v >= 0) G_->hang_s = v;
    else fprintf(stderr, "rtod: RTOD_FIRMWARE_HANG_S=%s is not a number of seconds >= 0; using %g\n", h, G_->hang_s);
  }
  G_->hang_sig = SIGRTMIN + 7;
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_sigaction = on_signal;
  sa.sa_flags = SA_SIGINFO | SA_ONSTACK | SA_RESTART;
  sigemptyset(&sa.sa_mask);
  for (int i = 0; i < kNumFaults; i++) sigaction(kFaults[i], &sa, &G_->prev[i]);
  if (G_->hang_s > 0) sigaction(G_->hang_sig, &sa, &G_->prev[kNumFaults]);
}

const char* signal_text(int sig) {
  switch (sig) {
    case SIGSEGV: return "segmentation fault (SIGSEGV)";
    case SIGBUS: return "bus error (SIGBUS)";
    case SIGFPE: return "arithmetic fault (SIGFPE, e.g. an integer division by zero)";
    case SIGILL: return "illegal instruction (SIGILL)";
    case SIGABRT: return "abort (SIGABRT)";
    default: return "signal";
  }
}

}  // namespace

// the first run_until of this module copy on a thread (installs the handlers
// once, gives the thread an alternate signal stack)
__attribute__((noinline)) static void guard_new_runner(void* tp) {
  if (G_ == nullptr) G_ = new Guard();
  if (!G_->installed) {
    install();
    if (G_->hang_s <= 0) G_->wd_state.store(WD_OFF);
  }
  ensure_altstack();
  G_->runner = pthread_self();
  G_->runner_tp = tp;
}

void guard_enter() {
  void* tp = __builtin_thread_pointer();
  if (__builtin_expect(G_ == nullptr || tp != G_->runner_tp, 0)) guard_new_runner(tp);
  if (__builtin_expect(G_->wd_state.load(std::memory_order_relaxed) == WD_STOPPED, 0)) start_watchdog();
}

void guard_crash(const char* msg) {
  if (G_ == nullptr) G_ = new Guard();
  snprintf(G_->text, sizeof G_->text, "%s", msg);
  G_->fault_sig = -1;
  fiber_escape();
}

bool guard_take_fault(std::string& msg) {
  if (G_ == nullptr) return false;
  int sig = G_->fault_sig;
  if (!sig) return false;
  G_->fault_sig = 0;
  char buf[200];
  if (sig == -1) {
    msg = G_->text;
    return true;
  }
  if (sig == G_->hang_sig) {
    snprintf(buf, sizeof buf,
             "hang: no Arduino call for %g s of wall time (a loop that never calls the Arduino API?"
             " RTOD_FIRMWARE_HANG_S sets the limit)",
             G_->hang_s);
  } else if (sig == SIGSEGV || sig == SIGBUS) {
    uintptr_t a = (uintptr_t)G_->fault_addr;
    const char* where = "";
    uintptr_t lo = (uintptr_t)fiber_guard_begin(), hi = lo + fiber_guard_size();
    if (lo && a >= lo && a < hi) where = ": the firmware's stack overflowed (its guard page)";
    snprintf(buf, sizeof buf, "%s at address 0x%llx%s", signal_text(sig), (unsigned long long)a, where);
  } else {
    snprintf(buf, sizeof buf, "%s", signal_text(sig));
  }
  msg = buf;
  return true;
}


}  // namespace rtod
