// parts_probe's pins (emu/tests/robots/parts_probe.toml names them)
#pragma once
#include <stdint.h>

static const uint8_t PIN_ENCODER = 2;   // left wheel encoder (INT0)
static const uint8_t PIN_BUMPER = 3;    // bumper switch to ground
static const uint8_t PIN_M1_DIR = 4;    // motor 1 (left) direction
static const uint8_t PIN_M1_PWM = 5;
static const uint8_t PIN_M2_PWM = 6;
static const uint8_t PIN_M2_DIR = 7;
