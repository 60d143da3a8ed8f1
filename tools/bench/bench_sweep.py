#!/usr/bin/env python3
"""`rtod sweep` throughput: simulated seconds per wall second for a serial
loop (no Dask) and a LocalCluster of 1 and 2 workers, in one run on the same
spec; the cost per run on a worker and the sweep machinery's overhead.
Prints figures; asserts nothing.

    python3 tools/bench/bench_sweep.py [--quick] [--duration S] [--points N] [--seeds K] [--json]
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import machine, machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402


def spec_text(duration: float, points: int, seeds: int) -> str:
    # E4 at `points` UDP loss values: the arena run, every model, the host
    speeds = ", ".join(f"{0.1 + 0.2 * i / max(1, points - 1):.3f}" for i in range(points))
    return (f'scenario = "e4_arena"\nduration_s = {duration}\nseeds = {list(range(1, seeds + 1))}\n'
            f'[grid]\n"robot.max_wheel_speed_mps" = [{speeds}]\n')


def serial(spec) -> dict:
    """The same runs one after the other in this process (what a for loop over
    LockstepRig would cost): the baseline the cluster is measured against."""
    from rtod_tools.sweep.point import run_point, task_for

    t0 = time.perf_counter()
    walls = []
    sim = 0.0
    for p in spec.points():
        row = run_point(task_for(spec, p))
        assert row["error"] is None, row["error"]
        walls.append(row["wall_time_s"])
        sim += row["sim_time_s"]
    wall = time.perf_counter() - t0
    return {"mode": "serial (no Dask)", "workers": 1, "runs": len(walls), "wall_s": wall, "sim_s": sim,
            "startup_s": 0.0, "mean_run_s": sum(walls) / len(walls)}


def cluster(spec, workers: int) -> dict:
    from rtod_tools.sweep.runner import _Cluster, run_sweep

    t0 = time.perf_counter()
    cl = _Cluster(workers, None, spec.retries)       # start-up alone, then closed
    startup = time.perf_counter() - t0
    cl.close()
    with tempfile.TemporaryDirectory(prefix="rtod-bench-sweep-") as d:
        res = run_sweep(spec, d, workers=workers, progress=False)
    assert res.failed == 0 and res.runs_run == res.runs_total
    return {"mode": "LocalCluster", "workers": workers, "runs": res.runs_run, "wall_s": res.wall_s,
            "sim_s": res.sim_s, "startup_s": startup, "mean_run_s": res.mean_run_wall_s}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short runs (10 s, 4 points x 2 seeds)")
    ap.add_argument("--duration", type=float, help="simulated seconds per run (default 30)")
    ap.add_argument("--points", type=int, help="grid points (default 8)")
    ap.add_argument("--seeds", type=int, help="seeds per point (default 2)")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    a = ap.parse_args(argv)
    duration = a.duration or (10.0 if a.quick else 30.0)
    points = a.points or (4 if a.quick else 8)
    seeds = a.seeds or 2

    from rtod_tools.sweep import load_spec

    with tempfile.TemporaryDirectory(prefix="rtod-bench-spec-") as d:
        p = _Path(d) / "bench.toml"
        p.write_text(spec_text(duration, points, seeds))
        spec = load_spec(p)
        print(f"machine: {machine_line()}")
        print(f"spec: e4_arena, {points} points x {seeds} seeds = {points * seeds} runs of {duration:g} s simulated")
        rows = [serial(spec), cluster(spec, 1), cluster(spec, 2)]
    base = rows[0]["wall_s"]
    print()
    print("| mode | workers | runs | wall s | sim s per wall s | vs serial | cluster start-up s | "
          "per run on a worker s | overhead per run s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        r["sim_s_per_wall_s"] = r["sim_s"] / r["wall_s"]
        # wall time not spent running points, per run (start-up, scheduling, results)
        r["overhead_per_run_s"] = (r["wall_s"] * r["workers"] - r["mean_run_s"] * r["runs"]) / r["runs"]
        print(f"| {r['mode']} | {r['workers']} | {r['runs']} | {r['wall_s']:.2f} | {r['sim_s_per_wall_s']:.0f} | "
              f"{base / r['wall_s']:.2f}x | {r['startup_s']:.2f} | {r['mean_run_s']:.3f} | "
              f"{r['overhead_per_run_s']:.3f} |")
    if a.json:
        _Path(a.json).write_text(json.dumps({"machine": machine(), "duration_s": duration, "points": points,
                                             "seeds": seeds, "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    _sys.exit(main())
