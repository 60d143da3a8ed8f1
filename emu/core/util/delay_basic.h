// util/delay_basic.h - avr-libc's counted loops: 3 (8-bit) and 4 (16-bit)
// cycles of 62.5 ns per count on the ROMEO, in virtual time.
#ifndef RTOD_UTIL_DELAY_BASIC_H
#define RTOD_UTIL_DELAY_BASIC_H
#include <stdint.h>
extern "C++" void rtod_delay_ns(uint64_t ns);
static inline void _delay_loop_1(uint8_t n) { rtod_delay_ns((uint64_t)(n ? n : 256) * 3 * 625 / 10); }
static inline void _delay_loop_2(uint16_t n) { rtod_delay_ns((uint64_t)(n ? n : 65536) * 4 * 625 / 10); }
#endif
