"""`rtod sweep view DIR --point ID [--seed S]`: one point of a finished sweep
run again, with recording on, and opened like `rtod view` (docs/view.md).
The point's settings come from DIR/results.parquet (its row: the swept
keys' values, its seed, its run length) applied to DIR/spec.toml's base, so
a reduced sweep (--duration, --sample) is re-run as it ran."""
from __future__ import annotations

import sys
from pathlib import Path


class PointError(Exception):
    pass


def point_scenario(folder: str | Path, point_id: str, seed: int | None = None):
    """The scenario of sweep point `point_id` in `folder` (with `seed`
    instead of the point's own when given); PointError when there is no such
    sweep or point."""
    from ..arrow import without_pandas

    without_pandas()
    import pyarrow.parquet as pq

    from rtod_emu.scenario import Scenario

    from ..sweep.spec import SpecError, load_spec, overrides_for

    d = Path(folder)
    if not (d / "results.parquet").is_file() or not (d / "spec.toml").is_file():
        raise PointError(f"{d}: not a sweep's folder (no results.parquet and spec.toml)")
    try:
        spec = load_spec(d / "spec.toml")
    except SpecError as e:
        raise PointError(f"{d / 'spec.toml'}: {e}") from None
    rows = [r for r in pq.read_table(d / "results.parquet").to_pylist() if r["point_id"] == point_id]
    if not rows:
        raise PointError(f"{d}: no point {point_id!r} in results.parquet")
    row = rows[0]
    values = {k: row[k] for k in spec.keys}
    over = overrides_for(spec.base, values)
    dur = row.get("sim_time_s") or spec.base.get("duration_s")
    scn = Scenario.from_dict(spec.base, spec.source).with_overrides(
        **over, seed=int(row["seed"] if seed is None else seed), duration_s=float(dur))
    return scn, values


def run(args) -> int:
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import ScenarioError

    from . import cli as view_cli
    from .record import ConsoleLog, from_rig, write_rrd

    if not args.dir or not args.point:
        print("rtod sweep: view needs the sweep's folder and --point ID: rtod sweep view DIR --point ID",
              file=sys.stderr)
        return 2
    try:
        scn, values = point_scenario(args.dir, args.point, args.seed)
        rrd = Path(args.rrd) if args.rrd else Path(args.dir) / "view" / f"{args.point}-seed{scn.seed}.rrd"
        rrd.parent.mkdir(parents=True, exist_ok=True)
        err = view_cli.check_rrd_target(str(rrd))
        if err:
            raise PointError(err)
        console = ConsoleLog()
        rig = LockstepRig(scn, trace=True, sample_path=True, console_sink=console.feed)
        console.clock = lambda: rig.t_ns
        summary = rig.run()
        write_rrd(from_rig(rig, summary, console=console), rrd)
    except (PointError, ScenarioError, OSError) as e:
        print(f"rtod sweep: view: {e}", file=sys.stderr)
        return 2
    print(f"rtod sweep: point {args.point} ({', '.join(f'{k}={v}' for k, v in values.items())}, seed {scn.seed}): "
          f"{summary['sim_time_s']:g} s, turns {summary['turns']}, collisions {summary['collisions']}, "
          f"output spikes {summary['output_spikes']}; wrote {rrd}", flush=True)
    if args.check:
        return 0
    ns = type("A", (), {"path": str(rrd), "web": args.web, "web_port": 0, "check": False})()
    return view_cli.run(ns)
