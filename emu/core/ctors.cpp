// ctors.cpp - the firmware's global constructors run on the board, at power-on.
//
// On the chip, C++ constructors and dynamic initialisers run in the C
// runtime before main() (AVR: __do_global_ctors, then init() starts timer0;
// ESP32: before app_main), so a library may call millis() (0 there) or
// pinMode() from a global object's constructor (LiquidCrystal, Stepper,
// OneWire, PID_v1 do). In a native module they would run inside dlopen(),
// before any board exists to take the calls: outside the fiber the core has
// no context to charge time against, and a fault in one ended the whole
// process (no guard, no firmware_error).
//
// So the module's default-priority entries of .init_array (the sketch's,
// its libraries', the core's unprioritised ones) are taken out of the
// loader's hands: a constructor of priority 103, which the loader calls
// after the core's prioritised objects (the board `g` 101, Serial and the
// libraries' models 102) and before every default one, copies the
// remaining entries into a list and overwrites them with a no-op; the fiber
// runs the list first thing (core.cpp fiber_main), before init() would. A
// fault or a C++ exception there is the board's crash at t = 0, and Arduino
// calls act and charge as anywhere on the fiber. The entries are found
// through the module's own dynamic section (DT_INIT_ARRAY); .init_array is
// in RELRO, so it is made writable for the patch and read-only again.
#include <dlfcn.h>
#include <link.h>
#include <stdint.h>
#include <sys/mman.h>
#include <unistd.h>

#include <vector>

#include "rtod_core.h"

// _DYNAMIC: the module's own dynamic section (<link.h> declares it; the linker defines it)

namespace rtod {

namespace {

typedef void (*InitFn)(int, char**, char**);

std::vector<InitFn>* g_deferred = nullptr;   // heap: not part of the memory the fast-forward compares

void deferred_noop(int, char**, char**) {}

__attribute__((constructor(103))) void take_constructors() {
  Dl_info info;
  if (!dladdr((void*)&take_constructors, &info) || !info.dli_fbase) return;
  uintptr_t base = (uintptr_t)info.dli_fbase;
  uintptr_t arr = 0;
  size_t size = 0;
  for (ElfW(Dyn)* d = _DYNAMIC; d->d_tag != DT_NULL; d++) {
    if (d->d_tag == DT_INIT_ARRAY) arr = d->d_un.d_ptr;
    if (d->d_tag == DT_INIT_ARRAYSZ) size = d->d_un.d_val;
  }
  if (!arr || !size) return;
  if (arr < base) arr += base;   // the loader may or may not have relocated it in place
  InitFn* fns = (InitFn*)arr;
  size_t n = size / sizeof(InitFn), self = n;
  for (size_t i = 0; i < n; i++)
    if (fns[i] == (InitFn)(void*)&take_constructors) self = i;
  if (self + 1 >= n) return;
  long page = sysconf(_SC_PAGESIZE);
  uintptr_t lo = (uintptr_t)&fns[self + 1] & ~(uintptr_t)(page - 1);
  uintptr_t hi = ((uintptr_t)&fns[n] + page - 1) & ~(uintptr_t)(page - 1);
  if (mprotect((void*)lo, hi - lo, PROT_READ | PROT_WRITE) != 0) return;   // they then run at load, as before
  g_deferred = new std::vector<InitFn>(fns + self + 1, fns + n);
  for (size_t i = self + 1; i < n; i++) fns[i] = deferred_noop;
  mprotect((void*)lo, hi - lo, PROT_READ);
}

}  // namespace

void run_global_constructors() {
  if (!g_deferred) return;
  std::vector<InitFn> fns = *g_deferred;   // kept: a reboot (ESP.restart) runs them again
  for (InitFn f : fns) f(0, nullptr, nullptr);
}

}  // namespace rtod
