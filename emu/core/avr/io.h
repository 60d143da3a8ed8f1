// avr/io.h - the ATmega328P's registers as code on the chip sees them (ROMEO).
// Generated once from the datasheet's register summary (addresses, bit
// numbers, vector numbers are facts of the chip); see emu/core/README.md
// "The register model". Modelled registers are proxies (avr_regs.h) that act
// on the board: GPIO (DDRx/PORTx/PINx) on the pins, SREG's I bit on the
// interrupt flag, INT0/INT1 (EICRA/EIMSK/EIFR), timer1 (TCCR1A/B, TCNT1,
// OCR1A/B, ICR1, TIMSK1, TIFR1) with its interrupts in virtual time. The
// others are bytes of a register file (rtod_avr_io) that start at their
// value after reset and the AVR core's init(), keep what is written and
// act on nothing. Through a pointer (portOutputRegister(...), &PORTB as a
// byte address) every register is such a byte: unmodelled.
#ifndef RTOD_AVR_IO_H
#define RTOD_AVR_IO_H
#if defined(RTOD_BOARD_ROMEO)
#include <stdint.h>
#define E2END 0x3FF
#define E2PAGESIZE 4
#define RAMSTART 0x100
#define RAMEND 0x8FF
#define XRAMEND RAMEND
#define FLASHEND 0x7FFF
#define SPM_PAGESIZE 128
#define SIGNATURE_0 0x1E
#define SIGNATURE_1 0x95
#define SIGNATURE_2 0x0F
#ifdef __cplusplus
extern "C" {
#endif
extern volatile uint8_t rtod_avr_io[0x100];   // data space 0x00..0xFF (avr_regs.cpp)
#ifdef __cplusplus
}
#endif
#define _SFR_MEM8(a) (*(volatile uint8_t*)&rtod_avr_io[(a)])
#define _SFR_MEM16(a) (*(volatile uint16_t*)&rtod_avr_io[(a)])
#define _SFR_IO8(a) _SFR_MEM8((a) + 0x20)
#define _SFR_IO16(a) _SFR_MEM16((a) + 0x20)
#define __SFR_OFFSET 0x20
#define _SFR_ADDR(sfr) ((uint16_t)((volatile uint8_t*)&(sfr) - rtod_avr_io))
#define _SFR_MEM_ADDR(sfr) _SFR_ADDR(sfr)
#define _SFR_IO_ADDR(sfr) (_SFR_MEM_ADDR(sfr) - __SFR_OFFSET)
#define _SFR_BYTE(sfr) _SFR_MEM8(_SFR_MEM_ADDR(sfr))
#define _SFR_WORD(sfr) _SFR_MEM16(_SFR_MEM_ADDR(sfr))
#ifndef _BV
#define _BV(bit) (1 << (bit))
#endif
#define bit_is_set(sfr, bit) ((sfr) & _BV(bit))
#define bit_is_clear(sfr, bit) (!((sfr) & _BV(bit)))
#define loop_until_bit_is_set(sfr, bit) do { } while (bit_is_clear(sfr, bit))
#define loop_until_bit_is_clear(sfr, bit) do { } while (bit_is_set(sfr, bit))

// ---- registers (data-space addresses); modelled ones: avr_regs.h proxies
#ifdef __cplusplus
#include "../avr_regs.h"
#endif
#ifdef __cplusplus
#define PINB (::rtod_avr::Reg8{::rtod_avr::R_PINB})
#else
#define PINB _SFR_MEM8(0x23)
#endif
#ifdef __cplusplus
#define DDRB (::rtod_avr::Reg8{::rtod_avr::R_DDRB})
#else
#define DDRB _SFR_MEM8(0x24)
#endif
#ifdef __cplusplus
#define PORTB (::rtod_avr::Reg8{::rtod_avr::R_PORTB})
#else
#define PORTB _SFR_MEM8(0x25)
#endif
#ifdef __cplusplus
#define PINC (::rtod_avr::Reg8{::rtod_avr::R_PINC})
#else
#define PINC _SFR_MEM8(0x26)
#endif
#ifdef __cplusplus
#define DDRC (::rtod_avr::Reg8{::rtod_avr::R_DDRC})
#else
#define DDRC _SFR_MEM8(0x27)
#endif
#ifdef __cplusplus
#define PORTC (::rtod_avr::Reg8{::rtod_avr::R_PORTC})
#else
#define PORTC _SFR_MEM8(0x28)
#endif
#ifdef __cplusplus
#define PIND (::rtod_avr::Reg8{::rtod_avr::R_PIND})
#else
#define PIND _SFR_MEM8(0x29)
#endif
#ifdef __cplusplus
#define DDRD (::rtod_avr::Reg8{::rtod_avr::R_DDRD})
#else
#define DDRD _SFR_MEM8(0x2A)
#endif
#ifdef __cplusplus
#define PORTD (::rtod_avr::Reg8{::rtod_avr::R_PORTD})
#else
#define PORTD _SFR_MEM8(0x2B)
#endif
#define TIFR0 _SFR_MEM8(0x35)
#ifdef __cplusplus
#define TIFR1 (::rtod_avr::Reg8{::rtod_avr::R_TIFR1})
#else
#define TIFR1 _SFR_MEM8(0x36)
#endif
#define TIFR2 _SFR_MEM8(0x37)
#define PCIFR _SFR_MEM8(0x3B)
#ifdef __cplusplus
#define EIFR (::rtod_avr::Reg8{::rtod_avr::R_EIFR})
#else
#define EIFR _SFR_MEM8(0x3C)
#endif
#ifdef __cplusplus
#define EIMSK (::rtod_avr::Reg8{::rtod_avr::R_EIMSK})
#else
#define EIMSK _SFR_MEM8(0x3D)
#endif
#define GPIOR0 _SFR_MEM8(0x3E)
#define EECR _SFR_MEM8(0x3F)
#define EEDR _SFR_MEM8(0x40)
#define EEARL _SFR_MEM8(0x41)
#define EEARH _SFR_MEM8(0x42)
#define GTCCR _SFR_MEM8(0x43)
#define TCCR0A _SFR_MEM8(0x44)
#define TCCR0B _SFR_MEM8(0x45)
#define TCNT0 _SFR_MEM8(0x46)
#define OCR0A _SFR_MEM8(0x47)
#define OCR0B _SFR_MEM8(0x48)
#define GPIOR1 _SFR_MEM8(0x4A)
#define GPIOR2 _SFR_MEM8(0x4B)
#define SPCR _SFR_MEM8(0x4C)
#define SPSR _SFR_MEM8(0x4D)
#define SPDR _SFR_MEM8(0x4E)
#define ACSR _SFR_MEM8(0x50)
#define SMCR _SFR_MEM8(0x53)
#define MCUSR _SFR_MEM8(0x54)
#define MCUCR _SFR_MEM8(0x55)
#define SPMCSR _SFR_MEM8(0x57)
#define SPL _SFR_MEM8(0x5D)
#define SPH _SFR_MEM8(0x5E)
#ifdef __cplusplus
#define SREG (::rtod_avr::Reg8{::rtod_avr::R_SREG})
#else
#define SREG _SFR_MEM8(0x5F)
#endif
#define WDTCSR _SFR_MEM8(0x60)
#define CLKPR _SFR_MEM8(0x61)
#define PRR _SFR_MEM8(0x64)
#define OSCCAL _SFR_MEM8(0x66)
#define PCICR _SFR_MEM8(0x68)
#ifdef __cplusplus
#define EICRA (::rtod_avr::Reg8{::rtod_avr::R_EICRA})
#else
#define EICRA _SFR_MEM8(0x69)
#endif
#define PCMSK0 _SFR_MEM8(0x6B)
#define PCMSK1 _SFR_MEM8(0x6C)
#define PCMSK2 _SFR_MEM8(0x6D)
#define TIMSK0 _SFR_MEM8(0x6E)
#ifdef __cplusplus
#define TIMSK1 (::rtod_avr::Reg8{::rtod_avr::R_TIMSK1})
#else
#define TIMSK1 _SFR_MEM8(0x6F)
#endif
#define TIMSK2 _SFR_MEM8(0x70)
#define ADCL _SFR_MEM8(0x78)
#define ADCH _SFR_MEM8(0x79)
#define ADCSRA _SFR_MEM8(0x7A)
#define ADCSRB _SFR_MEM8(0x7B)
#define ADMUX _SFR_MEM8(0x7C)
#define DIDR0 _SFR_MEM8(0x7E)
#define DIDR1 _SFR_MEM8(0x7F)
#ifdef __cplusplus
#define TCCR1A (::rtod_avr::Reg8{::rtod_avr::R_TCCR1A})
#else
#define TCCR1A _SFR_MEM8(0x80)
#endif
#ifdef __cplusplus
#define TCCR1B (::rtod_avr::Reg8{::rtod_avr::R_TCCR1B})
#else
#define TCCR1B _SFR_MEM8(0x81)
#endif
#define TCCR1C _SFR_MEM8(0x82)
#define TCNT1L _SFR_MEM8(0x84)
#define TCNT1H _SFR_MEM8(0x85)
#define ICR1L _SFR_MEM8(0x86)
#define ICR1H _SFR_MEM8(0x87)
#define OCR1AL _SFR_MEM8(0x88)
#define OCR1AH _SFR_MEM8(0x89)
#define OCR1BL _SFR_MEM8(0x8A)
#define OCR1BH _SFR_MEM8(0x8B)
#define TCCR2A _SFR_MEM8(0xB0)
#define TCCR2B _SFR_MEM8(0xB1)
#define TCNT2 _SFR_MEM8(0xB2)
#define OCR2A _SFR_MEM8(0xB3)
#define OCR2B _SFR_MEM8(0xB4)
#define ASSR _SFR_MEM8(0xB6)
#define TWBR _SFR_MEM8(0xB8)
#define TWSR _SFR_MEM8(0xB9)
#define TWAR _SFR_MEM8(0xBA)
#define TWDR _SFR_MEM8(0xBB)
#define TWCR _SFR_MEM8(0xBC)
#define TWAMR _SFR_MEM8(0xBD)
#define UCSR0A _SFR_MEM8(0xC0)
#define UCSR0B _SFR_MEM8(0xC1)
#define UCSR0C _SFR_MEM8(0xC2)
#define UBRR0L _SFR_MEM8(0xC4)
#define UBRR0H _SFR_MEM8(0xC5)
#define UDR0 _SFR_MEM8(0xC6)
#define EEAR _SFR_MEM16(0x41)
#define SP _SFR_MEM16(0x5D)
#define ADC _SFR_MEM16(0x78)
#define ADCW _SFR_MEM16(0x78)
#ifdef __cplusplus
#define TCNT1 (::rtod_avr::Reg16{::rtod_avr::R_TCNT1})
#else
#define TCNT1 _SFR_MEM16(0x84)
#endif
#ifdef __cplusplus
#define ICR1 (::rtod_avr::Reg16{::rtod_avr::R_ICR1})
#else
#define ICR1 _SFR_MEM16(0x86)
#endif
#ifdef __cplusplus
#define OCR1A (::rtod_avr::Reg16{::rtod_avr::R_OCR1A})
#else
#define OCR1A _SFR_MEM16(0x88)
#endif
#ifdef __cplusplus
#define OCR1B (::rtod_avr::Reg16{::rtod_avr::R_OCR1B})
#else
#define OCR1B _SFR_MEM16(0x8A)
#endif
#define UBRR0 _SFR_MEM16(0xC4)
// ---- bit numbers
#define PORTB0 0
#define PORTB1 1
#define PORTB2 2
#define PORTB3 3
#define PORTB4 4
#define PORTB5 5
#define PORTB6 6
#define PORTB7 7
#define PORTC0 0
#define PORTC1 1
#define PORTC2 2
#define PORTC3 3
#define PORTC4 4
#define PORTC5 5
#define PORTC6 6
#define PORTD0 0
#define PORTD1 1
#define PORTD2 2
#define PORTD3 3
#define PORTD4 4
#define PORTD5 5
#define PORTD6 6
#define PORTD7 7
#define PB0 0
#define PB1 1
#define PB2 2
#define PB3 3
#define PB4 4
#define PB5 5
#define PB6 6
#define PB7 7
#define PC0 0
#define PC1 1
#define PC2 2
#define PC3 3
#define PC4 4
#define PC5 5
#define PC6 6
#define PD0 0
#define PD1 1
#define PD2 2
#define PD3 3
#define PD4 4
#define PD5 5
#define PD6 6
#define PD7 7
#define DDB0 0
#define DDB1 1
#define DDB2 2
#define DDB3 3
#define DDB4 4
#define DDB5 5
#define DDB6 6
#define DDB7 7
#define DDC0 0
#define DDC1 1
#define DDC2 2
#define DDC3 3
#define DDC4 4
#define DDC5 5
#define DDC6 6
#define DDD0 0
#define DDD1 1
#define DDD2 2
#define DDD3 3
#define DDD4 4
#define DDD5 5
#define DDD6 6
#define DDD7 7
#define PINB0 0
#define PINB1 1
#define PINB2 2
#define PINB3 3
#define PINB4 4
#define PINB5 5
#define PINB6 6
#define PINB7 7
#define PINC0 0
#define PINC1 1
#define PINC2 2
#define PINC3 3
#define PINC4 4
#define PINC5 5
#define PINC6 6
#define PIND0 0
#define PIND1 1
#define PIND2 2
#define PIND3 3
#define PIND4 4
#define PIND5 5
#define PIND6 6
#define PIND7 7
#define TOV0 0
#define OCF0A 1
#define OCF0B 2
#define TOV1 0
#define OCF1A 1
#define OCF1B 2
#define ICF1 5
#define TOV2 0
#define OCF2A 1
#define OCF2B 2
#define PCIF0 0
#define PCIF1 1
#define PCIF2 2
#define INTF0 0
#define INTF1 1
#define INT0 0
#define INT1 1
#define EERE 0
#define EEPE 1
#define EEMPE 2
#define EERIE 3
#define EEPM0 4
#define EEPM1 5
#define PSRSYNC 0
#define PSRASY 1
#define TSM 7
#define WGM00 0
#define WGM01 1
#define COM0B0 4
#define COM0B1 5
#define COM0A0 6
#define COM0A1 7
#define CS00 0
#define CS01 1
#define CS02 2
#define WGM02 3
#define FOC0B 6
#define FOC0A 7
#define SPR0 0
#define SPR1 1
#define CPHA 2
#define CPOL 3
#define MSTR 4
#define DORD 5
#define SPE 6
#define SPIE 7
#define SPI2X 0
#define WCOL 6
#define SPIF 7
#define ACIS0 0
#define ACIS1 1
#define ACIC 2
#define ACIE 3
#define ACI 4
#define ACO 5
#define ACBG 6
#define ACD 7
#define SE 0
#define SM0 1
#define SM1 2
#define SM2 3
#define PORF 0
#define EXTRF 1
#define BORF 2
#define WDRF 3
#define IVCE 0
#define IVSEL 1
#define PUD 4
#define BODSE 5
#define BODS 6
#define SELFPRGEN 0
#define PGERS 1
#define PGWRT 2
#define BLBSET 3
#define RWWSRE 4
#define SIGRD 5
#define RWWSB 6
#define SPMIE 7
#define SREG_C 0
#define SREG_Z 1
#define SREG_N 2
#define SREG_V 3
#define SREG_S 4
#define SREG_H 5
#define SREG_T 6
#define SREG_I 7
#define WDP0 0
#define WDP1 1
#define WDP2 2
#define WDE 3
#define WDCE 4
#define WDP3 5
#define WDIE 6
#define WDIF 7
#define CLKPS0 0
#define CLKPS1 1
#define CLKPS2 2
#define CLKPS3 3
#define CLKPCE 7
#define PRADC 0
#define PRUSART0 1
#define PRSPI 2
#define PRTIM1 3
#define PRTIM0 5
#define PRTIM2 6
#define PRTWI 7
#define PCIE0 0
#define PCIE1 1
#define PCIE2 2
#define ISC00 0
#define ISC01 1
#define ISC10 2
#define ISC11 3
#define PCINT0 0
#define PCINT1 1
#define PCINT2 2
#define PCINT3 3
#define PCINT4 4
#define PCINT5 5
#define PCINT6 6
#define PCINT7 7
#define PCINT8 0
#define PCINT9 1
#define PCINT10 2
#define PCINT11 3
#define PCINT12 4
#define PCINT13 5
#define PCINT14 6
#define PCINT16 0
#define PCINT17 1
#define PCINT18 2
#define PCINT19 3
#define PCINT20 4
#define PCINT21 5
#define PCINT22 6
#define PCINT23 7
#define TOIE0 0
#define OCIE0A 1
#define OCIE0B 2
#define TOIE1 0
#define OCIE1A 1
#define OCIE1B 2
#define ICIE1 5
#define TOIE2 0
#define OCIE2A 1
#define OCIE2B 2
#define ADPS0 0
#define ADPS1 1
#define ADPS2 2
#define ADIE 3
#define ADIF 4
#define ADATE 5
#define ADSC 6
#define ADEN 7
#define ADTS0 0
#define ADTS1 1
#define ADTS2 2
#define ACME 6
#define MUX0 0
#define MUX1 1
#define MUX2 2
#define MUX3 3
#define ADLAR 5
#define REFS0 6
#define REFS1 7
#define ADC0D 0
#define ADC1D 1
#define ADC2D 2
#define ADC3D 3
#define ADC4D 4
#define ADC5D 5
#define AIN0D 0
#define AIN1D 1
#define WGM10 0
#define WGM11 1
#define COM1B0 4
#define COM1B1 5
#define COM1A0 6
#define COM1A1 7
#define CS10 0
#define CS11 1
#define CS12 2
#define WGM12 3
#define WGM13 4
#define ICES1 6
#define ICNC1 7
#define FOC1B 6
#define FOC1A 7
#define WGM20 0
#define WGM21 1
#define COM2B0 4
#define COM2B1 5
#define COM2A0 6
#define COM2A1 7
#define CS20 0
#define CS21 1
#define CS22 2
#define WGM22 3
#define FOC2B 6
#define FOC2A 7
#define TCR2BUB 0
#define TCR2AUB 1
#define OCR2BUB 2
#define OCR2AUB 3
#define TCN2UB 4
#define AS2 5
#define EXCLK 6
#define TWPS0 0
#define TWPS1 1
#define TWS3 3
#define TWS4 4
#define TWS5 5
#define TWS6 6
#define TWS7 7
#define TWIE 0
#define TWEN 2
#define TWWC 3
#define TWSTO 4
#define TWSTA 5
#define TWEA 6
#define TWINT 7
#define MPCM0 0
#define U2X0 1
#define UPE0 2
#define DOR0 3
#define FE0 4
#define UDRE0 5
#define TXC0 6
#define RXC0 7
#define TXB80 0
#define RXB80 1
#define UCSZ02 2
#define TXEN0 3
#define RXEN0 4
#define UDRIE0 5
#define TXCIE0 6
#define RXCIE0 7
#define UCPOL0 0
#define UCSZ00 1
#define UCSZ01 2
#define USBS0 3
#define UPM00 4
#define UPM01 5
#define UMSEL00 6
#define UMSEL01 7
#define SREG_I_BIT 7
// ---- interrupt vectors (ISR(), avr/interrupt.h)
#define INT0_vect_num 1
#define INT0_vect __vector_1
#define INT1_vect_num 2
#define INT1_vect __vector_2
#define PCINT0_vect_num 3
#define PCINT0_vect __vector_3
#define PCINT1_vect_num 4
#define PCINT1_vect __vector_4
#define PCINT2_vect_num 5
#define PCINT2_vect __vector_5
#define WDT_vect_num 6
#define WDT_vect __vector_6
#define TIMER2_COMPA_vect_num 7
#define TIMER2_COMPA_vect __vector_7
#define TIMER2_COMPB_vect_num 8
#define TIMER2_COMPB_vect __vector_8
#define TIMER2_OVF_vect_num 9
#define TIMER2_OVF_vect __vector_9
#define TIMER1_CAPT_vect_num 10
#define TIMER1_CAPT_vect __vector_10
#define TIMER1_COMPA_vect_num 11
#define TIMER1_COMPA_vect __vector_11
#define TIMER1_COMPB_vect_num 12
#define TIMER1_COMPB_vect __vector_12
#define TIMER1_OVF_vect_num 13
#define TIMER1_OVF_vect __vector_13
#define TIMER0_COMPA_vect_num 14
#define TIMER0_COMPA_vect __vector_14
#define TIMER0_COMPB_vect_num 15
#define TIMER0_COMPB_vect __vector_15
#define TIMER0_OVF_vect_num 16
#define TIMER0_OVF_vect __vector_16
#define SPI_STC_vect_num 17
#define SPI_STC_vect __vector_17
#define USART_RX_vect_num 18
#define USART_RX_vect __vector_18
#define USART_UDRE_vect_num 19
#define USART_UDRE_vect __vector_19
#define USART_TX_vect_num 20
#define USART_TX_vect __vector_20
#define ADC_vect_num 21
#define ADC_vect __vector_21
#define EE_READY_vect_num 22
#define EE_READY_vect __vector_22
#define ANALOG_COMP_vect_num 23
#define ANALOG_COMP_vect __vector_23
#define TWI_vect_num 24
#define TWI_vect __vector_24
#define SPM_READY_vect_num 25
#define SPM_READY_vect __vector_25
#define _VECTORS_SIZE 104
#endif  // RTOD_BOARD_ROMEO
#include "interrupt.h"
#endif
