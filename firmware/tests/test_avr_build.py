"""The real AVR build of the Romeo BLE images (the one-sonar robot's two,
the three-sonar robot's romeo_multi; avr-gcc + arduino-core-avr) fits the
ATmega328P: flash <= 32256 B, static RAM <= 1536 B."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

FW = Path(__file__).resolve().parents[1]
CORE = Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino")

pytestmark = pytest.mark.avr


@pytest.fixture(scope="module")
def build_root(tmp_path_factory):
    return tmp_path_factory.mktemp("avr_build")


@pytest.fixture(scope="module")
def avr_build(build_root):
    missing = [t for t in ("avr-gcc", "avr-g++", "avr-objcopy", "avr-size", "make") if shutil.which(t) is None]
    if missing:
        pytest.skip(f"AVR toolchain missing ({', '.join(missing)}): apt-get install gcc-avr avr-libc arduino-core-avr")
    if not (CORE / "Arduino.h").exists():
        pytest.skip(f"Arduino AVR core not found at {CORE}: apt-get install arduino-core-avr")
    # A fresh build tree, so every file is compiled (and its warnings seen).
    r = subprocess.run(["make", "-C", str(FW), "-j4", f"BUILD_ROOT={build_root}"], capture_output=True, text=True,
                       timeout=600)
    return r


def test_build_succeeds_and_fits(avr_build):
    assert avr_build.returncode == 0, avr_build.stdout[-3000:] + avr_build.stderr[-3000:]


@pytest.mark.parametrize("image", ["romeo_ble", "romeo_ble_test", "romeo_multi"])
def test_image_sizes(avr_build, build_root, image):
    m = re.search(rf"^{image}: flash (\d+)/32256 B \(\d+%\), RAM (\d+)/1536 B \(\d+%\)$", avr_build.stdout, re.M)
    assert m, avr_build.stdout[-2000:]
    flash, ram = int(m.group(1)), int(m.group(2))
    assert 1000 < flash <= 32256
    assert 0 < ram <= 1536
    elf = build_root / image / f"{image}.elf"
    hexf = build_root / image / f"{image}.hex"
    assert elf.exists() and hexf.exists()
    lines = hexf.read_text().splitlines()
    assert lines[0].startswith(":") and lines[-1] == ":00000001FF"


def test_own_sources_build_without_warnings(avr_build):
    own = [line for line in avr_build.stderr.splitlines() if "warning" in line and "/firmware/" in line]
    assert not own, "\n".join(own)


def test_test_image_differs(avr_build, build_root):
    a = (build_root / "romeo_ble/romeo_ble.hex").read_text()
    b = (build_root / "romeo_ble_test/romeo_ble_test.hex").read_text()
    assert a != b


def test_size_check_fails_when_over(avr_build, build_root):
    elf = build_root / "romeo_ble" / "romeo_ble.elf"
    r = subprocess.run(["python3", str(FW / "check_size.py"), "--name", "x", "--flash-max", "100", str(elf)],
                       capture_output=True, text=True)
    assert r.returncode == 1
    assert "FAIL flash" in r.stderr
    r = subprocess.run(["python3", str(FW / "check_size.py"), "--name", "x", "--ram-max", "10", str(elf)],
                       capture_output=True, text=True)
    assert r.returncode == 1
    assert "FAIL static RAM" in r.stderr
