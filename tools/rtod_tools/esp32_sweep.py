"""arduino-esp32's own examples on the HUZZAH32 native core: a measurement.

`python -m rtod_tools.esp32_sweep DIR [--seconds 5] [--json] [SNIPPET ...]`
builds each snippet (an example folder of espressif/arduino-esp32, under
DIR/<library>/examples/...: DIR is a checkout's libraries/ folder, or a copy
of the example folders in that layout; never part of this repository) with
`rtod sketch run --board huzzah32`, runs it for the given virtual seconds,
each in its own process, and prints one line per snippet (ok, the build
error's first line, or the firmware error) and the counts. Without snippets
named it takes `SNIPPETS`: 33 examples exercising the arduino-esp32 calls
sketches commonly use (GPIO and interrupts, LEDC/PWM, ADC, hardware timers,
deep sleep and reset, the UARTs' extras, WiFi and its events, UDP, FreeRTOS
tasks/queues/semaphores/mutexes, Preferences), the ones for peripherals the
rig has no model of (camera, Bluetooth, RMT, touch, I2S, TWAI, USB, ESP-NOW)
left out. emu/core/README.md has the result.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rtod_tools.library_sweep import sweep

#: library / example path under its examples/ folder
SNIPPETS = (
    "ESP32/AnalogOut/LEDCFade",
    "ESP32/AnalogOut/ledcFrequency",
    "ESP32/AnalogOut/ledcWrite_RGB",
    "ESP32/LEDCSoftwareFade",
    "ESP32/LEDCSingleChannel",
    "ESP32/AnalogRead",
    "ESP32/ArduinoStackSize",
    "ESP32/ChipID/GetChipID",
    "ESP32/GetMacAddress",
    "ESP32/print64bitVariable",
    "ESP32/DeepSleep/TimerWakeUp",
    "ESP32/ResetReason/ResetReason",
    "ESP32/GPIOInterrupt",
    "ESP32/GPIO/FunctionalInterrupt",
    "ESP32/GPIO/FunctionalInterruptLambda",
    "ESP32/RepeatTimer",
    "ESP32/Timer/WatchdogTimer",
    "ESP32/FreeRTOS/BasicMultiThreading",
    "ESP32/FreeRTOS/FreeRTOS",
    "ESP32/FreeRTOS/Mutex",
    "ESP32/FreeRTOS/Queue",
    "ESP32/FreeRTOS/Semaphore",
    "ESP32/Serial/OnReceive_Demo",
    "ESP32/Serial/onReceiveExample",
    "ESP32/Serial/RxTimeout_Demo",
    "ESP32/Serial/Serial_STD_Func_OnReceive",
    "ESP32/Time/SimpleTime",
    "Preferences/StartCounter",
    "Preferences/Prefs2Struct",
    "WiFi/WiFiClientConnect",
    "WiFi/WiFiClientEvents",
    "WiFi/WiFiScan",
    "WiFi/WiFiUDPClient",
)

#: what a snippet's board has around it (an rtod_emu.stimulus file): the
#: BOOT button (GPIO0, pulled up on the Feather: released is 1), a button
#: press, serial input for the echo examples, the access point's link
_BOOT_UP = "[[pin]]\npin = 0\nat = 0.0\nlevel = 1\n"
STIMULUS = {
    "ESP32/RepeatTimer": _BOOT_UP,
    "ESP32/Timer/WatchdogTimer": _BOOT_UP,
    "WiFi/WiFiClientConnect": _BOOT_UP,
    "ESP32/GPIO/FunctionalInterruptLambda": _BOOT_UP + "[[pin]]\npin = 0\nat = 2.0\nlevel = 0\n"
    "[[pin]]\npin = 0\nat = 2.5\nlevel = 1\n",
    "ESP32/GPIO/FunctionalInterrupt": "[[pin]]\npin = 16\nat = 1.0\nlevel = 0\n[[pin]]\npin = 16\nat = 1.2\nlevel = 1\n",
    "ESP32/FreeRTOS/Queue": '[[serial]]\nat = 1.0\ntext = "hello tasks"\n',
    "ESP32/Serial/onReceiveExample": '[[serial]]\nat = 1.0\ntext = "modbus frame"\n',
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtod_tools.esp32_sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", help="arduino-esp32's libraries/ folder (or a copy of its example folders)")
    ap.add_argument("snippets", nargs="*", help="LIBRARY/EXAMPLE (default: the 33 of SNIPPETS)")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--timeout", type=float, default=300, help="wall seconds per snippet (build and run)")
    a = ap.parse_intermixed_args(argv)
    return sweep("esp32_sweep", Path(a.dir), a.snippets or SNIPPETS, "huzzah32", a.seconds, a.json,
                 stimuli=STIMULUS, timeout=a.timeout, width=42)


if __name__ == "__main__":
    sys.exit(main())
