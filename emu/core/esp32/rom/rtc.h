// rom/rtc.h - the reset reasons (esp32_extras.h)
#pragma once
#include "Arduino.h"
