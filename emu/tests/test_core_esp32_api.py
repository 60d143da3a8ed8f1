"""arduino-esp32 calls on the HUZZAH32 (emu/core/esp32/esp32_api.cpp): LEDC
in its 2.x and 3.x forms, a hardware timer's alarm and an esp_timer at their
rates in virtual time, analogWriteResolution, WiFi.begin(String, String),
RSSI, macAddress, vTaskDelay (emu/tests/sketches/esp32_api)."""
from __future__ import annotations

from pathlib import Path

from rtod_emu.sketch import run_sketch
from rtod_emu.stimulus import from_options

SKETCH = Path(__file__).resolve().parent / "sketches" / "esp32_api"


def test_esp32_api_in_virtual_time():
    r = run_sketch(SKETCH, "huzzah32", seconds=3.5, stimulus=from_options(wifi="up"))
    assert r["firmware_error"] is None
    assert r["serial_out"] == ("mac=24:0A:C4:00:00:01\r\nauth=3\r\n"
                               "t=1000 hw=1000 et=100 rssi=-55\n"
                               "t=2000 hw=2000 et=200 rssi=-55\n"
                               "t=3000 hw=3000 et=300 rssi=-55\n")
    pwm = {e[1]: e[3] for e in r["pin_events"] if e[2] == 1}
    # 128 of 8 bits on channel 0 (pin 21), full scale of 12 bits (pin 13), of 10 bits (analogWrite, pin 12)
    assert pwm == {21: 128, 13: 255, 12: 255}


def test_rssi_is_zero_without_a_link():
    r = run_sketch(SKETCH, "huzzah32", seconds=1.2, stimulus=from_options(wifi="down"))
    assert r["serial_out"].endswith("t=1000 hw=1000 et=100 rssi=0\n")
