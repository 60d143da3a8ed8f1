"""Libraries found as arduino-cli finds them (rtod_emu.libraries): the
sketch's src/ folder, the 1.5 and 1.0 layouts, --library, RTOD_LIBRARIES,
architectures=; a module with an undefined symbol fails the build naming it."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from rtod_emu import libraries
from rtod_emu.sketch import run_sketch

SK = Path(__file__).resolve().parent / "sketches"


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rtod_tools.cli", "sketch", *args], capture_output=True, text=True,
                          timeout=600)


def test_resolution_follows_the_layouts_and_architectures(monkeypatch, tmp_path):
    monkeypatch.setenv("RTOD_SKETCHBOOK", str(tmp_path))   # no user sketchbook in the way
    r = libraries.resolve(SK / "src_library", "romeo")
    assert [lib.name for lib in r.libraries] == ["Counter10"]
    (c10,) = r.libraries
    assert c10.layout == "1.0" and [d.name for d in c10.include_dirs] == ["Counter10", "utility"]
    assert sorted(s.name for s in c10.sources) == ["Counter10.cpp", "wrap10.cpp"]
    assert [s.name for s in r.sketch_sources] == ["Debounce.cpp"]
    # the same header in two libraries: architectures= decides
    for board, name in (("romeo", "Blinkies"), ("huzzah32", "BlinkiesEsp")):
        r = libraries.resolve(SK / "lib15_user", board, [SK / "lib15"])
        assert [lib.name for lib in r.libraries] == [name]
        assert r.libraries[0].layout == "1.5"
    # RTOD_LIBRARIES is searched too; the rig's own headers are never taken from a folder
    monkeypatch.setenv("RTOD_LIBRARIES", str(SK / "lib15"))
    r = libraries.resolve(SK / "lib15_user", "romeo")
    assert [lib.name for lib in r.libraries] == ["Blinkies"]
    assert sorted(s.name for s in r.libraries[0].sources) == ["Blinkies.cpp", "depth.cpp"]


def test_a_library_in_src_and_in_libraries_builds_and_runs():
    r = run_sketch(SK / "src_library", "romeo", seconds=2.5)
    assert r["firmware_error"] is None
    assert r["serial_out"] == "level=1\r\ntick 1\r\ntick 2\r\n"
    assert [Path(d).name for d in r["libraries"]] == ["Counter10"]


def test_library_option_and_architecture():
    for board, out in (("romeo", "avr 2"), ("huzzah32", "esp32 1")):
        p = _cli("run", str(SK / "lib15_user"), "--board", board, "--seconds", "0.5", "--library", str(SK / "lib15"))
        assert p.returncode == 0, p.stderr
        assert p.stdout.splitlines()[0] == out


def test_an_undefined_symbol_fails_the_build_naming_it():
    for _ in range(2):   # and again: a module that does not link is never taken as up to date
        p = _cli("build", str(SK / "undefined_symbol"))
        assert p.returncode == 1
        assert "undefined symbol calibrate_sensor(unsigned char) (_Z16calibrate_sensorh)" in p.stderr
        assert "Traceback" not in p.stderr


def test_library_sweep_runs_a_library_example():
    """tools: `python -m rtod_tools.library_sweep LIBS_DIR LIB/EXAMPLE`
    (the measurement of third-party libraries, docs/third_party_libraries.md)."""
    p = subprocess.run([sys.executable, "-m", "rtod_tools.library_sweep", str(SK / "lib15"), "Blinkies/PrintArch",
                        "Blinkies/NoSuchExample", "--seconds", "1"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 1, p.stderr   # one of two fails: the missing example
    lines = p.stdout.splitlines()
    assert lines[0].split()[:3] == ["Blinkies/PrintArch", "run", "ok"]
    assert "no example folder NoSuchExample" in lines[1]
    assert lines[-1] == "-- 1 of 2 build, 1 run 1 s with no firmware error (romeo)"


def test_esp32_sweep_runs_an_example_on_the_huzzah32_through_the_same_sweep():
    """tools: `python -m rtod_tools.esp32_sweep DIR SNIPPET` (emu/core/README.md):
    library_sweep's sweep on the HUZZAH32, its lines 42 wide; a missing folder
    is one error, exit 2."""
    p = subprocess.run([sys.executable, "-m", "rtod_tools.esp32_sweep", str(SK / "lib15"), "Blinkies/PrintArch",
                        "Blinkies/NoSuchExample", "--seconds", "1"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 1, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith("Blinkies/PrintArch" + " " * 24 + " run   ok")
    assert "no example folder NoSuchExample" in lines[1]
    assert lines[-1] == "-- 1 of 2 build, 1 run 1 s with no firmware error (huzzah32)"
    p = subprocess.run([sys.executable, "-m", "rtod_tools.esp32_sweep", str(SK / "no_such_folder")],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and p.stderr.strip().endswith("no_such_folder: no such folder"), p.stderr
