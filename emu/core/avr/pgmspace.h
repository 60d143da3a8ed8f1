// avr/pgmspace.h - native stand-in (see ../pgmspace.h).
#include "../pgmspace.h"
