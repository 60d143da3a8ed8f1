// util/atomic.h - native stand-in for avr-libc's ATOMIC_BLOCK.
#ifndef RTOD_UTIL_ATOMIC_H
#define RTOD_UTIL_ATOMIC_H
#include <stdint.h>
void interrupts(void);
void noInterrupts(void);
uint8_t rtod_irq_enabled(void);
static inline void rtod_atomic_restore(const uint8_t* s) { if (*s) interrupts(); else noInterrupts(); }
static inline void rtod_atomic_forceon(const uint8_t*) { interrupts(); }
static inline uint8_t rtod_atomic_cli(void) { noInterrupts(); return 1; }
#define ATOMIC_BLOCK(type) for (type, rtod_todo_ = rtod_atomic_cli(); rtod_todo_; rtod_todo_ = 0)
#define ATOMIC_RESTORESTATE uint8_t rtod_sreg_ __attribute__((__cleanup__(rtod_atomic_restore))) = rtod_irq_enabled()
#define ATOMIC_FORCEON uint8_t rtod_sreg_ __attribute__((__cleanup__(rtod_atomic_forceon))) = 1
#endif
