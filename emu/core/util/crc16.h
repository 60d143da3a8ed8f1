// util/crc16.h - avr-libc's CRC update functions (the polynomials and bit
// orders its documentation gives), plain C on the host.
#ifndef RTOD_UTIL_CRC16_H
#define RTOD_UTIL_CRC16_H
#include <stdint.h>

// CRC-16 (IBM/ANSI), polynomial x^16 + x^15 + x^2 + 1 (0xA001 reflected)
static inline uint16_t _crc16_update(uint16_t crc, uint8_t a) {
  crc ^= a;
  for (int i = 0; i < 8; ++i) crc = (crc & 1) ? (uint16_t)((crc >> 1) ^ 0xA001) : (uint16_t)(crc >> 1);
  return crc;
}

// CRC-XMODEM, polynomial 0x1021, most significant bit first
static inline uint16_t _crc_xmodem_update(uint16_t crc, uint8_t data) {
  crc ^= (uint16_t)data << 8;
  for (int i = 0; i < 8; ++i) crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
  return crc;
}

// CRC-CCITT as avr-libc computes it (0x1021 reflected: 0x8408, LSB first)
static inline uint16_t _crc_ccitt_update(uint16_t crc, uint8_t data) {
  crc ^= data;
  for (int i = 0; i < 8; ++i) crc = (crc & 1) ? (uint16_t)((crc >> 1) ^ 0x8408) : (uint16_t)(crc >> 1);
  return crc;
}

// Dallas/Maxim 1-Wire CRC-8, x^8 + x^5 + x^4 + 1 (0x8C reflected)
static inline uint8_t _crc_ibutton_update(uint8_t crc, uint8_t data) {
  crc ^= data;
  for (int i = 0; i < 8; ++i) crc = (crc & 1) ? (uint8_t)((crc >> 1) ^ 0x8C) : (uint8_t)(crc >> 1);
  return crc;
}

// CRC-8 (ATM HEC), x^8 + x^2 + x + 1, MSB first
static inline uint8_t _crc8_ccitt_update(uint8_t crc, uint8_t data) {
  crc ^= data;
  for (int i = 0; i < 8; ++i) crc = (crc & 0x80) ? (uint8_t)((crc << 1) ^ 0x07) : (uint8_t)(crc << 1);
  return crc;
}
#endif
