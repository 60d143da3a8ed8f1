"""`rtod conformance`: the native Romeo core against the AVR ELF on simavr.

Both run the same stimulus (rtod_emu.conformance: by default the built-in
one -- pings across the range, no echo and over-range, spike trains with the
500 ms timeout, UART commands; or an outside one from --echo-file and
--spike-file), or the same closed-loop scenario (--scenario); their event
logs are aligned and the differences reported, with the tolerances of
docs/fidelity.md, and the first divergence explained by the firmware's
decision margins (rtod_emu.decisions). Exit code 0 when all are within them
and every divergence is explained, 1 when not, 2 when a core cannot run or
an input is bad.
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
    p.add_argument("--image", choices=("romeo_ble", "romeo_ble_test", "romeo_multi"), default=None,
                   help="Romeo image (default: the production build; --scenario: the scenario's)")
    p.add_argument("--quick", action="store_true", help="a shorter stimulus (fewer ToF values and spike trains)")
    p.add_argument("--echo-file", metavar="FILE",
                   help="outside stimulus: one echo width per ping in us per line (0 = no echo)")
    p.add_argument("--spike-file", metavar="FILE", help="outside stimulus: spike-line rise times in us, one per line")
    p.add_argument("--scenario", metavar="SCN",
                   help="a closed-loop scenario with the Romeo native, then on simavr: event traces compared")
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
    from rtod_emu.scenario import ScenarioError
    from rtod_emu.tolerances import TOLERANCES

    from .conformance_loop import run_scenario
    from .demo import run_errors

    files = args.echo_file or args.spike_file
    if args.scenario and (files or args.quick or args.image):
        print("rtod conformance: --scenario runs a closed loop with the scenario's image; --image/--echo-file/"
              "--spike-file/--quick are for the open-loop stimulus", file=sys.stderr)
        return 2
    image = args.image or "romeo_ble"
    try:
        if args.scenario:
            rep = run_scenario(args.scenario)
        elif files:
            rep = conformance.run_files(image, args.echo_file, args.spike_file)
        else:
            rep = conformance.run(image, quick=args.quick)
    except (ValueError, ScenarioError) as e:
        print(f"rtod conformance: {e}", file=sys.stderr)
        return 2
    except run_errors() as e:
        print(f"rtod conformance: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rep, indent=2))
        return 0 if rep["pass"] else 1
    if args.scenario:
        print(f"conformance of scenario {rep['scenario']} ({rep['image']}): Romeo native vs AVR ELF on simavr, "
              f"{rep['sim_s']:.1f} s closed loop (wall: native {rep['wall_s']['native']:.2f} s, simavr "
              f"{rep['wall_s']['simavr']:.2f} s)")
        print(f"  events: {rep['events_native']} native, {rep['events_avr']} AVR; {rep['differences']} beyond "
              f"{rep['time_tolerance_ms']:g} ms / the payload tolerances")
    else:
        print(f"conformance of {rep['image']}: native core vs AVR ELF on simavr, {rep['sim_s']:.1f} s of "
              f"{rep['stimulus']} stimulus (wall: native {rep['wall_s']['native']:.2f} s, simavr "
              f"{rep['wall_s']['simavr']:.2f} s)")
        print(f"  frames: {rep['frames_native']} native, {rep['frames_avr']} AVR, "
              f"{'equal' if rep['frames_equal'] else 'DIFFER: ' + str(rep['first_mismatch'])}")
        for label, key, unit in ROWS:
            v, tol = rep.get(key), TOLERANCES[key]
            ok = "ok" if rep["checks"][key] else "OUT"
            shown = "n/a" if v is None else f"{v:+.3f} {unit}"
            print(f"  {label:<46} {shown:>14}   (|.| <= {tol:g})  {ok}")
        print(f"  UART byte spacing, median: native {rep['uart_byte_spacing_us_native_median']} us, "
              f"AVR {rep['uart_byte_spacing_us_avr_median']} us")
    for tier, key in (("native", "decisions_native"), ("AVR", "decisions_avr")):
        d = rep[key]
        if d["min_decision"] is not None:
            m = d["min_decision"]
            print(f"  smallest decision margin, {tier}: {m['margin_us']:.3f} us ({m['kind']} #{m['index']} at "
                  f"{m['t_s']:.6f} s); {len(d['marginal'])} within the tier tolerance")
    div = rep["first_divergence"]
    if div is not None:
        print(f"  first divergence at {div['t_s']:.6f} s: {div['what']}")
        cause = rep["explained_by"] or div["decision"]
        if cause is not None:
            verdict = "explained by" if rep["explained_by"] else "NOT explained (margins beyond the tolerance):"
            print(f"    {verdict} {cause['decision']} #{cause['index']} at {cause['t_s']:.6f} s: native "
                  f"{cause['outcome_native']} (margin {cause['margin_us_native']:g} us), AVR "
                  f"{cause['outcome_other']} (margin {cause['margin_us_other']:g} us), tolerance "
                  f"{cause['tolerance_us']:g} us")
        else:
            print("    NOT explained: no decision of the two tiers differs before it")
    print(f"unexplained: {rep['unexplained']}")
    print(f"pass: {'true' if rep['pass'] else 'false'}")
    return 0 if rep["pass"] else 1
