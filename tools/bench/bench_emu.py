#!/usr/bin/env python3
"""Lockstep emulator speed: every shipped scenario with fast-forward on and
off, side by side in one run (x real time, idle loop() passes skipped,
quanta stepped), and where the time goes part by part. Prints figures;
asserts nothing.

    python3 tools/bench/bench_emu.py [--quick] [--repeat N] [--scenario NAME ...] [--json]

Each run is as `rtod demo` makes it (trace on, reference backend). x real
time is simulated seconds per second of this process's CPU time, the best
of --repeat runs (on a shared machine the CPU time moves less than the wall
time; both are printed). The runs go in rounds (every scenario on and off,
then again), so that one configuration's runs lie a round apart: this VM's
speed moves by up to ~2x within seconds, and back-to-back runs would share
its moment. A fixed Python loop timed at each round (benchinfo.gauge_ms)
shows how far the machine moved. Five rounds by default: in the lead's log
of the same loop 10 s apart (2026-12-25, 05:46-06:50 UTC, 380 samples;
`benchinfo.py log` takes one), 176 ran at the VM's slow speed (18-25 ms
against 10-14 ms), in stretches of 10 s to a few minutes, so the best of
five rounds is most often a fast one. The per-part table times the
kernel's parts from inside C++ (Robot.set_profile) in a separate run, so
its clock reads do not touch the speed figures.
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import gauge_line, gauge_ms, machine, machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse
import json
import sys
import time

GOAL_X = 1000.0          # issue 8: E4 (rtod demo) at >= 1000x real time
EVERY_X = 400.0          # issue 25: every shipped scenario at >= 400x
QUICK_CAP_S = 20.0


def _rig(name: str, ff: bool, duration: float | None):
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    scn = Scenario.load(name)
    if duration is not None:
        scn = scn.with_overrides(duration_s=duration)
    return LockstepRig(scn, trace=True, fast_forward=ff)


def timed_run(name: str, ff: bool, duration: float | None) -> dict:
    rig = _rig(name, ff, duration)
    c0, w0 = time.process_time(), time.perf_counter()
    s = rig.run()
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    sim = s["sim_time_s"]
    return {"cpu_s": cpu, "wall_s": wall, "x_cpu": sim / cpu if cpu > 0 else float("inf"),
            "x_wall": sim / wall, "sim_s": sim, "passes_skipped": s["passes_skipped"],
            "passes_run": (s_r := rig.robot.counters())["romeo_core"]["passes_run"]
            + s_r["huzzah32_core"]["passes_run"], "quanta_stepped": s["quanta_stepped"],
            "output_spikes": s["output_spikes"], "turns": s["turns"]}


def best_of(runs: list[dict]) -> dict:
    best = dict(min(runs, key=lambda r: r["cpu_s"]))
    best["cpu_s_all"] = [round(r["cpu_s"], 4) for r in runs]
    return best


def rounds(names: list[str], durations: dict, repeat: int, progress=None) -> tuple[dict, list[float]]:
    """{(name, ff): [run, ...]} from `repeat` rounds over every scenario, ff
    on and off, and the gauge's samples (one per round and one at the end)."""
    runs: dict = {(n, ff): [] for n in names for ff in (True, False)}
    gauge = []
    for i in range(repeat):
        gauge.append(gauge_ms())
        for name in names:
            for ff in (True, False):
                runs[(name, ff)].append(timed_run(name, ff, durations[name]))
            if progress:
                progress(i, name, runs[(name, True)][-1], runs[(name, False)][-1])
    gauge.append(gauge_ms())
    return runs, gauge


def profiled_run(name: str, ff: bool, duration: float | None) -> dict:
    """Seconds per part: the boards' firmware (run_until), the sensor with
    its ray cast, the world, the kernel's own routing and trace, the host
    stack (ticks and bulk idle ticks), the network and the Python scheduler.
    Every part is timed by the wall clock (the kernel's and the rig's own
    timers are), so the remainder is the run's wall time less the parts: a
    CPU total would mix the two clocks and, on a loaded machine, shrink the
    remainder."""
    rig = _rig(name, ff, duration)
    rig.robot.kernel.set_profile(True)
    c0, w0 = time.process_time(), time.perf_counter()
    s = rig.run()
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    prof = dict(rig.robot.kernel.profile())
    robot = rig.timing["robot"]
    parts = {k: v for k, v in prof.items()}
    parts["kernel routing + trace (C++)"] = max(0.0, robot - sum(prof.values()))
    parts["host stack (Python + C++ idle ticks)"] = rig.timing["host"]
    parts["network + scheduler (Python)"] = max(0.0, wall - robot - rig.timing["host"])
    return {"cpu_s": cpu, "wall_s": wall, "sim_s": s["sim_time_s"], "parts_s": parts,
            "ms_per_sim_s": {k: 1e3 * v / s["sim_time_s"] for k, v in parts.items()}}


def main(argv=None) -> int:
    from rtod_emu.scenario import Scenario, shipped

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"cap every run at {QUICK_CAP_S:g} s simulated, 1 repeat")
    ap.add_argument("--repeat", type=int, help="runs per configuration, best CPU time kept (default 5: rounds, see above)")
    ap.add_argument("--scenario", action="append", help="only these scenarios (default: every shipped one)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.repeat is not None and a.repeat < 1:
        ap.error("--repeat must be >= 1")
    repeat = a.repeat or (1 if a.quick else 5)
    names = a.scenario or shipped()
    durations = {n: (min(Scenario.load(n).duration_s, QUICK_CAP_S) if a.quick else None) for n in names}

    def progress(i, name, on, off):
        if not a.json:
            print(f"  round {i + 1}/{repeat}, {name}: on {on['x_cpu']:.0f}x, off {off['x_cpu']:.0f}x",
                  file=sys.stderr, flush=True)

    runs, gauge = rounds(names, durations, repeat, progress)
    rows = []
    for name in names:
        on, off = best_of(runs[(name, True)]), best_of(runs[(name, False)])
        same = all(r[k] == runs[(name, True)][0][k] for r in runs[(name, True)] + runs[(name, False)]
                   for k in ("output_spikes", "turns", "sim_s"))
        rows.append({"scenario": name, "on": on, "off": off, "same_outcome": same})
    e4 = "e4_arena" if "e4_arena" in names else names[0]
    e4_dur = min(Scenario.load(e4).duration_s, QUICK_CAP_S) if a.quick else None
    prof_on = profiled_run(e4, True, e4_dur)
    prof_off = profiled_run(e4, False, e4_dur)
    if a.json:
        print(json.dumps({"machine": machine(), "repeat": repeat, "rows": rows, "gauge_ms": gauge,
                          "profile": {"scenario": e4, "on": prof_on, "off": prof_off}}, indent=2))
        return 0

    print(f"bench_emu: lockstep emulator, every scenario with fast-forward on and off "
          f"(trace on, as rtod demo; best CPU time of {repeat}, in rounds)")
    print(f"machine: {machine_line()}")
    print(f"  {gauge_line(gauge)}")
    print(f"  {'scenario':14s} {'sim s':>6s} | {'ff on x':>8s} {'ff off x':>8s} {'speedup':>7s} | "
          f"{'passes skipped':>15s} {'passes run':>11s} | {'quanta on':>9s} {'quanta off':>10s} | wall x on/off")
    for r in rows:
        on, off = r["on"], r["off"]
        print(f"  {r['scenario']:14s} {on['sim_s']:6.1f} | {on['x_cpu']:8.0f} {off['x_cpu']:8.0f} "
              f"{off['cpu_s'] / on['cpu_s']:7.1f} | {on['passes_skipped']:15d} {on['passes_run']:11d} | "
              f"{on['quanta_stepped']:9d} {off['quanta_stepped']:10d} | {on['x_wall']:.0f}/{off['x_wall']:.0f}"
              + ("" if r["same_outcome"] else "   OUTCOME DIFFERS (a bug: see test_trace_reference)"))
    print(f"  where the time goes, {e4} ({prof_on['sim_s']:g} s simulated), wall ms per simulated second:")
    print(f"    {'part':40s} {'ff on':>8s} {'ff off':>8s}")
    keys = list(dict.fromkeys(list(prof_off["ms_per_sim_s"]) + list(prof_on["ms_per_sim_s"])))
    for k in keys:
        print(f"    {k:40s} {prof_on['ms_per_sim_s'].get(k, 0):8.3f} {prof_off['ms_per_sim_s'].get(k, 0):8.3f}")
    print(f"    {'total (profiled run, wall)':40s} {1e3 * prof_on['wall_s'] / prof_on['sim_s']:8.3f} "
          f"{1e3 * prof_off['wall_s'] / prof_off['sim_s']:8.3f}")
    print(f"    {'  its CPU':40s} {1e3 * prof_on['cpu_s'] / prof_on['sim_s']:8.3f} "
          f"{1e3 * prof_off['cpu_s'] / prof_off['sim_s']:8.3f}")
    if e4 == "e4_arena":
        e4row = next(r for r in rows if r["scenario"] == e4)
        x = e4row["on"]["x_cpu"]
        verdict = "met" if x >= GOAL_X else "MISSED (docs/benchmarks.md: the figure and the next lever)"
        print(f"  goal: {e4} >= {GOAL_X:g}x real time with fast-forward: {x:.0f}x CPU ({e4row['on']['x_wall']:.0f}x "
              f"wall) -> {verdict}")
    slow = [f"{r['scenario']} {r['on']['x_cpu']:.0f}x" for r in rows if r["on"]["x_cpu"] < EVERY_X]
    print(f"  goal: every scenario run >= {EVERY_X:g}x with fast-forward -> "
          + ("met" if not slow else "MISSED: " + ", ".join(slow)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
