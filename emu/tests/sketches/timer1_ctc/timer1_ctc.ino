// Timer1 programmed through its registers for a 1 kHz compare-match
// interrupt (CTC, 16 MHz / 8 / 2000), GPIO through DDRB/PORTB/PINB, and
// INT0 through EICRA/EIMSK: the MCU as code on the chip sees it.
#include <avr/io.h>
#include <avr/interrupt.h>
#include <util/atomic.h>

#if !defined(__AVR__) || !defined(__AVR_ATmega328P__) || F_CPU != 16000000L || !defined(ARDUINO_AVR_UNO)
#error "the ROMEO build defines the Uno's macros"
#endif

volatile uint32_t ticks = 0;
volatile uint16_t int0_edges = 0;

ISR(TIMER1_COMPA_vect) {
  ticks++;
  PINB = _BV(PB5);   // toggle D13 every 1 ms
}

ISR(INT0_vect) { int0_edges++; }

static uint32_t read_ticks() {
  uint8_t s = SREG;
  cli();
  uint32_t t = ticks;
  SREG = s;
  return t;
}

void setup() {
  Serial.begin(115200);
  DDRB |= _BV(DDB5);                 // D13 output
  PORTD |= _BV(PORTD2);              // D2 input with pull-up
  EICRA = _BV(ISC01);                // INT0 on the falling edge
  EIMSK = _BV(INT0);
  cli();
  TCCR1A = 0;
  TCCR1B = 0;
  TCNT1 = 0;
  OCR1A = 1999;                      // 2000 ticks of 0.5 us = 1 ms
  TIMSK1 = _BV(OCIE1A);
  TCCR1B = _BV(WGM12) | _BV(CS11);   // CTC, clk/8: starts counting
  sei();
  Serial.print("DDRB=");
  Serial.print(DDRB, HEX);
  Serial.print(" PIND2=");
  Serial.print((PIND >> PIND2) & 1);
  Serial.print(" TCCR2B=");       // unmodelled: as init() left it
  Serial.print(TCCR2B);
  Serial.print(" UCSR0A=");
  Serial.println(UCSR0A, HEX);
}

void loop() {
  static uint32_t last;
  uint32_t now = millis();
  if (now - last >= 1000) {
    last += 1000;
    Serial.print("ticks=");
    Serial.print(read_ticks());
    Serial.print(" int0=");
    Serial.println(int0_edges);
  }
}
