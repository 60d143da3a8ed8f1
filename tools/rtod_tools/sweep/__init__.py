"""`rtod sweep`: one lockstep rig per point of a grid (scenario keys x
seeds) on this machine's worker processes or a Dask cluster, results in
Parquet, plots from `rtod sweep plot` (docs/sweeps.md).

    rtod sweep SPEC.toml --out DIR [--workers N | --scheduler ADDRESS] [--json] [--retry-failed]
    rtod sweep plot DIR [--metric M --x KEY [--y KEY] --agg mean|median|min|max|rate] [--json]

Shipped specs: emu/rtod_emu/sweeps/*.toml (`rtod sweep e4_loss_speed ...`).
Library use: `load_spec(path)`, `run_sweep(spec, out, workers=2)`,
`plot_sweep(out)`.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .spec import SpecError, SweepSpec, load_spec  # noqa: F401



def spec_dir() -> Path:
    """The shipped specs: emu/rtod_emu/sweeps/ (beside the shipped scenarios)."""
    import rtod_emu

    return Path(rtod_emu.__file__).resolve().parent / "sweeps"


def shipped_specs() -> list[str]:
    return sorted(p.stem for p in spec_dir().glob("*.toml"))


def resolve_spec(name_or_path: str) -> Path:
    """A spec's path, or the name of a shipped spec (e4_loss_speed)."""
    p = Path(name_or_path)
    if p.is_file() or p.suffix:
        return p
    q = spec_dir() / f"{name_or_path}.toml"
    return q if q.is_file() else p


def register(sub) -> None:
    p = sub.add_parser(
        "sweep", help="run a scenario over a grid of settings and seeds, here or on Dask; plot the results",
        description="rtod sweep SPEC.toml --out DIR: one lockstep run per point (grid x seeds) on this "
                    "machine's worker processes (or a Dask cluster: --scheduler ADDRESS); DIR/results.parquet, resumable. "
                    "rtod sweep plot DIR: heatmaps/curves of a metric into DIR. Specs: docs/sweeps.md; "
                    f"shipped: {', '.join(shipped_specs()) or 'none'}.",
        usage="rtod sweep SPEC --out DIR [--workers N | --scheduler ADDRESS] [--json] [--retry-failed]\n"
              "       rtod sweep plot DIR [--metric M] [--x KEY] [--y KEY] [--agg AGG] [--json]\n"
              "       rtod sweep view DIR --point ID [--seed S] [--rrd FILE] [--web] [--check]")
    p.add_argument("spec", metavar="SPEC|plot|view", help="sweep spec (TOML path or shipped name), `plot` or `view`")
    p.add_argument("dir", nargs="?", help=argparse.SUPPRESS)
    p.add_argument("--out", help="results folder (results.parquet, journal.jsonl, summary.json)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, help="worker processes on this machine (default: the machine's cores)")
    g.add_argument("--scheduler", help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--duration", type=float, metavar="S",
                   help="run each point for S seconds instead of the spec's duration (a quick check)")
    p.add_argument("--sample", type=int, metavar="N",
                   help="run only N of the spec's runs, spread evenly over the grid and seeds (a quick check)")
    p.add_argument("--retry-failed", action="store_true", help="re-run the points whose row has an error")
    p.add_argument("--max-runs", type=int, metavar="N",
                   help="refuse a sweep of more than N runs, before any work [100000]")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (no progress bar)")
    p.add_argument("--metric", help="plot: the metric (a result column)")
    p.add_argument("--x", help="plot: swept key on the x axis")
    p.add_argument("--y", help="plot: second swept key (a heatmap)")
    p.add_argument("--agg", help="plot: mean, median, min, max or rate (fraction of runs > 0)")
    # rtod sweep view DIR --point ID: one point again with recording on (tools/rtod_tools/view/sweep_point.py)
    p.add_argument("--point", help="view: the point_id (a row of DIR/results.parquet)")
    p.add_argument("--seed", type=int, help="view: run the point with this seed instead of its own")
    p.add_argument("--rrd", help="view: where the recording goes [DIR/view/POINT-seedS.rrd]")
    p.add_argument("--web", action="store_true", help="view: serve the web viewer on 127.0.0.1 (print its URL)")
    p.add_argument("--check", action="store_true", help="view: write the recording, do not open it")
    p.set_defaults(func=run)


def _note_interrupts() -> list:
    """SIGINT / SIGTERM raise KeyboardInterrupt as usual and are noted in
    the list returned (main thread only)."""
    import signal
    import threading

    got: list = []
    if threading.current_thread() is not threading.main_thread():
        return got

    def on(signum, _frame):
        got.append(signum)
        raise KeyboardInterrupt
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, on)
    return got


def _err(msg: str) -> int:
    print(f"rtod sweep: {msg}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    if args.spec == "plot":
        return _plot(args)
    if args.spec == "view":
        from ..view.sweep_point import run as view_point

        return view_point(args)
    if args.point or args.seed is not None or args.rrd or args.web or args.check:
        return _err("--point/--seed/--rrd/--web/--check belong to rtod sweep view DIR")
    from .runner import SweepError, run_sweep

    if args.dir is not None:
        return _err(f"unexpected argument {args.dir!r} (the folder goes after --out)")
    if not args.out:
        return _err("--out DIR is required")
    for flag in ("metric", "x", "y", "agg"):
        if getattr(args, flag):
            return _err(f"--{flag} belongs to rtod sweep plot DIR")
    if args.workers is not None and args.workers < 1:
        return _err("--workers must be >= 1")
    if args.max_runs is not None and args.max_runs < 1:
        return _err("--max-runs must be >= 1")
    interrupted = _note_interrupts()
    try:
        spec = load_spec(resolve_spec(args.spec))
        if args.duration is not None or args.sample is not None:
            spec = spec.reduced(duration_s=args.duration, sample=args.sample)
        res = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler, progress=not args.json,
                        retry_failed=args.retry_failed, max_runs=args.max_runs)
    except (SpecError, SweepError) as e:
        return _err(str(e))
    except BaseException:
        # an interrupt can surface as another exception from Dask's start-up
        # (AssertionError: Status.init): it is still an interrupt
        if not interrupted:
            raise
        print(f"rtod sweep: interrupted; finished points are in {args.out} (rerun to resume)", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(res.to_dict(), indent=2))
    else:
        print(f"sweep {spec.path.stem}: {res.points} points x {res.seeds} seeds = {res.runs_total} runs "
              f"({res.runs_run} run now, {res.runs_skipped} already done), {res.failed} with an error, "
              f"{res.retried} retried after a worker died")
        if res.runs_run:
            where = f"at {res.scheduler}" if res.scheduler else "on this machine"
            print(f"  {res.workers} workers {where}; wall {res.wall_s:.1f} s, "
                  f"{res.sim_s:.0f} s simulated ({res.sim_s_per_wall_s} sim s per wall s), "
                  f"{res.mean_run_wall_s} s per run on a worker")
        print(f"  wrote {res.results}")
    # failed runs are rows, not a failed sweep; but nothing working at all is
    return 1 if res.failed_this_run and res.failed_this_run == res.runs_run else 0


def _plot(args: argparse.Namespace) -> int:
    from .plot import plot_sweep
    from .runner import SweepError

    if not args.dir:
        return _err("plot needs the sweep's folder: rtod sweep plot DIR")
    if args.out or args.workers or args.scheduler or args.retry_failed or args.duration or args.sample:
        return _err("plot takes the folder only (and --metric/--x/--y/--agg)")
    try:
        made = plot_sweep(args.dir, metric=args.metric, x=args.x, y=args.y, agg=args.agg)
    except SweepError as e:
        return _err(str(e))
    if args.json:
        print(json.dumps({"plots": made, "summary": str(Path(args.dir) / "summary.md")}, indent=2))
    else:
        print("wrote " + ", ".join(made))
    return 0
