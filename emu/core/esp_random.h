// esp_random.h - ESP-IDF's random number source (HUZZAH32 only).
//
// On the chip it is the hardware RNG. Here it is a fixed-seed splitmix64
// per board, so a run is reproducible (the same run draws the same
// numbers; a bridge's session challenges are the same in every run);
// every call is an observable change (never skipped as idle).
#pragma once

#include <stdint.h>

#if !defined(RTOD_BOARD_HUZZAH32)
#error "esp_random.h is ESP32 only (RTOD_BOARD_HUZZAH32)"
#endif

extern "C" uint32_t esp_random(void);
