"""Both sketches compile as C++ against a declarations-only stub of the
Arduino API subset the firmware may use (native/stubs), in every build
variant. This catches calls outside the subset and missing declarations
(the .ino files must not rely on the IDE's prototype generation)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

FW = Path(__file__).resolve().parents[1]
STUBS = FW / "tests" / "native" / "stubs"

VARIANTS = [
    ("romeo_ble", []),
    ("romeo_ble", ["-DRTOD_TEST_BUILD=1"]),
    ("huzzah32", ["-DSTUB_ESP32"]),
    ("huzzah32", ["-DSTUB_ESP32", "-DRTOD_WIFI_MODE=RTOD_WIFI_STA", '-DRTOD_WIFI_PASS="a-long-passphrase"',
                  "-DRTOD_HOST_IP=10,0,0,5"]),
]


@pytest.mark.parametrize("sketch,defs", VARIANTS, ids=["romeo", "romeo_test", "huzzah32_ap", "huzzah32_sta"])
def test_sketch_compiles_against_api_subset(sketch, defs):
    cxx = shutil.which("g++")
    if cxx is None:
        pytest.skip("g++ not found")
    # -Wno-error=cpp: the bridge's "link is OPEN" #warning (no secrets.h) is
    # meant to be seen, not to fail the build; checked below
    cmd = [cxx, "-std=gnu++11", "-Wall", "-Wextra", "-Werror", "-Wno-error=cpp", "-fsyntax-only", *defs,
           f"-I{STUBS}", f"-I{FW / 'rtod_link/src'}", f"-I{FW / sketch}"]
    ino = FW / sketch / f"{sketch}.ino"
    r = subprocess.run([*cmd, "-x", "c++", "-include", "Arduino.h", str(ino)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    if sketch == "huzzah32" and not (FW / sketch / "secrets.h").exists():
        assert "OPEN access point and UNAUTHENTICATED link" in r.stderr
    for cpp in sorted((FW / sketch).glob("*.cpp")):
        r = subprocess.run([*cmd, str(cpp)], capture_output=True, text=True)
        assert r.returncode == 0, f"{cpp.name}: {r.stderr}"


def test_secrets_header_is_optional_and_ignored():
    gitignore = (FW.parent / ".gitignore").read_text().split()
    assert "firmware/huzzah32/secrets.h" in gitignore
    template = (FW / "huzzah32" / "secrets.h.template").read_text()
    config = (FW / "huzzah32" / "config.h").read_text()
    assert '__has_include("secrets.h")' in config
    for macro in ("RTOD_WIFI_MODE", "RTOD_WIFI_SSID", "RTOD_WIFI_PASS", "RTOD_HOST_IP"):
        assert f"#define {macro}" in template
        assert f"#define {macro}" in config
