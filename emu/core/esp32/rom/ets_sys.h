// rom/ets_sys.h - ets_printf (esp32_extras.h)
#pragma once
#include "Arduino.h"
