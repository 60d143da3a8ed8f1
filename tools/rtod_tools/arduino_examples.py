"""The Arduino examples as a conformance sweep of the native core.

Where the examples are:

* the IDE's examples (01.Basics ... 10.StarterKit_BasicKit) ship in Debian's
  `arduino` package (/usr/share/doc/arduino/examples); the IDE itself needs
  a Java runtime, so tools/setup.sh only unpacks that package
  (`apt-get download arduino` + `dpkg-deb -x`) into build/arduino-examples;
  `RTOD_ARDUINO_EXAMPLES` points at another copy;
* the AVR libraries' examples (EEPROM, Wire, SPI, SoftwareSerial) ship with
  arduino-core-avr, which the rig needs anyway.

`python -m rtod_tools.arduino_examples [--all | NAME ...] [--board romeo]
[--seconds 10] [--json]` builds each with `rtod sketch build` and runs it
for the given virtual seconds, each in its own process; it prints one line
per example (ok, build error with the first compiler error, firmware error,
hang or crash) and the counts.
emu/tests/test_arduino_examples.py runs `REPRESENTATIVE` in `make test`.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

#: one or two per group of the issue (Basics, Digital, Analog, Communication,
#: Control, Sensors, Strings, StarterKit) and one per library (EEPROM, Wire,
#: SPI, SoftwareSerial; emu/core/libraries)
REPRESENTATIVE = (
    "01.Basics/Blink",
    "01.Basics/AnalogReadSerial",
    "02.Digital/BlinkWithoutDelay",
    "02.Digital/StateChangeDetection",
    "03.Analog/AnalogInOutSerial",
    "04.Communication/ReadASCIIString",
    "04.Communication/SerialEvent",
    "05.Control/switchCase2",
    "06.Sensors/Ping",
    "08.Strings/StringLength",
    "08.Strings/CharacterAnalysis",
    "10.StarterKit_BasicKit/p04_ColorMixingLamp",
    "EEPROM/eeprom_put",
    "Wire/i2c_scanner",
    "SPI/DigitalPotControl",
    "SoftwareSerial/SoftwareSerialExample",
)
#: the groups whose examples ship with the AVR core (arduino-core-avr, which
#: the native build needs anyway); the others come from the IDE's examples
LIBRARY_GROUPS = ("EEPROM", "Wire", "SPI", "SoftwareSerial")


def _tree() -> Path:
    from rtod_link import native

    return native.source_tree() or Path.cwd()


def ide_examples_dir() -> Path | None:
    env = os.environ.get("RTOD_ARDUINO_EXAMPLES")
    cands = [Path(env)] if env else []
    cands += [Path("/usr/share/doc/arduino/examples"),
              _tree() / "build" / "arduino-examples" / "usr" / "share" / "doc" / "arduino" / "examples"]
    return next((c for c in cands if c.is_dir()), None)


def all_examples() -> dict[str, Path]:
    """name ('01.Basics/Blink', 'EEPROM/eeprom_read') -> sketch folder."""
    from rtod_link.native import build_id_module

    out: dict[str, Path] = {}
    ide = ide_examples_dir()
    if ide is not None:
        for ino in sorted(ide.glob("*/*/*.ino")):
            if ino.stem == ino.parent.name:
                out[f"{ino.parent.parent.name}/{ino.stem}"] = ino.parent
    libs = build_id_module().arduino_avr_dir() / "libraries"
    for ino in sorted(libs.glob("*/examples/**/*.ino")):
        if ino.stem == ino.parent.name:
            out[f"{ino.relative_to(libs).parts[0]}/{ino.stem}"] = ino.parent
    return out


def _check_here(folder: Path, board: str, seconds: float) -> dict:
    from rtod_link.native import FirmwareBuildError
    from rtod_emu.sketch import run_sketch

    try:
        r = run_sketch(folder, board, seconds)
    except FirmwareBuildError as e:
        # the message's first line is the first compiler error (rtod_link.build_log)
        return {"status": "build_error", "detail": str(e).splitlines()[0]}
    if r["firmware_error"]:
        return {"status": "firmware_error", "detail": r["firmware_error"]}
    return {"status": "ok", "detail": f"{r['serial_out_bytes']} serial bytes, {r['pin_events_total']} pin events"}


def check_example(folder: Path, board: str = "romeo", seconds: float = 10.0, timeout_s: float = 300.0) -> dict:
    """Build and run one example in a child process: status ok | build_error |
    firmware_error (a C++ exception, a fault such as SIGFPE from a division by
    zero, or a loop without Arduino calls such as `while (true) {}`, which the
    core's watchdog ends: emu/core/guard.cpp) | hang (no end after timeout_s
    anyway) | crash (the child died of a signal all the same)."""
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "rtod_tools.arduino_examples", "--one", str(folder), "--board", board,
           "--seconds", str(seconds)]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        r = {"status": "hang", "detail": f"no end after {timeout_s:g} s of wall time"}
    else:
        if p.returncode < 0:
            r = {"status": "crash", "detail": f"signal {-p.returncode}: {p.stderr.strip()[-200:]}"}
        else:
            try:
                r = json.loads(p.stdout.strip().splitlines()[-1])
            except (ValueError, IndexError):
                r = {"status": "crash", "detail": (p.stderr or p.stdout).strip()[-300:]}
    r["wall_s"] = round(time.perf_counter() - t0, 2)
    return r


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtod_tools.arduino_examples",
                                 description="Build and run Arduino examples on the native core.")
    ap.add_argument("names", nargs="*", help="examples, e.g. 01.Basics/Blink (default: the representative set)")
    ap.add_argument("--all", action="store_true", help="every example found")
    ap.add_argument("--board", choices=("romeo", "huzzah32"), default="romeo")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--one", type=Path, help=argparse.SUPPRESS)   # check_example's child process
    ap.add_argument("--timeout", type=float, default=300.0, help="wall seconds per example [300]")
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(_check_here(a.one, a.board, a.seconds)))
        return 0
    found = all_examples()
    names = sorted(found) if a.all else (a.names or list(REPRESENTATIVE))
    missing = [n for n in names if n not in found]
    if missing:
        print(f"not found: {', '.join(missing)} (IDE examples: {ide_examples_dir() or 'not unpacked'})",
              file=sys.stderr)
        return 2
    results = {}
    for n in names:
        results[n] = r = check_example(found[n], a.board, a.seconds, a.timeout)
        if not a.json:
            print(f"{r['status']:15s} {r['wall_s']:6.1f} s  {n}: {r['detail']}", flush=True)
    counts = {s: sum(1 for r in results.values() if r["status"] == s)
              for s in ("ok", "build_error", "firmware_error", "hang", "crash")}
    if a.json:
        print(json.dumps({"board": a.board, "seconds": a.seconds, "counts": counts, "results": results}, indent=1))
    else:
        print(", ".join(f"{v} {k}" for k, v in counts.items()) + f" of {len(results)}")
    return 0 if counts["ok"] == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
