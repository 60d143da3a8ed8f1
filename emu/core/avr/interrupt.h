// avr/interrupt.h - native stand-in: cli()/sei() map to the core's
// noInterrupts()/interrupts(); ISR(vector) defines the handler the core
// calls for a modelled interrupt (ROMEO: INT0/INT1, timer1; avr_regs.cpp).
// The vector attributes (ISR_BLOCK, ISR_NOBLOCK, ISR_NAKED) are accepted and
// ignored: an ISR runs with interrupts masked and never nests on the rig.
#ifndef RTOD_AVR_INTERRUPT_H
#define RTOD_AVR_INTERRUPT_H
#include "io.h"   // the vector names, as avr-libc's
#ifdef __cplusplus
extern "C++" {
void interrupts(void);
void noInterrupts(void);
}
#define RTOD_ISR_LINKAGE extern "C"
#else
#define RTOD_ISR_LINKAGE
#endif
#define sei() interrupts()
#define cli() noInterrupts()
#define ISR_BLOCK
#define ISR_NOBLOCK
#define ISR_NAKED
#define ISR_FLATTEN
#define ISR_NOTHROW
#define ISR(vector, ...) RTOD_ISR_LINKAGE void vector(void) __attribute__((used)); RTOD_ISR_LINKAGE void vector(void)
#define SIGNAL(vector) ISR(vector)
#define EMPTY_INTERRUPT(vector) ISR(vector) {}
#define ISR_ALIASOF(v)
#define reti() return
#define BADISR_vect __vector_default
#endif
