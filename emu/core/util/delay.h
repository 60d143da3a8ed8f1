// util/delay.h - avr-libc's busy waits, in virtual time: the duration as
// written (avr-libc rounds it to whole cycles at F_CPU), charged like
// delay()/delayMicroseconds() (the core's waits: ISRs run meanwhile).
#ifndef RTOD_UTIL_DELAY_H
#define RTOD_UTIL_DELAY_H
#include <stdint.h>
#ifdef __cplusplus
extern "C++" void rtod_delay_ns(uint64_t ns);
static inline void _delay_us(double us) { rtod_delay_ns(us > 0 ? (uint64_t)(us * 1000.0 + 0.5) : 0); }
static inline void _delay_ms(double ms) { rtod_delay_ns(ms > 0 ? (uint64_t)(ms * 1e6 + 0.5) : 0); }
#endif
#endif
