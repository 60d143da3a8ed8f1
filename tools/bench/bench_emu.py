#!/usr/bin/env python3
"""Lockstep emulator speed on the E4 arena scenario: simulated seconds per
wall second, and where the wall time goes (the two firmwares' native
execution, the other board calls, the Python models and glue, the host
stack, the network and scheduler). Prints figures; asserts nothing.

    python3 tools/bench/bench_emu.py [--quick] [--duration S] [--json]
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import machine, machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse
import json
import sys
import time


def run_plain(duration: float, trace: bool) -> dict:
    from rtod_emu.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    rig = LockstepRig(Scenario.load("e4_arena").with_overrides(duration_s=duration), trace=trace)
    t = time.perf_counter()
    s = rig.run()
    wall = time.perf_counter() - t
    return {"wall_s": wall, "x_realtime": duration / wall, "summary": s}


def run_instrumented(duration: float) -> dict:
    """The same run with every board call and the robot/host steps timed."""
    from rtod_emu.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    rig = LockstepRig(Scenario.load("e4_arena").with_overrides(duration_s=duration), trace=False)
    acc: dict[str, float] = {}
    calls: dict[str, int] = {}
    pc = time.perf_counter

    def wrap(obj, name, key):
        f = getattr(obj, name)

        def g(*a, **k):
            t = pc()
            v = f(*a, **k)
            acc[key] = acc.get(key, 0.0) + pc() - t
            calls[key] = calls.get(key, 0) + 1
            return v
        setattr(obj, name, g)

    boards = {"huzzah32": rig.robot.huzzah, "romeo": rig.robot.romeo}
    for bname, b in boards.items():
        # the scheduler calls the native module directly on its hot path and
        # the Board wrapper elsewhere: time both (a wrapper's time includes
        # its module call, so module calls made through a wrapper are not
        # wrapped twice: only the module's own functions are)
        mod = b.module
        for m in ("run_until", "now_ns", "pending_outputs", "take_pin_events", "uart_take_tx",
                  "uart_baud", "udp_take_tx", "drive_pin", "uart_inject", "udp_inject"):
            if hasattr(mod, m):
                wrap(mod, m, f"{bname}.{m}")
    wrap(rig.robot, "step", "robot.step")
    wrap(rig.host, "tick", "host.tick")
    t = pc()
    rig.run()
    wall = pc() - t
    fw = {b: acc.get(f"{b}.run_until", 0.0) for b in boards}
    other_board = sum(v for k, v in acc.items() if "." in k and k.split(".")[0] in boards
                      and not k.endswith("run_until"))
    robot = acc.get("robot.step", 0.0)
    host = acc.get("host.tick", 0.0)
    parts = {
        "huzzah32 firmware (native run_until)": fw["huzzah32"],
        "romeo firmware (native run_until)": fw["romeo"],
        "other board calls (pybind11)": other_board,
        "models + glue (Python, robot side)": robot - sum(fw.values()) - other_board,
        "host stack ticks (Python)": host,
        "network + scheduler (Python)": wall - robot - host,
    }
    quanta = calls.get("robot.step", 1)
    return {"wall_s": wall, "x_realtime": duration / wall, "quanta": quanta,
            "quantum_ms": rig.quantum_ns / 1e6, "parts_s": parts,
            "us_per_quantum": {k: v / quanta * 1e6 for k, v in parts.items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 s of simulated time instead of 120 s")
    ap.add_argument("--duration", type=float, help="simulated seconds")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    dur = a.duration or (20.0 if a.quick else 120.0)
    plain = run_plain(dur, trace=False)
    traced = run_plain(dur, trace=True)
    inst = run_instrumented(dur)
    if a.json:
        print(json.dumps({"machine": machine(), "duration_s": dur, "plain": {k: v for k, v in plain.items()
                                                                             if k != "summary"},
                          "traced": {k: v for k, v in traced.items() if k != "summary"},
                          "instrumented": inst}, indent=2))
        return 0
    print(f"bench_emu: lockstep E4 arena, {dur:g} s simulated")
    print(f"machine: {machine_line()}")
    s = plain["summary"]
    print(f"  run: {s['tof_messages']} ToF messages, {s['output_spikes']} output spikes, {s['turns']} turns, "
          f"{s['collisions']} collisions, quantum {s['quantum_ms']:g} ms")
    print(f"  {'mode':28s} {'wall s':>8s} {'x real time':>12s}")
    print(f"  {'trace off':28s} {plain['wall_s']:8.3f} {plain['x_realtime']:12.1f}")
    print(f"  {'trace on (as rtod demo)':28s} {traced['wall_s']:8.3f} {traced['x_realtime']:12.1f}")
    print(f"  {'instrumented':28s} {inst['wall_s']:8.3f} {inst['x_realtime']:12.1f}")
    print(f"  where the time goes ({inst['quanta']} quanta of {inst['quantum_ms']:g} ms; instrumented run):")
    for k, v in inst["parts_s"].items():
        print(f"    {k:40s} {v:7.3f} s {100 * v / inst['wall_s']:5.1f} %  {inst['us_per_quantum'][k]:6.2f} us/quantum")
    target = 1000.0
    if plain["x_realtime"] < target:
        print(f"  below the {target:g}x target: see docs/benchmarks.md (Lockstep emulator) for why")
    return 0


if __name__ == "__main__":
    sys.exit(main())
