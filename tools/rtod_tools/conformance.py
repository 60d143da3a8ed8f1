"""`rtod conformance`: the native Romeo core against the AVR ELF on simavr.

Both run the same fixed stimulus (rtod_emu.conformance: pings across the
range, no echo and over-range, spike trains with the 500 ms timeout, UART
commands); their event logs are aligned and the differences reported, with
the tolerances of docs/fidelity.md. Exit code 0 when all are within them, 1
when not, 2 when a core cannot run.
"""
from __future__ import annotations

import argparse
import json
import sys


def register(sub) -> None:
    p = sub.add_parser("conformance", help="native Romeo core vs its AVR ELF on simavr: aligned event logs",
                       description="Run the same fixed stimulus on the native build of a Romeo image and on its "
                                   "AVR ELF under simavr, align the two event logs and report the differences "
                                   "(UART frames, ToF read, echo end -> first byte, spike -> turn, the 500 ms "
                                   "timeout, ping period) against the tolerances of docs/fidelity.md.")
    p.add_argument("--image", choices=("romeo_ble", "romeo_ble_test"), default="romeo_ble",
                   help="Romeo image (default: the production build)")
    p.add_argument("--quick", action="store_true", help="a shorter stimulus (fewer ToF values and spike trains)")
    p.add_argument("--json", action="store_true", help="print the whole report as JSON")
    p.set_defaults(func=run)


ROWS = [  # (label, key, unit)
    ("ToF read, AVR - native, median", "tof_diff_us_median", "us"),
    ("ToF read, AVR - native, max |d|", "tof_diff_us_max_abs", "us"),
    ("echo end -> first TX byte, diff of medians", "echo_end_to_tx_diff_us_median", "us"),
    ("spike -> turn (M2 DIR low), median diff", "spike_to_turn_diff_us_median", "us"),
    ("last spike -> forward (timeout), median diff", "timeout_diff_us_median", "us"),
    ("ping period, median diff", "ping_period_diff_us_median", "us"),
]


def run(args: argparse.Namespace) -> int:
    from rtod_emu import conformance

    from .demo import run_errors

    try:
        rep = conformance.run(args.image, quick=args.quick)
    except run_errors() as e:
        print(f"rtod conformance: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rep, indent=2))
        return 0 if rep["pass"] else 1
    print(f"conformance of {rep['image']}: native core vs AVR ELF on simavr, {rep['sim_s']:.1f} s of stimulus "
          f"(wall: native {rep['wall_s']['native']:.2f} s, simavr {rep['wall_s']['simavr']:.2f} s)")
    print(f"  frames: {rep['frames_native']} native, {rep['frames_avr']} AVR, "
          f"{'equal' if rep['frames_equal'] else 'DIFFER: ' + str(rep['first_mismatch'])}")
    for label, key, unit in ROWS:
        v, tol = rep.get(key), conformance.TOLERANCES[key]
        ok = "ok" if rep["checks"][key] else "OUT"
        shown = "n/a" if v is None else f"{v:+.3f} {unit}"
        print(f"  {label:<46} {shown:>14}   (|.| <= {tol:g})  {ok}")
    print(f"  UART byte spacing, median: native {rep['uart_byte_spacing_us_native_median']} us, "
          f"AVR {rep['uart_byte_spacing_us_avr_median']} us")
    print(f"pass: {'true' if rep['pass'] else 'false'}")
    return 0 if rep["pass"] else 1
