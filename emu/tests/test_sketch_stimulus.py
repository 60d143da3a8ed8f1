"""Stimulus for `rtod sketch run` (rtod_emu.stimulus): the IDE's examples
that read inputs, run with the inputs their circuit would give, print what
the tutorial says they print."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rtod_emu import stimulus
from rtod_tools.arduino_examples import all_examples, ide_examples_dir

SK = Path(__file__).resolve().parent / "sketches"


def _run(name: str, seconds: float, *args: str) -> dict:
    if ide_examples_dir() is None and "/" in name and not name.startswith(("Wire/",)):
        pytest.skip("the IDE examples are not unpacked (tools/setup.sh puts them in build/arduino-examples)")
    folder = all_examples()[name]
    p = subprocess.run([sys.executable, "-m", "rtod_tools.cli", "sketch", "run", str(folder), "--seconds",
                        str(seconds), "--json", *args], capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(p.stdout)
    assert r["firmware_error"] is None
    return r


def _lines(r: dict) -> list[str]:
    return r["serial_out"].replace("\r", "").splitlines()


def test_digital_read_serial_sees_the_button():
    r = _run("01.Basics/DigitalReadSerial", 1.0, "--pin", "2=0@0", "--pin", "2=1@0.5")
    lines = _lines(r)
    i = lines.index("1")
    assert set(lines[:i]) == {"0"} and set(lines[i:]) == {"1"} and i > 50


def test_analog_read_serial_prints_the_value():
    r = _run("01.Basics/AnalogReadSerial", 0.5, "--analog", "14=512@0", "--analog", "14=1000@0.25")
    vals = [int(x) for x in _lines(r)]
    assert vals[0] == 512 and vals[-1] == 1000 and set(vals) == {512, 1000}


def test_state_change_detection_counts_presses(tmp_path):
    f = tmp_path / "presses.toml"
    f.write_text("[[pulse]]\npin = 2\nat = 0.2\nwidth_us = 100000\nevery = 0.3\ncount = 3\n")
    r = _run("02.Digital/StateChangeDetection", 1.5, "--stimulus", str(f))
    assert _lines(r) == ["on", "number of button pushes: 1", "off", "on", "number of button pushes: 2", "off",
                         "on", "number of button pushes: 3", "off"]
    # the LED is on while the count is a multiple of four: at 0, not after the first push
    led = [e for e in r["pin_events"] if e[1] == 13 and e[2] == 0]
    assert [e[3] for e in led] == [1, 0] and 0.2e9 < led[1][0] < 0.3e9


def test_switch_case_names_the_light_level():
    r = _run("05.Control/switchCase", 1.0, "--analog", "14=50@0", "--analog", "14=250@0.3", "--analog", "14=400@0.6",
             "--analog", "14=650@0.9")
    seen = []
    for ln in _lines(r)[:-1]:   # the last line may be cut by the end of the run (9600 baud)
        if not seen or seen[-1] != ln:
            seen.append(ln)
    assert seen == ["dark", "dim", "medium", "bright"]


def test_knock_hears_the_knock():
    r = _run("06.Sensors/Knock", 1.0, "--analog", "14=20@0", "--analog", "14=500@0.5", "--analog", "14=20@0.65")
    # loop() reads every 100 ms (and a bit): a 150 ms knock is heard once or twice
    assert set(_lines(r)) == {"Knock!"} and 1 <= len(_lines(r)) <= 2


def test_memsic2125_converts_pulse_widths(tmp_path):
    f = tmp_path / "memsic.toml"
    # the 2125 at rest tilted: X 50 % duty (0 mg), Y 60 % (800 mg), 100 Hz
    f.write_text("[[pulse]]\npin = 2\nat = 0.001\nwidth_us = 5000\nevery = 0.01\ncount = 0\n"
                 "[[pulse]]\npin = 3\nat = 0.003\nwidth_us = 6000\nevery = 0.01\ncount = 0\n")
    r = _run("06.Sensors/Memsic2125", 1.0, "--stimulus", str(f))
    lines = _lines(r)[:-1]
    assert len(lines) >= 5
    # as on the chip, pulseIn's count loop does not run during timer0's
    # ISR (every 1.024 ms): a 5000 us pulse reads 4960..4969 us, 6000 us 5960..5969
    for ln in lines:
        x, y = (int(v) for v in ln.split("\t"))
        assert -40 <= x < 0 and y == 768, ln


def test_physical_pixel_follows_serial_commands():
    r = _run("04.Communication/PhysicalPixel", 1.0, "--serial-at", "0.2:H", "--serial-at", "0.6:L")
    led = [(e[0], e[3]) for e in r["pin_events"] if e[1] == 13 and e[2] == 0]
    assert [v for _, v in led] == [1, 0]
    assert 0.2e9 < led[0][0] < 0.21e9 and 0.6e9 < led[1][0] < 0.61e9


def test_an_i2c_peer_answers_master_reader(tmp_path):
    f = tmp_path / "peer.toml"
    f.write_text('[[i2c]]\naddress = 8\nregisters = "hello "\n')
    r = _run("Wire/master_reader", 1.0, "--i2c", str(f))
    assert r["serial_out"].startswith("hello hello ")


@pytest.mark.parametrize("args, words", [
    (["--pin", "2=5@1"], "--pin '2=5@1': expected PIN=LEVEL@SECONDS"),
    (["--analog", "14"], "--analog '14': expected PIN=VALUE"),
])
def test_bad_stimulus_is_one_line_exit_2(args, words):
    p = subprocess.run([sys.executable, "-m", "rtod_tools.cli", "sketch", "run", str(SK / "global_ctor"), *args],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and words in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_stimulus_file_errors_name_the_entry(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[[pulse]]\npin = 7\nat = 0.5\n")
    with pytest.raises(stimulus.StimulusError, match=r"pulse\[0\]: `width_us` must be > 0"):
        stimulus.load(f)
    f.write_text("[[i2c]]\naddress = 300\n")
    with pytest.raises(stimulus.StimulusError, match=r"i2c\[0\]: `address` must be an integer 8..119"):
        stimulus.load(f)
    f.write_text("[buttons]\n")
    with pytest.raises(stimulus.StimulusError, match="unknown section"):
        stimulus.load(f)
