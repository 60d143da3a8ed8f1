// A library in the 1.0 layout (sources at the root and in utility/), in the
// libraries/ folder next to the sketch.
#pragma once
#include <stdint.h>
#include "utility/wrap10.h"
uint16_t counter10_next();
