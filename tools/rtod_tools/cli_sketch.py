"""`rtod sketch`: build and run any Arduino sketch folder natively, in virtual time
(rtod_emu.sketch)."""
from __future__ import annotations

from . import argtypes

import json
import sys


def register(sub) -> None:
    p = sub.add_parser("sketch", help="build or run any Arduino sketch folder on the native core",
                       description="A sketch folder holds <folder name>.ino (plus .ino/.h/.cpp files), as the "
                                   "Arduino IDE opens it. It is preprocessed as the IDE does, compiled against the "
                                   "rig's core for the board and cached by its source hash (rebuilt only when a "
                                   "file of it, of the core or of the installed AVR core changed).")
    ssub = p.add_subparsers(dest="sketch_cmd", metavar="ACTION")
    b = ssub.add_parser("build", help="build a sketch folder (or find its build up to date)")
    b.add_argument("dir", help="the sketch folder (or its main .ino)")
    b.add_argument("--board", choices=("romeo", "huzzah32"), default="romeo")
    b.add_argument("--json", action="store_true")
    _library_option(b)
    b.set_defaults(func=build)
    r = ssub.add_parser("run", help="build if needed, then run in virtual time and print the serial output")
    r.add_argument("dir", help="the sketch folder (or its main .ino)")
    r.add_argument("--board", choices=("romeo", "huzzah32"), default="romeo")
    r.add_argument("--seconds", type=argtypes.seconds, default=10.0, help="virtual seconds to run [10]")
    r.add_argument("--serial-in", default="", metavar="TEXT",
                   help="text sent to Serial once the sketch has begun it (\\n, \\r, \\t understood)")
    r.add_argument("--no-fast-forward", action="store_true", help="run every loop() pass")
    r.add_argument("--json", action="store_true",
                   help="a JSON summary: serial_out, pin_events, firmware_error, sim_time_s, wall_time_s, ...")
    _library_option(r)
    g = r.add_argument_group("stimulus (rtod_emu.stimulus; times in virtual seconds)")
    g.add_argument("--stimulus", metavar="FILE.toml", help="pin levels/pulses, analog values, serial bytes, wifi, I2C peers")
    g.add_argument("--pin", action="append", default=[], metavar="PIN=LEVEL@T", help="drive an input pin from T on")
    g.add_argument("--pulse", action="append", default=[], metavar="PIN@T:WIDTH_US", help="one high pulse")
    g.add_argument("--analog", action="append", default=[], metavar="PIN=VALUE[@T]", help="what analogRead gives")
    g.add_argument("--serial-at", action="append", default=[], metavar="T:TEXT", help="bytes on Serial at T")
    g.add_argument("--wifi", choices=("up", "down"), help="HUZZAH32: the access point's link at power-on")
    g.add_argument("--i2c", action="append", default=[], metavar="FILE.toml", help="I2C peers ([[i2c]] register maps)")
    r.set_defaults(func=run)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _library_option(p) -> None:
    p.add_argument("--library", action="append", default=[], metavar="DIR",
                   help="a library folder, or a folder of libraries (repeatable); also searched: the sketch's "
                        "libraries/, RTOD_LIBRARIES, the sketchbook's libraries/ (RTOD_SKETCHBOOK, ~/Arduino)")


def _errors():
    from rtod_link.native import FirmwareBuildError, NativeModuleMissing, StaleFirmware
    from rtod_emu.sketch import SketchError

    return (SketchError, FirmwareBuildError, NativeModuleMissing, StaleFirmware)


def build(a) -> int:
    from rtod_emu.sketch import build_sketch

    try:
        r = build_sketch(a.dir, a.board, a.library)
    except _errors() as e:
        print(f"rtod sketch build: {e}", file=sys.stderr)
        return 1
    if a.json:
        print(json.dumps(r, indent=1))
    else:
        state = f"built in {r['build_s']:.1f} s" if r["rebuilt"] else "up to date"
        print(f"{r['sketch']}: image {r['image']} ({a.board}), firmware id {r['firmware_id']}, {state}")
    return 0


def _unescape(text: str) -> bytes:
    return text.replace("\\n", "\n").replace("\\r", "\r").replace("\\t", "\t").encode()


def _stimulus(a):
    from rtod_emu import stimulus

    st = stimulus.from_options(a.pin, a.pulse, a.analog, a.serial_at, a.wifi, a.i2c, seconds=a.seconds)
    if a.stimulus:
        st = stimulus.merge(stimulus.load(a.stimulus, a.seconds), st)
    return st


def run(a) -> int:
    from rtod_emu.sketch import run_sketch
    from rtod_emu.stimulus import StimulusError

    try:
        st = _stimulus(a)
        r = run_sketch(a.dir, a.board, a.seconds, _unescape(a.serial_in), fast_forward=not a.no_fast_forward,
                       library_dirs=a.library, stimulus=st)
    except StimulusError as e:
        print(f"rtod sketch run: {e}", file=sys.stderr)
        return 2
    except _errors() as e:
        print(f"rtod sketch run: {e}", file=sys.stderr)
        return 1
    if a.json:
        print(json.dumps(r, indent=1))
    else:
        sys.stdout.write(r["serial_out"])
        if r["serial_out"] and not r["serial_out"].endswith("\n"):
            sys.stdout.write("\n")
        print(f"-- {r['sim_time_s']:.3f} s simulated in {r['wall_time_s']:.3f} s, {r['pin_events_total']} pin "
              f"events" + (f", FIRMWARE ERROR: {r['firmware_error']}" if r["firmware_error"] else ""),
              file=sys.stderr)
    return 1 if r["firmware_error"] else 0
