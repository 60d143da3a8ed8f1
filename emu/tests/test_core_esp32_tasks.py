"""arduino-esp32's FreeRTOS tasks, reboot, Preferences and WiFi events on the
HUZZAH32 (emu/core/esp32/tasks.cpp, restart.cpp, wifi_events.cpp), in
virtual time (emu/tests/sketches/esp32_tasks, esp32_reboot)."""
from __future__ import annotations

from pathlib import Path

import pytest

from rtod_emu.sketch import run_sketch
from rtod_emu.stimulus import from_options

SKETCHES = Path(__file__).resolve().parent / "sketches"


@pytest.mark.parametrize("ff", [True, False])
def test_tasks_queue_notify_and_delete(ff):
    r = run_sketch(SKETCHES / "esp32_tasks", "huzzah32", seconds=2.0, fast_forward=ff)
    assert r["firmware_error"] is None
    assert r["serial_out"] == ("got 1 at 0 on core 1\ngot 2 at 100 on core 1\ngot 3 at 200 on core 1\n"
                               "got 4 at 300 on core 1\ngot 5 at 400 on core 1\nnotified 1 at 500\n")


def test_restart_keeps_preferences_and_resets_memory():
    r = run_sketch(SKETCHES / "esp32_reboot", "huzzah32", seconds=3.5, stimulus=from_options(wifi="up"))
    assert r["firmware_error"] is None
    boot = "boot {n} ram 1 hello! reason {why} at {t}\nevent 2 at {t}\nevent 4 at {t}\nevent 7 at {t}\n192.168.1.50\r\n"
    assert r["serial_out"] == (boot.format(n=1, why=1, t=0) + "restarting\r\n"
                               + boot.format(n=2, why=3, t=2000) + "restarting\r\n"
                               + boot.format(n=3, why=3, t=3000))


def test_no_connect_event_without_the_link():
    r = run_sketch(SKETCHES / "esp32_reboot", "huzzah32", seconds=0.5, stimulus=from_options(wifi="down"))
    assert r["serial_out"] == "boot 1 ram 1 hello! reason 1 at 0\nevent 2 at 0\n"


def test_on_receive_after_the_rx_timeout_or_at_every_byte_below_57600_baud():
    r = run_sketch(SKETCHES / "esp32_uart_rx", "huzzah32", seconds=0.1)
    assert r["firmware_error"] is None
    lines = r["serial_out"].splitlines()
    assert len(lines) == 2, r["serial_out"]
    # Serial1, timeout only: 10 frames of 10 bits at 9600 baud end 10.417 ms
    # after the write (which follows setup's calls by some 30 us), + 2
    # symbols idle (2.083 ms), one call
    n, _, _, at, _ = lines[0].split()
    assert n == "10" and 12_500 <= int(at) <= 12_560
    # Serial2, the default: begin set the FIFO threshold to 1 byte at 9600
    # baud, so a call per byte, the first at the first stop bit (1.042 ms
    # after its write)
    words = lines[1].split()
    calls, first_us, nbytes = int(words[1]), int(words[6]), int(words[8])
    assert calls == 10 and nbytes == 10
    assert 1_042 <= first_us <= 1_200
