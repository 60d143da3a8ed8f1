// avr_libc.h - the non-standard number conversions of avr-libc's <stdlib.h>
// (also in arduino-esp32's stdlib_noniso.h) that the AVR core's portable
// sources (WString.cpp) and sketches call: itoa, ltoa, utoa, ultoa, dtostrf.
//
// Contract, as on the chips: digits above 9 are lower case ('a'..'z'),
// radix 2..36 (another radix gives an empty string), a minus sign only in
// radix 10; in other radixes a negative value is written as its two's
// complement pattern at the target's width: 16 bits for itoa on the ROMEO
// (AVR int; a native int outside -32768..-1 has no AVR counterpart and
// keeps 32 bits), 32 on the HUZZAH32,
// 32 bits for ltoa (AVR and ESP32 long; 64 bits only for a native long
// outside the 32-bit range). dtostrf(val, width, prec, s) is
// printf("%*.*f") of the value rounded to float first, since an AVR double
// is a 32-bit float. Each returns s.
#ifndef RTOD_AVR_LIBC_H
#define RTOD_AVR_LIBC_H

#ifdef __cplusplus
extern "C" {
#endif
char* itoa(int value, char* s, int radix);
char* ltoa(long value, char* s, int radix);
char* utoa(unsigned int value, char* s, int radix);
char* ultoa(unsigned long value, char* s, int radix);
char* dtostrf(double val, signed char width, unsigned char prec, char* s);
#ifdef __cplusplus
}
#endif

#endif
