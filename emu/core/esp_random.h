// esp_random.h - ESP-IDF's random number source (HUZZAH32 only).
//
// On the chip it is the hardware RNG (a true RNG only while the radio is
// on: the bridge draws its session challenges after WiFi is up). Here it is
// a splitmix64 per board, seeded per boot by the rig (set_config
// random_seed: from the scenario's seed and the boot in lockstep runs, so a
// run is reproducible; from the OS's entropy in real time unless a seed is
// given), so two boots never share their challenges; every call is an
// observable change (never skipped as idle).
#pragma once

#include <stdint.h>

#if !defined(RTOD_BOARD_HUZZAH32)
#error "esp_random.h is ESP32 only (RTOD_BOARD_HUZZAH32)"
#endif

extern "C" uint32_t esp_random(void);
