#pragma once
#include <stdint.h>
uint16_t wrap10(uint16_t v);
