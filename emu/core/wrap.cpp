// wrap.cpp - the heap and rand() seen by the firmware (linked with
// -Wl,--wrap=...: every call from this module's code comes here first).
//
// Their state lives outside the memory the fast-forward compares (libc's
// heap, the generators' seeds in the board object), so a loop() pass that
// touches them is never idle: while the firmware runs, each call is a
// mutate() (which aborts a probe before the call happens). Calls from
// Python glue (outside the fiber) are not counted.
//
// rand()/random() are the target libc's generators, with their state in the
// board (libc's own would be one sequence shared by every board loaded in
// the process, so a board's numbers would depend on what ran before it):
//  - ROMEO (avr-libc): the Park-Miller "minimal standard" generator,
//    x' = 16807 x mod (2^31 - 1) computed with Schrage's method, seed 0
//    replaced by 123459876; rand() returns x' mod 0x8000 (RAND_MAX 0x7FFF),
//    random() x' (RANDOM_MAX 0x7FFFFFFF); separate seeds, both starting at 1.
//  - HUZZAH32 (newlib): the 64-bit LCG x' = x * 6364136223846793005 + 1,
//    returning bits 32..62 (RAND_MAX 0x7FFFFFFF); random() the same
//    generator with its own seed (both start at 1).
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include <new>

#include "rtod_core.h"

using rtod::g;

static inline void touched() {
  if (g.ff.in_fiber) rtod::mutate();
}

#if defined(RTOD_BOARD_ROMEO)
// avr-libc's generator on 32-bit signed arithmetic (its state is an
// unsigned long seed; values stay in [1, 2^31 - 2])
static uint32_t park_miller(uint64_t* state) {
  int32_t x = (int32_t)(uint32_t)*state;
  if (x == 0) x = 123459876;
  const int32_t hi = x / 127773, lo = x % 127773;
  x = 16807 * lo - 2836 * hi;
  if (x < 0) x += 0x7fffffff;
  *state = (uint32_t)x;
  return (uint32_t)x;
}
#else
static uint32_t lcg64(uint64_t* state) {
  *state = *state * 6364136223846793005ULL + 1;
  return (uint32_t)((*state >> 32) & 0x7fffffffu);
}
#endif

extern "C" {
void* __real_malloc(size_t);
void* __real_calloc(size_t, size_t);
void* __real_realloc(void*, size_t);
void __real_free(void*);
void* __real__Znwm(size_t);
void* __real__Znam(size_t);
void __real__ZdlPv(void*);
void __real__ZdaPv(void*);
void __real__ZdlPvm(void*, size_t);
void __real__ZdaPvm(void*, size_t);

void* __wrap_malloc(size_t n) { touched(); return __real_malloc(n); }
void* __wrap_calloc(size_t a, size_t b) { touched(); return __real_calloc(a, b); }
void* __wrap_realloc(void* p, size_t n) { touched(); return __real_realloc(p, n); }
void __wrap_free(void* p) { if (p) touched(); __real_free(p); }
int __wrap_rand(void) {
  touched();
#if defined(RTOD_BOARD_ROMEO)
  return (int)(park_miller(&g.rand_next) % 0x8000u);
#else
  return (int)lcg64(&g.rand_next);
#endif
}
void __wrap_srand(unsigned s) {
  touched();
#if defined(RTOD_BOARD_ROMEO)
  g.rand_next = (uint16_t)s;   // avr-libc's srand() takes a 16-bit unsigned int
#else
  g.rand_next = s;
#endif
}
long __wrap_random(void) {
  touched();
#if defined(RTOD_BOARD_ROMEO)
  return (long)park_miller(&g.random_next);
#else
  return (long)lcg64(&g.random_next);
#endif
}
void __wrap_srandom(unsigned s) { touched(); g.random_next = (uint32_t)s; }
void* __wrap__Znwm(size_t n) { touched(); return __real__Znwm(n); }
void* __wrap__Znam(size_t n) { touched(); return __real__Znam(n); }
void __wrap__ZdlPv(void* p) { if (p) touched(); __real__ZdlPv(p); }
void __wrap__ZdaPv(void* p) { if (p) touched(); __real__ZdaPv(p); }
void __wrap__ZdlPvm(void* p, size_t n) { if (p) touched(); __real__ZdlPvm(p, n); }
void __wrap__ZdaPvm(void* p, size_t n) { if (p) touched(); __real__ZdaPvm(p, n); }
}

// ------------------------------------------------ abort() and assert()
// The firmware's own abort() and failed assert() end the board with a
// message (guard.cpp), as a C++ exception from the firmware does; called
// from Python glue (outside the fiber) they are libc's. In a probe they are
// a change like any other (the pass then runs for real at its instant).
extern "C" {
[[noreturn]] void __real_abort(void);
[[noreturn]] void __real___assert_fail(const char* expr, const char* file, unsigned int line, const char* fn);

[[noreturn]] void __wrap_abort(void) {
  touched();
  if (g.ff.in_fiber) rtod::guard_crash("abort() called by the firmware");
  __real_abort();
}

[[noreturn]] void __wrap___assert_fail(const char* expr, const char* file, unsigned int line, const char* fn) {
  touched();
  if (g.ff.in_fiber) {
    char msg[200];
    snprintf(msg, sizeof msg, "assertion failed: %s (%s:%u, %s)", expr, file, line, fn);
    rtod::guard_crash(msg);
  }
  __real___assert_fail(expr, file, line, fn);
}
}
