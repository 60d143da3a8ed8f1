#!/usr/bin/env python3
"""Replay speed: a 120 s E4 recording replayed into the same build (open and
closed loop) beside the lockstep run it came from, and the same replay with
the Python reference echo part (tools/rtod_tools/replay/parts.py) in the
kernel's (emu/kernel/echo_replay.h) place. Prints figures; asserts nothing.

    python3 tools/bench/bench_replay.py [--quick] [--repeat N] [--json]

x real time is simulated seconds per second of this process's CPU time,
best of --repeat runs, the configurations taken in turn (on a shared
machine CPU time moves less than wall time).
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import machine, machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402


def cpu(fn):
    c0, w0 = time.process_time(), time.perf_counter()
    out = fn()
    return time.process_time() - c0, time.perf_counter() - w0, out


def best_of(configs: dict, repeat: int) -> dict:
    """Each configuration `repeat` times, round-robin (so that a change of
    the machine's load hits them all alike); the best CPU time of each.
    A configuration given as (fn, n) runs n times only."""
    runs: dict = {k: [] for k in configs}
    for r in range(repeat):
        for name, fn in configs.items():
            fn, n = fn if isinstance(fn, tuple) else (fn, repeat)
            if r < n:
                c, w, _out = cpu(fn)
                runs[name].append((c, w))
    out = {}
    for name, rs in runs.items():
        c, w = min(rs)
        out[name] = {"cpu_s": c, "wall_s": w, "cpu_s_all": [round(x[0], 4) for x in rs]}
    return out


def main(argv=None) -> int:
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario
    from rtod_tools.replay import record_emu, replay, replay_and_diff

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 s of E4, 1 repeat")
    ap.add_argument("--repeat", type=int, help="runs per configuration, best CPU time kept (default 3)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    repeat = a.repeat or (1 if a.quick else 3)
    scn = Scenario.load("e4_arena")
    if a.quick:
        scn = scn.with_overrides(duration_s=20.0)
    sim = scn.duration_s
    rec = record_emu(scn)
    ok = replay_and_diff(rec).ok and replay_and_diff(rec, loop="closed").ok
    rows = best_of({
        "lockstep run (rtod demo)": lambda: LockstepRig(scn, trace=True).run(),
        "record (lockstep + capture)": lambda: record_emu(scn),
        "replay, open loop": lambda: replay(rec),
        "replay, closed loop": lambda: replay(rec, loop="closed"),
        "replay, open loop, Python echo part": lambda: replay(rec, echo_part="python"),
        "replay, closed loop, Python echo part": lambda: replay(rec, loop="closed", echo_part="python"),
        "replay, open loop, fast-forward off": (lambda: replay(rec, fast_forward=False), 1),
    }, repeat)
    if a.json:
        print(json.dumps({"machine": machine(), "sim_s": sim, "repeat": repeat, "identical": ok,
                          "rows": rows}, indent=2))
        return 0
    print(f"bench_replay: E4 ({sim:g} s) recorded, replayed into the same build (best CPU time of {repeat})")
    print(f"machine: {machine_line()}")
    print(f"  {'run':40s} {'CPU s':>7s} {'x real time':>12s} {'wall s':>7s}")
    for name, r in rows.items():
        print(f"  {name:40s} {r['cpu_s']:7.3f} {sim / r['cpu_s']:12.0f} {r['wall_s']:7.3f}")
    base = rows["lockstep run (rtod demo)"]["cpu_s"]
    print(f"  replay (open loop) / lockstep run: {rows['replay, open loop']['cpu_s'] / base:.2f} of the CPU time; "
          f"closed loop {rows['replay, closed loop']['cpu_s'] / base:.2f}")
    print(f"  replays identical to the recording (open and closed loop): {'yes' if ok else 'NO (a bug)'}")
    return 0


if __name__ == "__main__":
    _sys.exit(main())
