"""`rtod threshold`: the threshold distance through the full closed loop (E1).

For each distance tried, the test-build Romeo sends synthetic ToF for that
distance (58.83 us per cm, the design's constant) through the maxHits filter,
the UART, the bridge and UDP to the host, whose SNN either fires or stays
silent; bisection narrows the distance to `--resolution` cm. Every answer
comes from running the loop.
"""
from __future__ import annotations

import argparse
import json
import sys

from .demo import add_romeo_core, run_errors
from .progress import Progress

US_PER_CM = 58.83


def register(sub) -> None:
    p = sub.add_parser("threshold", help="find the threshold distance through the closed loop (E1)",
                       description="Experiment E1 through the whole emulated loop: for each distance tried the "
                                   "test-build Romeo sends synthetic ToF for it (58.83 us/cm) through maxHits, the "
                                   "UART, the bridge and UDP to the host's SNN; bisection between --lo (must fire) "
                                   "and --hi (must stay silent) narrows the threshold to --resolution cm. Prints "
                                   "the last distance that fires and the first that does not.")
    p.add_argument("--lo", type=float, default=10.0, help="near end of the search [cm] (must fire)")
    p.add_argument("--hi", type=float, default=50.0, help="far end of the search [cm] (must be silent)")
    p.add_argument("--resolution", type=float, default=0.1, help="stop when hi - lo <= this [cm]")
    p.add_argument("--duration", type=float, default=None, help="run per distance [s] (default: scenario's)")
    p.add_argument("--scenario", default="e1_threshold", help="template scenario (test build, synth fixed)")
    p.add_argument("--mode", choices=("fixed", "float64"), help="reference backend arithmetic")
    p.add_argument("--json", action="store_true")
    p.add_argument("--rrd", metavar="FILE", help="write the run at the threshold (the nearest distance that "
                                                 "fires) as a Rerun recording (docs/view.md)")
    p.add_argument("--no-fast-forward", dest="fast_forward", action="store_false",
                   help="step every quantum and run every loop() pass (no idle-pass skipping, no run to the next event; same trace, slower)")
    add_romeo_core(p)
    p.set_defaults(func=run)


def rig_at(scn, cm: float, trace: bool = False):
    """The closed loop with the test build's synthetic ToF of `cm`, not yet run."""
    from rtod_tools.cosim import LockstepRig

    tof = int(round(cm * US_PER_CM))
    return LockstepRig(scn.with_overrides(synth={"mode": "fixed", "a": tof}), trace=trace)


def fires_at(scn, cm: float) -> tuple[bool, dict]:
    tof = int(round(cm * US_PER_CM))
    rig = rig_at(scn, cm)
    s = rig.run()
    return s["output_spikes"] > 0, {"cm": cm, "tof_us": tof, "output_spikes": s["output_spikes"],
                                     "tof_messages": s["tof_messages"], "injected": s["injected_spikes"]}


def run(args: argparse.Namespace) -> int:
    from rtod_emu.scenario import Scenario, ScenarioError

    try:
        scn = Scenario.load(args.scenario)
        if args.duration is not None and args.duration > 0:
            scn = scn.with_overrides(duration_s=args.duration)
        if args.mode:
            scn = scn.with_overrides(host={"mode": args.mode})
        if not args.fast_forward:
            scn = scn.with_overrides(fast_forward=False)
        if args.romeo_core:
            scn = scn.with_overrides(romeo_core=args.romeo_core)
        if scn.firmware != "romeo_ble_test":
            raise ScenarioError("the threshold search needs the test build (synthetic ToF)")
    except ScenarioError as e:
        print(f"rtod threshold: {e}", file=sys.stderr)
        return 2
    if not (0 < args.lo < args.hi) or args.resolution <= 0:
        print("rtod threshold: need 0 < --lo < --hi and --resolution > 0", file=sys.stderr)
        return 2
    if args.duration is not None and args.duration <= 0:
        print("rtod threshold: --duration must be > 0", file=sys.stderr)
        return 2
    from .view.cli import check_rrd_target

    if check_rrd_target(args.rrd):
        print(f"rtod threshold: {check_rrd_target(args.rrd)}", file=sys.stderr)
        return 2
    lo, hi = args.lo, args.hi
    tried = []
    import math
    steps = max(1, math.ceil(math.log2((hi - lo) / args.resolution))) + 2
    prog = Progress("threshold", enabled=not args.json, unit="runs")
    try:
        f, info = fires_at(scn, lo)   # the first build: a bad template fails here, clearly
    except ScenarioError as e:
        print(f"rtod threshold: {e}", file=sys.stderr)
        return 2
    except run_errors() as e:
        print(f"rtod threshold: {e}", file=sys.stderr)
        return 1
    first = (f, info)
    for end, want in ((lo, True), (hi, False)):
        f, info = first if end == lo else fires_at(scn, end)
        tried.append(info)
        prog(len(tried), steps)
        if f != want:
            print(f"rtod threshold: at {end} cm the loop {'is silent' if want else 'fires'}; "
                  f"widen --lo/--hi", file=sys.stderr)
            return 1
    while hi - lo > args.resolution + 1e-9:
        mid = round((lo + hi) / 2, 3)
        f, info = fires_at(scn, mid)
        tried.append(info)
        prog(min(len(tried), steps - 1), steps)
        if f:
            lo = mid
        else:
            hi = mid
    prog(steps, steps)
    result = {"fires_cm": lo, "silent_cm": hi, "romeo_core": scn.romeo_core, "fires_tof_us": int(round(lo * US_PER_CM)),
              "silent_tof_us": int(round(hi * US_PER_CM)), "us_per_cm": US_PER_CM,
              "run_per_distance_s": scn.duration_s, "tried": tried}
    if args.rrd:   # the firing end of the bracket again, traced (the search runs without a trace)
        from .view.record import from_rig, write_rrd

        rig = rig_at(scn, lo, trace=True)
        write_rrd(from_rig(rig, rig.run()), args.rrd)
        result["recording"] = args.rrd
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"threshold distance between {lo:.2f} cm (fires) and {hi:.2f} cm (silent)")
        print(f"  ToF {result['fires_tof_us']} us fires, {result['silent_tof_us']} us silent; "
              f"{len(tried)} closed-loop runs of {scn.duration_s:g} s")
    return 0
