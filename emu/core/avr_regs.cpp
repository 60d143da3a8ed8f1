// avr_regs.cpp - the ATmega328P's registers on the board (ROMEO; avr/io.h,
// avr_regs.h; emu/core/README.md "The register model").
//
// Modelled: GPIO (DDRx/PORTx/PINx act on the pins as pinMode/digitalWrite/
// digitalRead do, without their cost: a register access is one cycle),
// SREG's I bit (the interrupt flag: `s = SREG; cli(); ...; SREG = s;`),
// INT0/INT1 (EICRA/EIMSK/EIFR: an ISR(INT0_vect) on D2's edges), timer1
// (TCCR1A/B, TCNT1, OCR1A/B, ICR1, TIMSK1, TIFR1): the counter is a
// function of virtual time at the programmed prescaler and waveform mode
// (normal, CTC, fast and phase-correct PWM tops), and each enabled
// interrupt whose ISR the sketch defines (TIMER1_COMPA/COMPB/OVF/CAPT_vect)
// is a board timer at its compare instant, run as an ISR (interrupts
// permitting, else pending in TIFR1 until they are). Not modelled: the
// output-compare pins (COM1x), input capture from ICP1, OCR double
// buffering in the PWM modes, flags of interrupts that are not enabled.
// Every other register is a byte of rtod_avr_io (its value after reset and
// the AVR core's init()), which keeps what is written and acts on nothing.
#if defined(RTOD_BOARD_ROMEO)
#include <avr/io.h>

#include "Arduino.h"
#include "library_state.h"
#include "rtod_core.h"

extern "C" {
volatile uint8_t rtod_avr_io[0x100] = {
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0x00
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0x10
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0x20
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0x30
    0x00, 0x00, 0x00, 0x00, 0x03, 0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0x40
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xFF, 0x08, 0x80,  // 0x50
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x00,  // 0x60
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x87, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0x70
    0x01, 0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0x80
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0x90
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0xA0
    0x01, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xF8, 0xFE, 0xFF, 0x00, 0x00, 0x00, 0x00,  // 0xB0
    0x20, 0x00, 0x06, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0xC0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0xD0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0xE0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // 0xF0
};
// the sketch's ISRs, if it defines them (ISR(), avr/interrupt.h)
void __vector_1(void) __attribute__((weak, visibility("hidden")));    // INT0
void __vector_2(void) __attribute__((weak, visibility("hidden")));    // INT1
void __vector_10(void) __attribute__((weak, visibility("hidden")));   // TIMER1_CAPT
void __vector_11(void) __attribute__((weak, visibility("hidden")));   // TIMER1_COMPA
void __vector_12(void) __attribute__((weak, visibility("hidden")));   // TIMER1_COMPB
void __vector_13(void) __attribute__((weak, visibility("hidden")));   // TIMER1_OVF
}

using namespace rtod;

namespace rtod_avr {

namespace {

// ---------------------------------------------------------------- GPIO
// port B = D8..D13 (bits 0..5), C = A0..A5 = D14..D19, D = D0..D7
int port_pin(int port, int bit) {
  if (port == 0) return bit < 6 ? 8 + bit : -1;
  if (port == 1) return bit < 6 ? 14 + bit : -1;
  return bit;
}

bool irq_on() { return g.irq_enabled && !g.in_isr; }

void charge_io() { charge_ns(g.costs[C_irq_toggle]); }   // one cycle, as irq_toggle

uint8_t latch_of(const Pin& p) { return p.mode == RM_OUTPUT ? p.out : (p.mode == RM_INPUT_PULLUP ? 1 : 0); }

void set_pin(int pin, bool ddr, uint8_t latch) {
  Pin& p = g.pins[pin];
  uint8_t mode = ddr ? RM_OUTPUT : (latch ? RM_INPUT_PULLUP : RM_INPUT);
  if (mode != p.mode) {
    mutate();
    p.mode = mode;
    log_pin(pin, K_MODE, mode);
  }
  if (p.out != latch) {
    mutate();
    p.out = latch;
    if (ddr) {
      log_pin(pin, K_LEVEL, latch);
      if (p.watch) {
        g.watch_hit = true;
        g.st.watch_stops++;
        suspend();
      }
    }
  }
}

uint8_t gpio_read(int port, int kind) {   // kind 0 PIN, 1 DDR, 2 PORT
  uint8_t v = 0;
  for (int b = 0; b < 8; b++) {
    int pin = port_pin(port, b);
    if (pin < 0) continue;
    const Pin& p = g.pins[pin];
    int bit = kind == 0 ? pin_level(pin) : kind == 1 ? p.mode == RM_OUTPUT : latch_of(p);
    if (bit) v |= (uint8_t)(1u << b);
  }
  return v;
}

void gpio_write(int port, int kind, uint8_t v) {
  for (int b = 0; b < 8; b++) {
    int pin = port_pin(port, b);
    if (pin < 0) continue;
    const Pin& p = g.pins[pin];
    bool ddr = p.mode == RM_OUTPUT;
    uint8_t latch = latch_of(p);
    bool bit = (v >> b) & 1;
    if (kind == 0) {
      if (bit) latch ^= 1;   // writing 1 to PINx toggles PORTx
    } else if (kind == 1) {
      ddr = bit;
    } else {
      latch = bit;
    }
    set_pin(pin, ddr, latch);
  }
}

// ------------------------------------------------------- INT0 / INT1
uint8_t eicra = 0;
void (*int_vector(int n))() { return n == 0 ? __vector_1 : __vector_2; }

void ext_apply(int n, bool enable) {
  int pin = n == 0 ? 2 : 3;
  Irq& q = g.irqs[pin];
  int isc = (eicra >> (2 * n)) & 3;
  void (*v)() = int_vector(n);
  mutate();
  if (enable && v && isc != 0) {   // ISC 00 (low level) is not modelled
    q.fn = v;
    q.mode = isc == 1 ? 3 : (isc == 2 ? 2 : 1);
  } else if (!enable && q.fn) {
    q.fn = nullptr;
    if (q.pending) {
      q.pending = false;
      g.npending--;
    }
  }
}

uint8_t eimsk_read() { return (g.irqs[2].fn ? 1 : 0) | (g.irqs[3].fn ? 2 : 0); }

// ------------------------------------------------------------- timer1
struct Timer1 {
  uint8_t tccr1a = 0x01, tccr1b = 0x03;   // as the AVR core's init() leaves them (8-bit phase-correct PWM, /64)
  uint8_t timsk1 = 0, tifr1 = 0;
  uint16_t ocr1a = 0, ocr1b = 0, icr1 = 0;
  uint64_t base_t = 0, base_pos = 0;      // position in the period at base_t (a tick instant)
  uint32_t gen = 0;                        // a scheduled instant of an older programming is ignored
};
Timer1 t1;

enum { S_CAPT = 0, S_COMPA = 1, S_COMPB = 2, S_OVF = 3 };
const uint8_t kFlag[4] = {1u << ICF1, 1u << OCF1A, 1u << OCF1B, 1u << TOV1};
void (*t1_vector(int s))() { return s == S_CAPT ? __vector_10 : s == S_COMPA ? __vector_11 : s == S_COMPB ? __vector_12 : __vector_13; }

int wgm() { return ((t1.tccr1b >> 3) & 3) << 2 | (t1.tccr1a & 3); }
uint64_t prescale() {
  static const uint16_t k[8] = {0, 1, 8, 64, 256, 1024, 0, 0};   // 6, 7: clock on T1, not modelled
  return k[t1.tccr1b & 7];
}
bool dual() { int m = wgm(); return (m >= 1 && m <= 3) || (m >= 8 && m <= 11); }
uint32_t top() {
  switch (wgm()) {
    case 1: case 5: return 0xFF;
    case 2: case 6: return 0x1FF;
    case 3: case 7: return 0x3FF;
    case 4: case 9: case 11: case 15: return t1.ocr1a;
    case 8: case 10: case 12: case 14: return t1.icr1;
    default: return 0xFFFF;
  }
}
uint64_t period() {
  uint64_t p = dual() ? 2ull * top() : top() + 1ull;
  return p ? p : 1;
}
// a tick is prescale cycles of 62.5 ns: 125 * prescale half-nanoseconds
uint64_t ticks_at(uint64_t t) {
  uint64_t ps = prescale();
  return ps && t > t1.base_t ? (t - t1.base_t) * 2 / (ps * 125) : 0;
}
uint64_t tick_time(uint64_t k) { return t1.base_t + (k * prescale() * 125 + 1) / 2; }
uint64_t pos_at(uint64_t k) { return (t1.base_pos + k) % period(); }
uint16_t count_of(uint64_t pos) { return (uint16_t)(dual() && pos > top() ? period() - pos : pos); }

void sync() {   // re-base at the last tick (the grid of the running prescaler)
  if (prescale()) {
    uint64_t k = ticks_at(g.now);
    t1.base_pos = pos_at(k);
    t1.base_t = tick_time(k);
  } else {
    t1.base_t = g.now;
  }
}

// positions of the period at which source s raises its flag
int residues(int s, uint64_t out[2]) {
  uint32_t tp = top();
  int m = wgm();
  bool fast = m == 5 || m == 6 || m == 7 || m == 14 || m == 15;
  uint64_t p = period();
  if (s == S_COMPA || s == S_COMPB) {
    uint32_t v = s == S_COMPA ? t1.ocr1a : t1.ocr1b;
    if (v > tp) return 0;
    out[0] = v;
    if (dual() && v > 0 && v < tp) { out[1] = p - v; return 2; }
    return 1;
  }
  if (s == S_OVF) {
    if (dual()) { out[0] = 0; return 1; }
    if (fast) { out[0] = tp; return 1; }
    if (tp == 0xFFFF) { out[0] = 0; return 1; }
    return 0;
  }
  if (m == 8 || m == 10 || m == 12 || m == 14) { out[0] = tp; return 1; }   // ICF1 at TOP when ICR1 is TOP
  return 0;
}

bool armed(int s) {
  static const uint8_t kEnable[4] = {1u << ICIE1, 1u << OCIE1A, 1u << OCIE1B, 1u << TOIE1};
  return (t1.timsk1 & kEnable[s]) && t1_vector(s);
}

void t1_event(int gen, int);

void t1_schedule() {
  t1.gen++;
  if (!prescale()) return;
  uint64_t p = period(), kf = ticks_at(g.now) + 1, best = ~0ull;
  for (int s = 0; s < 4; s++) {
    if (!armed(s)) continue;
    uint64_t r[2];
    int n = residues(s, r);
    for (int i = 0; i < n; i++) {
      uint64_t here = (t1.base_pos + kf) % p;
      uint64_t k = kf + (r[i] + p - here) % p;
      if (k < best) best = k;
    }
  }
  if (best != ~0ull) schedule_call(tick_time(best), t1_event, (int)t1.gen, 0);
}

void t1_service() {
  while (g.irq_enabled && !g.in_isr) {
    int s = 0;
    for (; s < 4; s++)
      if ((t1.tifr1 & kFlag[s]) && armed(s)) break;
    if (s == 4) break;
    t1.tifr1 &= (uint8_t)~kFlag[s];   // cleared as the vector is taken
    run_handler(t1_vector(s));
  }
}

void t1_event(int gen, int) {
  if ((uint32_t)gen != t1.gen) return;
  mutate();
  uint64_t k = ticks_at(g.now), pos = pos_at(k);
  for (int s = 0; s < 4; s++) {
    if (!armed(s)) continue;
    uint64_t r[2];
    int n = residues(s, r);
    for (int i = 0; i < n; i++)
      if (r[i] == pos) t1.tifr1 |= kFlag[s];
  }
  t1_schedule();
  vector_service = t1_service;
  t1_service();
}

}  // namespace

uint16_t reg_read(RegId r) {
  charge_io();
  switch (r) {
    case R_PINB: return gpio_read(0, 0);
    case R_DDRB: return gpio_read(0, 1);
    case R_PORTB: return gpio_read(0, 2);
    case R_PINC: return gpio_read(1, 0);
    case R_DDRC: return gpio_read(1, 1);
    case R_PORTC: return gpio_read(1, 2);
    case R_PIND: return gpio_read(2, 0);
    case R_DDRD: return gpio_read(2, 1);
    case R_PORTD: return gpio_read(2, 2);
    case R_EIMSK: return eimsk_read();
    case R_EICRA: return eicra;
    case R_EIFR: return (g.irqs[2].pending ? 1 : 0) | (g.irqs[3].pending ? 2 : 0);
    case R_SREG: return irq_on() ? 0x80 : 0;
    case R_TCCR1A: return t1.tccr1a;
    case R_TCCR1B: return t1.tccr1b;
    case R_TIMSK1: return t1.timsk1;
    case R_TIFR1: return t1.tifr1;
    case R_TCNT1: return count_of(pos_at(ticks_at(g.now)));
    case R_ICR1: return t1.icr1;
    case R_OCR1A: return t1.ocr1a;
    case R_OCR1B: return t1.ocr1b;
  }
  return 0;
}

void reg_write(RegId r, uint16_t v) {
  charge_io();
  uint8_t b8 = (uint8_t)v;
  switch (r) {
    case R_PINB: gpio_write(0, 0, b8); break;
    case R_DDRB: gpio_write(0, 1, b8); break;
    case R_PORTB: gpio_write(0, 2, b8); break;
    case R_PINC: gpio_write(1, 0, b8); break;
    case R_DDRC: gpio_write(1, 1, b8); break;
    case R_PORTC: gpio_write(1, 2, b8); break;
    case R_PIND: gpio_write(2, 0, b8); break;
    case R_DDRD: gpio_write(2, 1, b8); break;
    case R_PORTD: gpio_write(2, 2, b8); break;
    case R_EIMSK: {
      uint8_t old = eimsk_read();
      for (int n = 0; n < 2; n++)
        if (((old ^ b8) >> n) & 1) ext_apply(n, (b8 >> n) & 1);
      break;
    }
    case R_EICRA: {
      mutate();
      eicra = b8 & 0x0F;
      uint8_t on = eimsk_read();
      for (int n = 0; n < 2; n++)
        if (((on >> n) & 1) && g.irqs[n ? 3 : 2].fn == int_vector(n)) ext_apply(n, true);
      break;
    }
    case R_EIFR:
      for (int n = 0; n < 2; n++) {
        Irq& q = g.irqs[n ? 3 : 2];
        if (((b8 >> n) & 1) && q.pending) {
          mutate();
          q.pending = false;
          g.npending--;
        }
      }
      break;
    case R_SREG:
      if ((b8 & 0x80) && !irq_on()) interrupts();
      else if (!(b8 & 0x80) && irq_on()) noInterrupts();
      break;
    case R_TIFR1:
      mutate();
      t1.tifr1 &= (uint8_t)~b8;   // writing 1 clears a flag
      break;
    default: {
      mutate();
      sync();
      switch (r) {
        case R_TCCR1A: t1.tccr1a = b8; break;
        case R_TCCR1B: t1.tccr1b = b8; t1.base_t = g.now; break;   // the new prescaler counts from here
        case R_TIMSK1: t1.timsk1 = b8 & 0x27; break;
        case R_TCNT1: t1.base_pos = v % period(); break;
        case R_ICR1: t1.icr1 = v; break;
        case R_OCR1A: t1.ocr1a = v; break;
        case R_OCR1B: t1.ocr1b = v; break;
        default: break;
      }
      if (t1.base_pos >= period()) t1.base_pos %= period();
      t1_schedule();
      vector_service = t1_service;
      t1_service();
    }
  }
}

}  // namespace rtod_avr
#endif  // RTOD_BOARD_ROMEO
