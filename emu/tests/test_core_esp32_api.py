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


def test_freertos_queue_and_semaphores_with_a_timer_isr():
    r = run_sketch(SKETCH.parent / "esp32_rtos", "huzzah32", seconds=1.0)
    assert r["firmware_error"] is None
    assert r["serial_out"] == ("sample 1 at 100\nsample 2 at 200\nsample 3 at 300\nsample 4 at 400\n"
                               "sample 5 at 500\nwait 0 at 550\n")


def test_attach_interrupt_arg_passes_its_argument(tmp_path):
    st = tmp_path / "presses.toml"
    st.write_text("[[pulse]]\npin = 23\nat = 0.2\nwidth_us = 20000\nlevel = 0\nevery = 0.1\ncount = 15\n")
    from rtod_emu.stimulus import load

    r = run_sketch(SKETCH.parent / "esp32_isr_arg", "huzzah32", seconds=2.5, stimulus=load(st, 2.5))
    # nine falls (0.2 .. 1.0 s) before the first report (a little after 1 s); then detachInterrupt: the rest are not counted
    assert r["serial_out"] == "falls=9\nfalls=9\n"
