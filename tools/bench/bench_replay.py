#!/usr/bin/env python3
"""Replay speed: a 120 s E4 recording replayed into the same build (open and
closed loop) beside the lockstep run it came from, and the same replay with
the Python reference echo part (tools/rtod_tools/replay/parts.py) in the
kernel's (emu/kernel/echo_replay.h) place. Prints figures; asserts nothing.

    python3 tools/bench/bench_replay.py [--quick] [--repeat N] [--json]

x real time is simulated seconds per second of this process's CPU time,
best of --repeat runs (on a shared machine CPU time moves less than wall
time).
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


def best(fn, repeat: int) -> dict:
    runs = [cpu(fn) for _ in range(repeat)]
    c, w, out = min(runs, key=lambda r: r[0])
    return {"cpu_s": c, "wall_s": w, "cpu_s_all": [round(r[0], 4) for r in runs], "out": out}


def main(argv=None) -> int:
    from rtod_emu.cosim import LockstepRig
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
    rows = {
        "lockstep run (rtod demo)": best(lambda: LockstepRig(scn, trace=True).run(), repeat),
        "record (lockstep + capture)": best(lambda: record_emu(scn), repeat),
        "replay, open loop": best(lambda: replay(rec), repeat),
        "replay, closed loop": best(lambda: replay(rec, loop="closed"), repeat),
        "replay, open loop, Python echo part": best(lambda: replay(rec, echo_part="python"), repeat),
        "replay, closed loop, Python echo part": best(lambda: replay(rec, loop="closed", echo_part="python"),
                                                      repeat),
        "replay, open loop, fast-forward off": best(lambda: replay(rec, fast_forward=False), 1),
    }
    if a.json:
        print(json.dumps({"machine": machine(), "sim_s": sim, "repeat": repeat, "identical": ok,
                          "rows": {k: {kk: vv for kk, vv in v.items() if kk != "out"} for k, v in rows.items()}},
                         indent=2))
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
