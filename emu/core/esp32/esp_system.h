// esp_system.h - esp_restart, esp_reset_reason (Esp.h)
#pragma once
#include "Arduino.h"
