"""Global constructors run as on the chip (emu/core/ctors.cpp): on the board,
at power-on, before init(); Arduino calls from them act (millis() reads 0,
pinMode sets the direction), and a fault in one is the board's
firmware_error at t = 0, not a dead process."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SKETCHES = Path(__file__).resolve().parent / "sketches"


def _run_cli(folder: str) -> tuple[int, dict]:
    p = subprocess.run([sys.executable, "-m", "rtod_tools.cli", "sketch", "run", str(SKETCHES / folder),
                        "--seconds", "1", "--json"], capture_output=True, text=True, timeout=600)
    assert p.returncode in (0, 1), p.stderr[-2000:]
    return p.returncode, json.loads(p.stdout)


def test_arduino_calls_in_a_global_constructor_act_as_before_init():
    rc, r = _run_cli("global_ctor")
    assert rc == 0 and r["firmware_error"] is None
    assert r["serial_out"] == "born_ms=0\r\nboot_ms=0\r\npin13=1\r\n"
    # pinMode(13, OUTPUT) and digitalWrite(13, HIGH) from the constructor, before setup()
    assert [e[1:] for e in r["pin_events"][:2]] == [[13, 2, 1], [13, 0, 1]]
    assert r["pin_events"][1][0] < 174_000   # within the boot, before setup()


def test_a_crash_in_a_global_constructor_is_a_firmware_error():
    rc, r = _run_cli("ctor_crash")
    assert rc == 1
    assert r["serial_out"] == ""
    assert "crashed at t=0.000000 s (virtual): segmentation fault (SIGSEGV) at address 0x0" in r["firmware_error"]
