// Declarations-only stub (see Arduino.h here): ESP-IDF's hardware RNG.
#ifndef STUB_ESP_RANDOM_H
#define STUB_ESP_RANDOM_H
#include <stdint.h>
uint32_t esp_random(void);
#endif
