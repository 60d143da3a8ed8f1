#pragma once
#include <stdint.h>
uint8_t impl_depth();
