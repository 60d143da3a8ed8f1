#include "depth.h"
uint8_t impl_depth() { return 2; }
