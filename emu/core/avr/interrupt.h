// avr/interrupt.h - native stand-in: cli()/sei() map to the core's
// noInterrupts()/interrupts().
#ifndef RTOD_AVR_INTERRUPT_H
#define RTOD_AVR_INTERRUPT_H
void interrupts(void);
void noInterrupts(void);
#define sei() interrupts()
#define cli() noInterrupts()
#endif
