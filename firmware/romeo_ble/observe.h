// Observation hook of the rig's native core: the inputs of a firmware
// decision that a few microseconds can flip, reported with the virtual
// instant they were made at (rtod_emu.decisions turns them into margins).
//
// On the AVR (and any build that is not the rig's native core) the macro
// expands to nothing: the ELF that gets flashed has no trace of it. The
// rig's simavr tier reads the same inputs from the ELF itself (a PC probe at
// MaxHits::push, docs/fidelity.md "Decision margins").
#ifndef ROMEO_OBSERVE_H
#define ROMEO_OBSERVE_H

#include <stdint.h>

// what is observed (rtod_emu.decisions.OBS_*)
#define RTOD_OBS_MAXHITS 1   // a = the reading pushed, b = the filter's first, c = its hits before the push

#if defined(RTOD_NATIVE)
// emu/core/core.cpp: records (now, point, a, b, c); charges no time and
// changes nothing the firmware can see
extern "C" void rtod_observe(uint8_t point, uint32_t a, uint32_t b, uint32_t c);
#define RTOD_OBSERVE(point, a, b, c) rtod_observe((point), (a), (b), (c))
#else
#define RTOD_OBSERVE(point, a, b, c) ((void)0)
#endif

#endif  // ROMEO_OBSERVE_H
