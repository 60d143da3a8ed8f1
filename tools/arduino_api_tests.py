#!/usr/bin/env python3
"""ArduinoCore-API's own unit tests against the rig's native core (a measurement,
not part of `make test`: the repository holds no third-party tests).

    python tools/arduino_api_tests.py [--src DIR] [--out build/arduino-api-tests]

--src is a checkout of https://github.com/arduino/ArduinoCore-API (default:
build/ArduinoCore-API, cloned there with git when missing). Each test file of
the groups Print, Stream, String, IPAddress (v4), Common and WCharacter is
compiled on its own with g++ against the ROMEO build of the rig's headers
(emu/core + the installed AVR core's portable sources, exactly as the board
modules compile them) through an `api/` include adapter written into the
output folder (api/String.h -> the rig's Arduino.h, with the `arduino::`
names the tests use); the files that compile are linked with the AVR core's
WString/Print/Stream/WMath/IPAddress, the rig's avr_libc.cpp and the tests'
own mocks (MillisFake gives millis()), and run. Catch2: Debian's catch2 (v2,
/usr/include/catch2/catch.hpp) behind a v3 header shim.

Prints the files that do not compile (first error), the Catch2 summary and
the failing test cases; emu/core/README.md lists the differences and why.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

TREE = Path(__file__).resolve().parents[1]
GROUPS = ("Print", "Stream", "String", "IPAddress", "Common", "WCharacter")
SKIP = re.compile(r"6\.cpp$")          # IPv6 (ArduinoCore-API 1.x): no AVR counterpart
UPSTREAM = "https://github.com/arduino/ArduinoCore-API"

ADAPTER = {
    "api/ArduinoAPI.h": "#pragma once\n#include <Arduino.h>\n#include <IPAddress.h>\n"
                        "namespace arduino {\nusing ::String; using ::StringSumHelper; using ::Print;\n"
                        "using ::Printable; using ::Stream; using ::IPAddress; using ::__FlashStringHelper;\n"
                        "using ::isAlphaNumeric; using ::isAlpha; using ::isAscii; using ::isWhitespace;\n"
                        "using ::isControl; using ::isDigit; using ::isGraph; using ::isLowerCase;\n"
                        "using ::isPrintable; using ::isPunct; using ::isSpace; using ::isUpperCase;\n"
                        "using ::isHexadecimalDigit; using ::toAscii; using ::toLowerCase; using ::toUpperCase;\n"
                        "}\nusing namespace arduino;\n",
    "catch2/catch_test_macros.hpp": "#pragma once\n#include <catch2/catch.hpp>\n",
    "catch2/catch_approx.hpp": "#pragma once\n#include <catch2/catch.hpp>\n",
    "catch_main.cpp": "#define CATCH_CONFIG_MAIN\n#include <catch2/catch.hpp>\n",
}
for _h in ("String", "Print", "Stream", "IPAddress", "WCharacter", "Common", "Printable", "itoa"):
    ADAPTER[f"api/{_h}.h"] = '#pragma once\n#include "ArduinoAPI.h"\n'
ADAPTER["api/deprecated-avr-comp/avr/dtostrf.h"] = '#pragma once\n#include <avr_libc.h>\n'


def _avr_core() -> Path:
    sys.path.insert(0, str(TREE / "firmware"))
    import build_id

    return build_id.arduino_avr_dir() / "cores" / "arduino"


def flags(out: Path) -> list[str]:
    return ["-std=gnu++17", "-w", "-DHOST", "-DRTOD_NATIVE=1", "-DARDUINO=10819", "-DRTOD_BOARD_ROMEO=1",
            "-DARDUINO_ARCH_AVR=1", "-DARDUINO_AVR_UNO=1", f"-I{out}", f"-I{TREE / 'emu/core'}",
            "-idirafter", str(_avr_core())]


def compile_one(src: Path, obj: Path, fl: list[str], extra: list[str] = ()) -> str | None:
    r = subprocess.run(["g++", *fl, *extra, "-c", str(src), "-o", str(obj)], capture_output=True, text=True)
    if r.returncode == 0:
        return None
    first = next((ln for ln in r.stderr.splitlines() if "error" in ln), r.stderr.strip()[-300:])
    return first.replace(str(src.parent) + "/", "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--src", type=Path, default=TREE / "build" / "ArduinoCore-API")
    ap.add_argument("--out", type=Path, default=TREE / "build" / "arduino-api-tests")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    a = ap.parse_args(argv)
    if not (a.src / "test").is_dir():
        print(f"cloning {UPSTREAM} into {a.src}", file=sys.stderr)
        subprocess.run(["git", "clone", "--depth", "1", UPSTREAM, str(a.src)], check=True)
    if not Path("/usr/include/catch2/catch.hpp").is_file():
        print("Catch2 v2 is missing: apt-get install catch2", file=sys.stderr)
        return 2
    out = a.out.resolve()
    shutil.rmtree(out, ignore_errors=True)
    for rel, text in ADAPTER.items():
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_text(text)
    obj = out / "obj"
    obj.mkdir()
    fl = flags(out)
    test_inc = ["-I", str(a.src / "test" / "include")]
    tests = [p for g in GROUPS for p in sorted((a.src / "test" / "src" / g).glob("*.cpp")) if not SKIP.search(p.name)]
    support = [a.src / "test" / "src" / n for n in ("MillisFake.cpp", "PrintMock.cpp", "StreamMock.cpp")]
    avr = _avr_core()
    dut = [avr / n for n in ("WString.cpp", "Print.cpp", "Stream.cpp", "WMath.cpp", "IPAddress.cpp")]
    jobs = [(p, obj / f"t{i}.o", test_inc) for i, p in enumerate(tests)]
    jobs += [(p, obj / f"s{i}.o", test_inc) for i, p in enumerate(support)]
    # as CMakeLists.txt compiles them (WMath's map() is replaced by the rig's)
    jobs += [(p, obj / f"d{i}.o", ["-include", str(TREE / "emu/core/Arduino.h")]
              + (["-Dmap=rtod_wmath_map_unused"] if p.name == "WMath.cpp" else [])) for i, p in enumerate(dut)]
    jobs += [(TREE / "emu/core/avr_libc.cpp", obj / "avr_libc.o", []), (out / "catch_main.cpp", obj / "main.o", [])]
    with ThreadPoolExecutor(a.jobs) as ex:
        errs = list(ex.map(lambda j: compile_one(j[0], j[1], fl, j[2]), jobs))
    failed = {j[0]: e for j, e in zip(jobs, errs) if e}
    for p in failed:
        if p not in tests:
            print(f"support file does not compile: {p}: {failed[p]}", file=sys.stderr)
            return 2
    print(f"{len(tests) - len(failed)} of {len(tests)} test files compile")
    for p, e in failed.items():
        print(f"  does not compile: {p.relative_to(a.src)}: {e}")
    objs = [str(j[1]) for j in jobs if j[0] not in failed]
    exe = out / "api_tests"
    subprocess.run(["g++", *objs, "-o", str(exe)], check=True)
    r = subprocess.run([str(exe), "--reporter", "compact"], capture_output=True, text=True)
    fails = [ln for ln in r.stdout.splitlines() if "failed" in ln.lower() and ln.strip()]
    for ln in fails[:60]:
        print("  " + ln.replace(str(a.src) + "/", ""))
    summary = subprocess.run([str(exe), "--list-tests"], capture_output=True, text=True).stdout.strip().splitlines()
    print(summary[-1] if summary else "")
    print(r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
