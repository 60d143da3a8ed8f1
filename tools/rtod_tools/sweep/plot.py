"""`rtod sweep plot DIR`: heatmaps and curves of a sweep's results.

A metric over one swept key is a curve (the aggregate over seeds and every
other key, with the min..max band of the runs); over two, a heatmap with
each cell's value written in it. Aggregates: mean, median, min, max, and
rate = the fraction of runs with a value > 0 (collisions -> collision
rate). Runs with an error are left out; a cell without a value is grey,
marked "err" (every run failed) or "none" (no run had a value, e.g. no
detection at all). PNGs go into DIR and are listed in DIR/summary.json and
DIR/summary.md.
"""
from __future__ import annotations

import json
import math
import re
import statistics
from pathlib import Path

from .runner import RESULTS, SUMMARY, SweepError, read_summary
from .spec import AGGS, SpecError, check_plot


def load_results(out: Path) -> tuple[list[dict], dict]:
    from ..arrow import without_pandas

    without_pandas()
    import pyarrow.parquet as pq

    p = out / RESULTS
    if not p.is_file():
        raise SweepError(f"no {RESULTS} in {out}: run the sweep first (rtod sweep SPEC --out {out})")
    try:
        t = pq.read_table(p)
    except Exception as e:  # noqa: BLE001 - pyarrow raises several kinds on a damaged file
        raise SweepError(f"{p}: cannot read it: {e}") from None
    meta = json.loads((t.schema.metadata or {}).get(b"rtod_sweep", b"{}"))
    return t.to_pylist(), meta


def _agg(vals: list, how: str):
    vals = [v for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)]
    if not vals:
        return None
    if how == "rate":
        return sum(1 for v in vals if v > 0) / len(vals)
    return {"mean": statistics.fmean, "median": statistics.median, "min": min, "max": max}[how](vals)


def _order(vals):
    try:
        return sorted(set(vals))
    except TypeError:
        return list(dict.fromkeys(vals))


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _label(meta: dict, key: str) -> str:
    return meta.get("labels", {}).get(key, key)


def _metric_label(metric: str, agg: str) -> str:
    if agg == "rate":
        return f"{metric.rstrip('s') if metric == 'collisions' else metric} rate (runs with > 0)"
    return f"{metric} ({agg} over runs)"


def plot_one(rows: list[dict], meta: dict, out: Path, metric: str, x: str, y: str | None = None,
             agg: str = "mean", title: str | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ok = [r for r in rows if not r.get("error")]
    name = f"plot_{metric}_{agg}_{x}" + (f"_{y}" if y else "")
    path = out / (re.sub(r"[^A-Za-z0-9_.-]+", "_", name) + ".png")
    scen = meta.get("scenario", "")
    ttl = title or f"{scen}: {_metric_label(metric, agg)}"
    n_seeds = len({r["seed"] for r in rows})
    if y is None:
        xs = _order(r[x] for r in rows)
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs)
        pos = xs if numeric else list(range(len(xs)))
        groups = [[r.get(metric) for r in ok if r[x] == v] for v in xs]
        ys = [_agg(g, agg) for g in groups]
        lo = [_agg(g, "min") for g in groups]
        hi = [_agg(g, "max") for g in groups]
        px = [p for p, v in zip(pos, ys) if v is not None]
        ax.plot(px, [v for v in ys if v is not None], "o-", color="C0", label=agg)
        if agg != "rate":
            band = [(p, a, b) for p, a, b in zip(pos, lo, hi) if a is not None]
            if band:
                ax.fill_between([b[0] for b in band], [b[1] for b in band], [b[2] for b in band], color="C0",
                                alpha=0.2, label="min..max of runs")
        for p, v in zip(pos, ys):
            if v is None:
                ax.axvline(p, color="0.7", ls=":", lw=1)
        if not numeric:
            ax.set_xticks(pos, [_fmt(v) for v in xs])
        ax.set_xlabel(_label(meta, x))
        ax.set_ylabel(_metric_label(metric, agg))
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3)
    else:
        xs, ys_ = _order(r[x] for r in rows), _order(r[y] for r in rows)
        grid = np.full((len(ys_), len(xs)), np.nan)
        empty = {}                      # why a cell has no value: every run failed, or none had one
        for j, vy in enumerate(ys_):
            for i, vx in enumerate(xs):
                v = _agg([r.get(metric) for r in ok if r[x] == vx and r[y] == vy], agg)
                if v is not None:
                    grid[j, i] = v
                else:
                    cell = [r for r in rows if r[x] == vx and r[y] == vy]
                    empty[j, i] = "err" if cell and all(r.get("error") for r in cell) else "none"
        fig, ax = plt.subplots(figsize=(1.2 * len(xs) + 3.2, 0.75 * len(ys_) + 2.4))
        cmap = plt.get_cmap("viridis").with_extremes(bad="0.8")
        im = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap=cmap,
                       vmin=0 if agg == "rate" else None, vmax=1 if agg == "rate" else None)
        ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs])
        ax.set_yticks(range(len(ys_)), [_fmt(v) for v in ys_])
        ax.set_xlabel(_label(meta, x))
        ax.set_ylabel(_label(meta, y))
        finite = grid[np.isfinite(grid)]
        mid = (finite.min() + finite.max()) / 2 if finite.size else 0
        for j in range(len(ys_)):
            for i in range(len(xs)):
                v = grid[j, i]
                txt = empty.get((j, i), "") if math.isnan(v) else (f"{v:.2f}" if agg == "rate" or abs(v) < 10
                                                                    else f"{v:.0f}")
                ax.text(i, j, txt, ha="center", va="center", fontsize=8,
                        color="black" if math.isnan(v) or v > mid else "white")
        fig.colorbar(im, ax=ax, label=_metric_label(metric, agg))
    ax.set_title(f"{ttl}\n{len(rows)} runs, {n_seeds} seed{'s' if n_seeds != 1 else ''} per point", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def default_plots(meta: dict) -> list[dict]:
    grid = meta.get("grid") or meta.get("keys", [])
    if not grid:
        return []
    x = grid[0]
    y = grid[1] if len(grid) > 1 else None
    out = []
    for metric, agg in (("collisions", "rate"), ("first_detection_cm", "mean"), ("output_spikes", "mean"),
                        ("turns", "mean")):
        out.append({"metric": metric, "agg": agg, "x": x, **({"y": y} if y else {})})
    return out


def plot_sweep(out: str | Path, metric: str | None = None, x: str | None = None, y: str | None = None,
               agg: str | None = None) -> list[str]:
    """Draw the requested plot, or the spec's [[plot]] entries, or a default
    set; returns the PNG paths (also recorded in summary.json / summary.md)."""
    out = Path(out)
    rows, meta = load_results(out)
    if not rows:
        raise SweepError(f"{out / RESULTS} has no rows")
    keys = meta.get("keys") or [k for k in rows[0] if k not in ("point_id", "seed", "error", "retries")]
    metrics = meta.get("metrics") or [k for k in rows[0]]
    if metric or x or y or agg:
        grid = meta.get("grid") or keys
        req = {"metric": metric or "collisions", "agg": agg or "mean", "x": x or grid[0]}
        if y:
            req["y"] = y
        elif not x and len(grid) > 1:
            req["y"] = grid[1]
        plots = [req]
    else:
        plots = meta.get("plots") or default_plots(meta)
    made = []
    for pl in plots:
        try:
            check_plot(pl, keys, metrics, where="plot")
        except SpecError as e:
            raise SweepError(str(e)) from None
        if pl.get("agg", "mean") not in AGGS:
            raise SweepError(f"agg must be one of {', '.join(AGGS)}")
        made.append(str(plot_one(rows, meta, out, pl["metric"], pl["x"], pl.get("y"), pl.get("agg", "mean"),
                                 pl.get("title"))))
    _record(out, made, rows, meta)
    return made


def _record(out: Path, made: list[str], rows: list[dict], meta: dict) -> None:
    s = read_summary(out)
    plots = list(dict.fromkeys([*s.get("plots", []), *[Path(m).name for m in made]]))
    s["plots"] = plots
    (out / SUMMARY).write_text(json.dumps(s, indent=2) + "\n")
    failed = [r for r in rows if r.get("error")]
    lines = [f"# Sweep: {meta.get('scenario', '')}", ""]
    if meta.get("description"):
        lines += [meta["description"], ""]
    lines += [f"- results: `{RESULTS}` ({len(rows)} runs, {len(failed)} with an error)",
              f"- swept: {', '.join(f'`{k}`' for k in meta.get('keys', []))}, seeds "
              f"{sorted({r['seed'] for r in rows})}"]
    for k in ("points", "seeds", "runs_run", "runs_skipped", "wall_s", "sim_s_per_wall_s", "workers"):
        if k in s:
            lines.append(f"- {k}: {s[k]}")
    lines.append("")
    for name in plots:
        lines += [f"![{name}]({name})", ""]
    if failed:
        lines += ["## Failed points", ""]
        for r in failed[:50]:
            vals = ", ".join(f"{k}={r.get(k)!r}" for k in meta.get("keys", []))
            lines.append(f"- {vals}, seed {r['seed']}: {r['error']}")
    (out / "summary.md").write_text("\n".join(lines) + "\n")
