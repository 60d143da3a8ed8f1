// wrap.cpp - the heap and rand() seen by the firmware (linked with
// -Wl,--wrap=...: every call from this module's code comes here first).
//
// Their state lives outside the memory the fast-forward compares (libc's
// heap, rand()'s seed), so a loop() pass that touches them is never idle:
// while the firmware runs, each call is a mutate() (which aborts a probe
// before the call happens). Calls from Python glue (outside the fiber) are
// not counted.
#include <stddef.h>
#include <stdlib.h>

#include <new>

#include "rtod_core.h"

using rtod::g;

static inline void touched() {
  if (g.ff.in_fiber) rtod::mutate();
}

extern "C" {
void* __real_malloc(size_t);
void* __real_calloc(size_t, size_t);
void* __real_realloc(void*, size_t);
void __real_free(void*);
int __real_rand(void);
void __real_srand(unsigned);
long __real_random(void);
void __real_srandom(unsigned);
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
int __wrap_rand(void) { touched(); return __real_rand(); }
void __wrap_srand(unsigned s) { touched(); __real_srand(s); }
long __wrap_random(void) { touched(); return __real_random(); }
void __wrap_srandom(unsigned s) { touched(); __real_srandom(s); }
void* __wrap__Znwm(size_t n) { touched(); return __real__Znwm(n); }
void* __wrap__Znam(size_t n) { touched(); return __real__Znam(n); }
void __wrap__ZdlPv(void* p) { if (p) touched(); __real__ZdlPv(p); }
void __wrap__ZdaPv(void* p) { if (p) touched(); __real__ZdaPv(p); }
void __wrap__ZdlPvm(void* p, size_t n) { if (p) touched(); __real__ZdlPvm(p, n); }
void __wrap__ZdaPvm(void* p, size_t n) { if (p) touched(); __real__ZdaPvm(p, n); }
}
