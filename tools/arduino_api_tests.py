#!/usr/bin/env python3
"""ArduinoCore-API's own unit tests against the rig's native core (a measurement,
not part of `make test`: the repository holds no third-party tests).

    python tools/arduino_api_tests.py [--src DIR] [--out build/arduino-api-tests]

--src is a checkout of https://github.com/arduino/ArduinoCore-API (default:
build/ArduinoCore-API, cloned there with git when missing). Every test file
under test/src (77 in 1.5.2: the top-level mocks and helpers are support
files) is compiled with g++ against the ROMEO build of the rig's headers
(emu/core + the installed AVR core's portable sources, exactly as the board
modules compile them) through an `api/` include adapter written into the
output folder (api/String.h -> the rig's Arduino.h, with the `arduino::`
names the tests use). A file that does not compile is split into its test
cases, each compiled alone: the cases that compile are kept (one file per
test file, its preamble and those cases), each one that does not is listed
with its first error, so one case's error hides no other. The compiled
cases are linked with the AVR core's WString/Print/Stream/WMath/IPAddress,
the rig's avr_libc.cpp and the tests' own mocks (MillisFake gives millis())
and run. Catch2: Debian's catch2 (v2, /usr/include/catch2/catch.hpp) behind
a v3 header shim.

Prints the files considered, each file or case that does not compile (first
error), the failing test cases and the counts of cases compiled and passed;
emu/core/README.md lists the differences and why.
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
#: test/src's top-level files: the tests' mocks and helpers, not tests
SUPPORT = ("MillisFake.cpp", "PrintMock.cpp", "StreamMock.cpp", "dtostrf.cpp", "itoa.cpp")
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
for _h in ("String", "Print", "Stream", "IPAddress", "WCharacter", "Common", "Printable", "itoa", "CanMsg",
           "CanMsgRingbuffer", "RingBuffer"):
    ADAPTER[f"api/{_h}.h"] = '#pragma once\n#include "ArduinoAPI.h"\n'
ADAPTER["api/deprecated-avr-comp/avr/dtostrf.h"] = '#pragma once\n#include <avr_libc.h>\n'


def _avr_core() -> Path:
    sys.path.insert(0, str(TREE / "firmware"))
    import build_id

    return build_id.arduino_avr_dir() / "cores" / "arduino"


def flags(out: Path) -> list[str]:
    return ["-std=gnu++17", "-w", "-DHOST", "-DRTOD_NATIVE=1", "-DARDUINO=10819", "-DRTOD_BOARD_ROMEO=1",
            "-DARDUINO_ARCH_AVR=1", "-DARDUINO_AVR_UNO=1", "-D__AVR__=1", "-D__AVR_ATmega328P__=1",
            "-DF_CPU=16000000L", f"-I{out}", f"-I{TREE / 'emu/core'}",
            "-idirafter", str(_avr_core())]


def compile_one(src: Path, obj: Path, fl: list[str], extra: list[str] = ()) -> str | None:
    r = subprocess.run(["g++", *fl, *extra, "-c", str(src), "-o", str(obj)], capture_output=True, text=True)
    if r.returncode == 0:
        return None
    first = next((ln for ln in r.stderr.splitlines() if "error" in ln), r.stderr.strip()[-300:])
    return first.replace(str(src.parent) + "/", "")


_CASE = re.compile(r"^[ \t]*(TEST_CASE|SCENARIO|TEMPLATE_TEST_CASE)[ \t]*\(", re.M)


def _block_end(text: str, start: int) -> int:
    """The index after the brace block that opens at or after `start`
    (strings, characters and comments skipped)."""
    i, depth, n = start, 0, len(text)
    while i < n:
        c = text[i]
        if c == "/" and text.startswith("//", i):
            i = text.find("\n", i)
            i = n if i < 0 else i
        elif c == "/" and text.startswith("/*", i):
            i = text.find("*/", i) + 2
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            i = j
        elif c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
            if depth == 0:
                return i + 1
        i += 1
    return n


def split_cases(text: str) -> tuple[str, list[tuple[str, str]]]:
    """A test file's preamble and its (case name, case text) blocks."""
    starts = [m.start() for m in _CASE.finditer(text)]
    if not starts:
        return text, []
    cases = []
    for s in starts:
        e = _block_end(text, text.index("{", s))
        m = re.match(r'[^(]*\(\s*"((?:[^"\\]|\\.)*)"', text[s:e])
        cases.append((m.group(1) if m else text[s:s + 40], text[s:e]))
    return text[:starts[0]], cases


def _split_file(src: Path, obj: Path, fl: list[str], extra: list[str], work: Path):
    """Compile a file that failed case by case; the object of the cases that
    compile (or None) and [(case name, first error)] of those that do not."""
    text = src.read_text(errors="replace")
    pre, cases = split_cases(text)
    work.mkdir(parents=True, exist_ok=True)
    line = f'#line 1 "{src}"\n'
    ok, bad = [], []
    for k, (name, body) in enumerate(cases):
        f = work / f"case{k}.cpp"
        f.write_text(line + pre + f'\n#line {text[:text.index(body)].count(chr(10)) + 1} "{src}"\n' + body + "\n")
        err = compile_one(f, work / f"case{k}.o", fl, extra)
        (ok if err is None else bad).append((name, body) if err is None else (name, err))
    if not ok:
        return None, bad, len(ok)
    f = work / "kept.cpp"
    f.write_text(line + pre + "".join(f'\n#line {text[:text.index(b)].count(chr(10)) + 1} "{src}"\n' + b + "\n"
                                      for _, b in ok))
    err = compile_one(f, obj, fl, extra)
    if err:
        return None, bad + [("(the compiling cases together)", err)], 0
    return obj, bad, len(ok)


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
    root = a.src / "test" / "src"
    tests = sorted(p for p in root.rglob("*.cpp") if not (p.parent == root and p.name in SUPPORT))
    support = [root / n for n in ("MillisFake.cpp", "PrintMock.cpp", "StreamMock.cpp")]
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
    objs = [str(j[1]) for j in jobs if j[0] not in failed]
    # files that do not compile: case by case
    split = {}
    with ThreadPoolExecutor(a.jobs) as ex:
        results = list(ex.map(lambda ip: _split_file(ip[1], obj / f"k{ip[0]}.o", fl, test_inc + ["-I", str(ip[1].parent)],
                                                     out / "cases" / str(ip[0])),
                              enumerate(failed)))
    for p, (o, bad, n_ok) in zip(failed, results):
        split[p] = (bad, n_ok)
        if o is not None:
            objs.append(str(o))
    whole = len(tests) - len(failed)
    partly = sum(1 for b, n in split.values() if n)
    print(f"{len(tests)} test files considered: {whole} compile whole, {partly} in part (case by case), "
          f"{len(failed) - partly} not at all")
    n_bad = 0
    for p, (bad, n_ok) in split.items():
        rel = p.relative_to(a.src)
        if not bad:
            continue
        print(f"  {rel}: {len(bad)} case(s) do not compile" + (f", {n_ok} do" if n_ok else ""))
        for name, err in bad:
            n_bad += 1
            print(f"    - {name}: {err}")
        if not split[p][0] and not n_ok:
            print(f"    (no test case found: {failed[p]})")
    exe = out / "api_tests"
    subprocess.run(["g++", *objs, "-o", str(exe)], check=True)
    r = subprocess.run([str(exe), "--reporter", "compact"], capture_output=True, text=True)
    fails = [ln for ln in r.stdout.splitlines() if "failed" in ln.lower() and ln.strip()]
    for ln in fails[:60]:
        print("  " + ln.replace(str(a.src) + "/", ""))
    listed = subprocess.run([str(exe), "--list-test-names-only"], capture_output=True, text=True).stdout
    n_cases = len([ln for ln in listed.splitlines() if ln.strip()])
    tail = r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr.strip()
    m = re.search(r"Failed (\d+) test case", tail)   # compact reporter: "Failed 3 test cases, ..."
    n_failed_cases = int(m.group(1)) if m else 0
    print(f"test cases: {n_cases + n_bad} found, {n_cases} compiled, {n_cases - n_failed_cases} passed, "
          f"{n_failed_cases} failed, {n_bad} do not compile")
    print(tail)
    return 0


if __name__ == "__main__":
    sys.exit(main())
