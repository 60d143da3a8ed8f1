// console.cpp - the ESP32's stdout is UART0: printf, vprintf, puts, putchar
// and the ROM's ets_printf write to Serial. The symbols are hidden (the
// assembler's .hidden: stdio.h declared them with default visibility), so
// the firmware's calls bind to these, not to the process's libc.
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

__asm__(".hidden printf\n.hidden vprintf\n.hidden puts\n.hidden putchar\n.hidden ets_printf\n");

#include "rtod_core.h"

#if defined(RTOD_BOARD_HUZZAH32)
#include "Arduino.h"

// ---- the console: the ESP32's stdout is UART0, which ESP-IDF sets up at
// 115200 baud 8N1 before the sketch starts (Serial.begin not needed)
static void console_ready() {
  if (rtod::g.uarts[0].baud == 0) rtod::uart_begin(0, 115200, 10);
}
static int console_vprintf(const char* fmt, va_list ap) {
  console_ready();
  char buf[512];
  va_list cp;
  va_copy(cp, ap);
  int n = vsnprintf(buf, sizeof(buf), fmt, cp);
  va_end(cp);
  if (n < 0) return n;
  if ((size_t)n < sizeof(buf)) {
    Serial.write((const uint8_t*)buf, (size_t)n);
  } else {
    char* big = (char*)malloc((size_t)n + 1);
    if (!big) return -1;
    vsnprintf(big, (size_t)n + 1, fmt, ap);
    Serial.write((const uint8_t*)big, (size_t)n);
    free(big);
  }
  return n;
}
extern "C" int ets_printf(const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  int n = console_vprintf(fmt, ap);
  va_end(ap);
  return n;
}
extern "C" int printf(const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  int n = console_vprintf(fmt, ap);
  va_end(ap);
  return n;
}
extern "C" int vprintf(const char* fmt, va_list ap) {
  return console_vprintf(fmt, ap);
}
extern "C" int puts(const char* s) {
  console_ready();
  size_t n = strlen(s);
  Serial.write((const uint8_t*)s, n);
  Serial.write((uint8_t)'\n');
  return (int)n + 1;
}
extern "C" int putchar(int c) {
  console_ready();
  Serial.write((uint8_t)c);
  return c;
}

#endif
