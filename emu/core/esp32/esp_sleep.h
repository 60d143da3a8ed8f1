// esp_sleep.h - deep sleep (esp32_extras.h)
#pragma once
#include "Arduino.h"
