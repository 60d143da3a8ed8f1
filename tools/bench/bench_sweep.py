#!/usr/bin/env python3
"""`rtod sweep` scaling: the same spec on 1 and on 2 workers, in one run,
on this machine's executor (`rtod sweep`'s) and on a Dask LocalCluster,
beside the old way (a rig and its firmware modules built per run,
serially); per-run overhead and the speedup of 2 workers over 1, by wall
clock and CPU-time normalised. Prints figures; asserts nothing but that
every executor and worker count gave the same rows.

    python3 tools/bench/bench_sweep.py [--quick] [--spec e3|e4|both] [--executor local|dask|both] [--repeat N]
                                       [--duration S] [--points N] [--seeds K] [--json FILE]

Specs: e3 is the shipped `e3_distance` (19 distances x 2 seeds = 38 runs
of 3 s); e4 is `e4_arena` at `--points` wheel speeds x `--seeds` seeds
(default 8 x 2 = 16 runs of `--duration` s, 30; `--quick`: 10).

Figures, per spec, executor and worker count (start-up is the cluster's
and the workers' warmed templates, paid once per sweep; the rest is the
runs phase, first run sent to last row):
- wall s: the runs phase; sim s per wall s; start-up s.
- overhead per run, wall: (workers x runs-phase wall - sum of the runs'
  simulation wall) / runs: everything but simulating (fork, the rig's
  Python side, Dask, the journal), spread over the runs.
- overhead per run, CPU: what a run costs beyond simulating, in CPU
  seconds (its template's fork and the forked process's rig building,
  metrics and exit, minus the simulation's CPU), not moved much by other
  jobs on the machine. The Dask worker processes' CPU (their event loops,
  heartbeats, the tasks' pickles: mostly proportional to wall time, so
  inflated on a loaded machine) and this process's in the runs phase (the
  client, the scheduler, the journal; locally: handing out runs, the
  journal) are columns of their own; "all processes' non-simulation CPU"
  is every process's CPU in the runs phase but the simulations', per run.
- speedup 2 vs 1: wall (noise on a loaded machine) and CPU-normalised: a
  sweep's wall on free cores estimated from its CPU as max(busiest
  worker's CPU, all CPU / cores), 1 worker's over 2 workers'. On a loaded
  machine the same simulations take more CPU when two of them run at once
  (shared caches, SMT siblings): "with the contention taken out" divides
  the 2-worker estimate by that factor (the runs' simulation CPU, 2 workers
  over 1). At low load all three agree; the wall figure is the one to quote.
- this machine's ceiling, before and after, and before each pair: 2
  processes of independent pure-CPU work against 1, the most any 2-worker
  speedup can be here and now (2.00x on free cores; on a shared machine the
  kernel's autogroup gives this session a fair share of the cores, not one
  per process).
- executors (`--executor`, default both, interleaved): `local` is what
  `rtod sweep` runs without `--scheduler` (its own worker processes, no
  Dask: sweep/local.py), `dask` a Dask LocalCluster (`run_sweep(executor=
  "dask")`, main's way before round 4). The rows must be the same for every
  executor and worker count (asserted).
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import machine, machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402


def e4_spec_text(duration: float, points: int, seeds: int) -> str:
    # E4 at `points` wheel speeds: the arena run, every model, the host
    speeds = ", ".join(f"{0.1 + 0.2 * i / max(1, points - 1):.3f}" for i in range(points))
    return (f'scenario = "e4_arena"\nduration_s = {duration}\nseeds = {list(range(1, seeds + 1))}\n'
            f'[grid]\n"robot.max_wheel_speed_mps" = [{speeds}]\n')


def fresh_serial(spec, limit: int | None = None) -> dict:
    """The runs one after the other in this process, each on a rig built
    from scratch with its own firmware copies (a sweep's cost per run before
    the warmed templates): the overhead a run paid."""
    from rtod_tools.sweep.point import run_point, task_for

    pts = spec.points()[:limit] if limit else spec.points()
    run_point(task_for(spec, pts[0]))                      # imports and first calls, not counted
    over = []
    for p in pts:
        row = run_point(task_for(spec, p))
        assert row["error"] is None, row["error"]
        over.append(row["wall_time_s"] - row["run_s"])
    return {"runs": len(pts), "overhead_per_run_s": sum(over) / len(over)}


def _worker_cpu():
    # on a worker: its own CPU, and its templates' (with the runs they forked)
    from rtod_tools.sweep import warm

    with warm._templates_lock:
        ts = list(warm._templates.values())
    return {"worker": time.process_time(), "templates": sum(t.cpu_s() for t in ts),
            "templates_startup": sum(t.info.get("startup_cpu_s", 0.0) for t in ts)}


def _journal(d: str) -> list[dict]:
    from rtod_tools.sweep.runner import JOURNAL

    return [json.loads(ln) for ln in (_Path(d) / JOURNAL).read_text().splitlines() if ln.strip()]


def on_dask(spec, workers: int) -> tuple:
    """The sweep on a Dask LocalCluster (`run_sweep(executor="dask")`; the
    way of main before round 4): (result, journal rows, CPU per worker, of
    which the Dask worker process's own, the client's and scheduler's CPU)."""
    from rtod_tools.sweep.runner import _Cluster, run_sweep

    cl = _Cluster(workers, None, spec.retries)
    try:
        before = cl.client.run(_worker_cpu)
        with tempfile.TemporaryDirectory(prefix="rtod-bench-sweep-") as d:
            res = run_sweep(spec, d, scheduler=cl.address, progress=False)
            rows = _journal(d)
        after = cl.client.run(_worker_cpu)
    finally:
        cl.close()
    per_worker = [after[w]["worker"] - before[w]["worker"] + after[w]["templates"] - after[w]["templates_startup"]
                  for w in after]
    worker_proc = [after[w]["worker"] - before[w]["worker"] for w in after]     # Dask's own side
    # the runs phase's: the client's, and the scheduler's (it runs in this process)
    return res, rows, per_worker, worker_proc, res.runs_cpu_s


def on_local(spec, workers: int) -> tuple:
    """The sweep as `rtod sweep` runs it here (no Dask: local.py): the
    workers' CPU is their templates' and run processes' in the runs phase
    (the template's relaying of runs and rows included: no part of it is
    set apart), and this process's in the runs phase (handing out runs,
    the journal)."""
    from rtod_tools.sweep.runner import run_sweep

    with tempfile.TemporaryDirectory(prefix="rtod-bench-sweep-") as d:
        res = run_sweep(spec, d, workers=workers, progress=False, executor="local")
        rows = _journal(d)
    return res, rows, list(res.worker_cpu_s), [0.0] * len(res.worker_cpu_s), res.runs_cpu_s


def cluster(spec, workers: int, executor: str = "local") -> dict:
    res, rows, per_worker, worker_proc, client_cpu = (on_local if executor == "local" else on_dask)(spec, workers)
    assert res.failed == 0 and res.runs_run == res.runs_total, res
    sim_wall = sum(r["run_s"] for r in rows)
    sim_cpu = sum(r["run_cpu_s"] for r in rows)
    n = len(rows)
    cores = os.cpu_count() or 1
    return {"executor": executor, "workers": workers, "runs": n, "batch": res.batch, "startup_s": res.startup_s,
            "runs_per_child": res.runs_per_child,
            "wall_s": res.runs_wall_s, "sim_s": res.sim_s, "sim_s_per_wall_s": res.sim_s / res.runs_wall_s,
            "overhead_per_run_s": (workers * res.runs_wall_s - sim_wall) / n,
            "cpu_overhead_per_run_s": (sum(per_worker) - sum(worker_proc) - sim_cpu) / n,
            # everything that is not simulation, every process of the sweep, per run
            "cpu_overhead_all_per_run_s": (sum(per_worker) + client_cpu - sim_cpu) / n,
            "fork_per_run_s": sum(r.get("fork_s", 0.0) for r in rows) / n,
            "cpu_per_worker_s": per_worker, "client_cpu_s": client_cpu, "sim_cpu_s": sim_cpu,
            "worker_process_cpu_s": worker_proc,
            "run_process_cpu_s": sum(r.get("proc_cpu_s", 0.0) for r in rows),
            "cpu_wall_estimate_s": max(max(per_worker), (sum(per_worker) + client_cpu) / cores),
            "timeline": timeline(rows, res.runs_wall_s) if executor == "local" else None,
            "rows": sorted((r["point_id"], r["output_spikes"], r["turns"], r["collisions"],
                            r["first_detection_cm"]) for r in rows)}


def timeline(rows: list[dict], runs_wall_s: float) -> dict:
    """Where a local sweep's runs phase went, from its rows' clocks (the run
    processes' and this process's perf_counter: one monotonic clock):
    - cost_s: each run's CPU in its run process (set-up, simulation,
      metrics; a run process's first run with its fork's faults), by
      point_id; `order`: the point_ids as they were handed out;
    - start_s: the runs phase's start to the first run's start in a run
      process; gap_s: a worker's mean time between one run's row leaving
      its run process and the next run starting there (the template's
      relay, a fork);
    - tail_s: the time the first worker to finish sat idle before the
      sweep's last row; last_run_s: that last run's length (wall);
    - forks: run processes forked in the runs phase (beyond each worker's
      first, forked and warmed in the start-up); faults per run (minor:
      copy-on-write and new pages), a run process's first run apart."""
    t0 = min(r["t_sent"][0] for r in rows)
    end = t0 + runs_wall_s
    by_worker: dict = {}
    for r in sorted(rows, key=lambda r: r["t_run"][0]):
        by_worker.setdefault(r["template_pid"], []).append(r)
    gaps = [b["t_run"][0] - a["t_run"][1] for rs in by_worker.values() for a, b in zip(rs, rs[1:])]
    last_back = [max(r["t_sent"][1] for r in rs) for rs in by_worker.values()]
    last = max(rows, key=lambda r: r["t_sent"][1])
    pids = {r["run_pid"] for r in rows}
    first_runs = [r for r in rows if r["fork_s"] > 0]
    later = [r for r in rows if r["fork_s"] == 0]
    return {"order": [r["point_id"] for r in sorted(rows, key=lambda r: r["t_sent"][0])],
            "cost_s": {r["point_id"]: r["proc_cpu_s"] for r in rows},
            "start_s": min(r["t_run"][0] for r in rows) - t0,
            "gap_s": sum(gaps) / len(gaps) if gaps else 0.0,
            "tail_s": end - min(last_back) if len(last_back) > 1 else 0.0,
            "last_run_s": last["t_run"][1] - last["t_run"][0],
            "runs_per_worker": sorted(len(rs) for rs in by_worker.values()),
            # a run's wall beyond its CPU, per worker: the run process ready but
            # not on a core (other processes on it: this sweep's or not)
            "waited_s": sorted(sum(max(0.0, r["t_run"][1] - r["t_run"][0] - r["proc_cpu_s"]) for r in rs)
                               for rs in by_worker.values()),
            "forks": len(pids) - len(by_worker),
            "faults_first": sum(r["minflt"] for r in first_runs) / len(first_runs) if first_runs else None,
            "faults_later": sum(r["minflt"] for r in later) / len(later) if later else None}


def schedule_model(one: dict, two: dict) -> dict:
    """The 2-worker runs phase modelled from measured per-run CPU (a check
    that does not depend on the load): with the 1-worker run's costs (the
    least contended), the ideal 2-worker schedule (max(all / 2, the
    longest run)) and this executor's dispatch of them in its order
    (local.model_makespan), against their sum (1 worker); and with the
    2-worker run's own costs, what its schedule alone explains of its wall
    time (the rest: the machine's cores not being there)."""
    from rtod_tools.sweep.local import model_makespan

    t1, t2 = one["timeline"], two["timeline"]
    # a run's cost: its CPU and the gap before the worker's next run (so the
    # ideal is exactly 2x and the rest is the schedule's)
    c1 = [t1["cost_s"][pid] + t1["gap_s"] for pid in t2["order"]]
    c2 = [t2["cost_s"][pid] + t2["gap_s"] for pid in t2["order"]]
    one_s = model_makespan(c1, 1)[0]
    ideal = max(sum(c1) / 2, max(c1))
    mine = model_makespan(c1, 2)[0]
    own = model_makespan(c2, 2)[0]
    return {"one_s": one_s, "ideal_s": ideal, "dispatch_s": mine, "own_costs_s": own,
            "cost_ratio": sum(c2) / sum(c1), "longest_s": max(c1), "sum_s": sum(c1),
            "ideal_x": one_s / ideal, "dispatch_x": one_s / mine}


def _spin(n: int) -> None:
    s = 0
    for i in range(n):
        s += i


def parallel_ceiling(n: int = 6_000_000) -> float:
    """How much faster 2 processes of independent pure-CPU work ran than 1
    (twice the work in the same wall time: 2.0x), here and now: the ceiling of
    any 2-worker speedup in this run. On a shared machine it is far below 2x
    when other sessions keep the cores busy (the kernel's autogroup gives
    this session its fair share, not a core per process)."""
    def run(k: int) -> float:
        t0 = time.perf_counter()
        pids = []
        for _ in range(k):
            pid = os.fork()
            if pid == 0:
                _spin(n)
                os._exit(0)
            pids.append(pid)
        for pid in pids:
            os.waitpid(pid, 0)
        return time.perf_counter() - t0

    one, two = min(run(1) for _ in range(2)), min(run(2) for _ in range(2))
    return 2.0 * one / two


def pair(spec, executor: str) -> dict:
    """1 worker, then 2, one right after the other: their speedup, and the
    machine's ceiling measured just before (on a shared machine it moves
    within minutes: a speedup is read against the ceiling of its minute)."""
    ceiling = parallel_ceiling(3_000_000)
    one, two = cluster(spec, 1, executor), cluster(spec, 2, executor)
    assert one["rows"] == two["rows"], f"{executor}: 1 and 2 workers gave different rows"
    # the same simulations cost more CPU when both cores are busy on a loaded
    # machine (caches, SMT): their CPU ratio is that contention, taken out
    contention = two["sim_cpu_s"] / one["sim_cpu_s"]
    return {"executor": executor, "rows": [one, two], "ceiling": ceiling,
            "model": schedule_model(one, two) if executor == "local" else None,
            "speedup_wall": one["wall_s"] / two["wall_s"],
            "speedup_cpu": one["cpu_wall_estimate_s"] / two["cpu_wall_estimate_s"],
            "contention": contention,
            "speedup_cpu_decontended": one["cpu_wall_estimate_s"] / (two["cpu_wall_estimate_s"] / contention)}


def bench(name: str, spec, executors=("local",), repeat: int = 1) -> dict:
    fresh = fresh_serial(spec, limit=8)
    pairs = []
    for _ in range(repeat):                  # executors interleaved: the same minutes of load for each
        for ex in executors:
            pairs.append(pair(spec, ex))
    rows = {ex: [p["rows"][0]["rows"] for p in pairs if p["executor"] == ex] for ex in executors}
    first = next(iter(rows.values()))[0]
    assert all(r == first for rs in rows.values() for r in rs), "the executors gave different rows"
    for p in pairs:
        for r in p["rows"]:
            del r["rows"]
    return {"spec": name, "runs": pairs[0]["rows"][0]["runs"], "duration_s": spec.base.get("duration_s"),
            "fresh_rig_overhead_per_run_s": fresh["overhead_per_run_s"], "pairs": pairs}


def model_line(pr: dict) -> str:
    """One pair's schedule model and timeline, as printed."""
    m, (one, two) = pr["model"], pr["rows"]
    t1, t2 = one["timeline"], two["timeline"]
    ms = lambda x: f"{1e3 * x:.0f}"  # noqa: E731
    return (f"per-run CPU + gap (1 worker) sum {ms(m['sum_s'])} ms, longest {ms(m['longest_s'])}: 2 workers ideally "
            f"{ms(m['ideal_s'])} ms ({m['ideal_x']:.2f}x), by this dispatch {ms(m['dispatch_s'])} ms "
            f"({m['dispatch_x']:.2f}x); the 2-worker runs took {m['cost_ratio']:.2f}x that CPU, their own schedule "
            f"{ms(m['own_costs_s'])} ms against {ms(two['wall_s'])} ms measured; 2 workers: runs per worker "
            f"{'/'.join(map(str, t2['runs_per_worker']))}, tail {ms(t2['tail_s'])} ms (the last run "
            f"{ms(t2['last_run_s'])} ms), first run started after {1e3 * t2['start_s']:.1f} ms, "
            f"{1e3 * t2['gap_s']:.2f} ms between a worker's runs (1 worker: {1e3 * t1['gap_s']:.2f}); runs off "
            f"a core while running {' + '.join(ms(x) for x in t2['waited_s'])} ms (1 worker: "
            f"{ms(t1['waited_s'][0])}); "
            f"forks in the runs phase {t1['forks']} / {t2['forks']}; minor faults per run "
            f"{_n(t2['faults_later'])} (a run process's first: {_n(t2['faults_first'])})")


def _n(x) -> str:
    return "-" if x is None else f"{x:.0f}"


def _median(xs: list[float]) -> float:
    xs = sorted(xs)
    return xs[len(xs) // 2] if len(xs) % 2 else (xs[len(xs) // 2 - 1] + xs[len(xs) // 2]) / 2


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="e4 runs of 10 s")
    ap.add_argument("--spec", choices=("e3", "e4", "both"), default="both")
    ap.add_argument("--duration", type=float, help="e4: simulated seconds per run (default 30)")
    ap.add_argument("--points", type=int, default=8, help="e4: wheel speeds (default 8)")
    ap.add_argument("--seeds", type=int, default=2, help="e4: seeds per point (default 2)")
    ap.add_argument("--executor", choices=("local", "dask", "both"), default="both",
                    help="local: rtod sweep's own (no Dask); dask: a Dask LocalCluster; both (default), side by side")
    ap.add_argument("--repeat", type=int, default=1, help="1-vs-2-worker pairs per executor and spec (default 1)")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    a = ap.parse_args(argv)
    duration = a.duration or (10.0 if a.quick else 30.0)

    from rtod_tools.sweep import load_spec, resolve_spec
    import distributed  # noqa: F401  (imported before any figure: not a sweep's cost)
    import pyarrow.parquet  # noqa: F401

    executors = ("local", "dask") if a.executor == "both" else (a.executor,)
    if a.repeat < 1:
        ap.error("--repeat must be >= 1")
    print(f"machine: {machine_line()}; load average {os.getloadavg()[0]:.1f} at the start")
    ceiling = [parallel_ceiling()]
    out = []
    with tempfile.TemporaryDirectory(prefix="rtod-bench-spec-") as d:
        if a.spec in ("e3", "both"):
            out.append(bench("e3_distance", load_spec(resolve_spec("e3_distance")), executors, a.repeat))
        if a.spec in ("e4", "both"):
            p = _Path(d) / "e4.toml"
            p.write_text(e4_spec_text(duration, a.points, a.seeds))
            out.append(bench(f"e4_arena {a.points}x{a.seeds} of {duration:g} s", load_spec(p), executors, a.repeat))
    ceiling.append(parallel_ceiling())
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    print()
    print("| spec | executor | workers | runs (per task) | start-up s | runs wall s | sim s per wall s | "
          "overhead per run, wall ms | overhead per run, CPU ms | all processes' non-simulation CPU per run ms | "
          "simulation CPU per run ms | CPU per worker s | of which Dask s | client (+ scheduler) CPU s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for b in out:
        for pr in b["pairs"]:
            for r in pr["rows"]:
                print(f"| {b['spec']} | {r['executor']} | {r['workers']} | {r['runs']} ({r['batch']}) | "
                      f"{r['startup_s']:.2f} | {r['wall_s']:.2f} | {r['sim_s_per_wall_s']:.0f} | "
                      f"{1e3 * r['overhead_per_run_s']:.1f} | {1e3 * r['cpu_overhead_per_run_s']:.1f} | "
                      f"{1e3 * r['cpu_overhead_all_per_run_s']:.1f} | {1e3 * r['sim_cpu_s'] / r['runs']:.1f} | "
                      f"{' + '.join(f'{c:.2f}' for c in r['cpu_per_worker_s'])} | "
                      f"{' + '.join(f'{c:.2f}' for c in r['worker_process_cpu_s'])} | {r['client_cpu_s']:.2f} |")
    print()
    for b in out:
        for ex in executors:
            ps = [pr for pr in b["pairs"] if pr["executor"] == ex]
            walls = ", ".join(f"{pr['speedup_wall']:.2f}x (ceiling {pr['ceiling']:.2f}x)" for pr in ps)
            many = f" (median of {len(ps)}: {_median([pr['speedup_wall'] for pr in ps]):.2f}x)" if len(ps) > 1 else ""
            pr = ps[-1]
            print(f"{b['spec']}, {ex}: speedup 2 vs 1 worker {walls} wall{many}; last pair {pr['speedup_cpu']:.2f}x "
                  f"CPU-normalised, {pr['speedup_cpu_decontended']:.2f}x with the contention taken out (the same "
                  f"simulations took {pr['contention']:.2f}x the CPU on 2 workers)")
            if ex == "local":
                for k, pr in enumerate(ps):
                    print(f"  pair {k + 1}: " + model_line(pr))
        print(f"{b['spec']}: a rig built per run (before the templates) cost "
              f"{1e3 * b['fresh_rig_overhead_per_run_s']:.0f} ms of overhead per run; the rows were the same on "
              f"every executor and worker count")
    print(f"this machine's ceiling: 2 processes of independent CPU work ran {ceiling[0]:.2f}x (before) and "
          f"{ceiling[1]:.2f}x (after) the speed of 1 (2.00x on free cores; any 2-worker speedup above is "
          f"bounded by it)")
    if a.json:
        _Path(a.json).write_text(json.dumps({"machine": machine(), "benches": out, "parallel_ceiling": ceiling},
                                            indent=2) + "\n")
    return 0


if __name__ == "__main__":
    _sys.exit(main())
