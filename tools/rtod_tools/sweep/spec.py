"""Sweep specs: a TOML file naming a scenario, seeds, a grid of dotted
scenario keys (and optional random samples), and the metrics to collect.

    scenario = "e4_arena"              # shipped name, or a path relative to this file
    duration_s = 60.0                  # optional (default: the scenario's)
    seeds = [1, 2]
    metrics = ["pings", "udp_lost"]    # optional, beyond the standard columns
    retries = 3                        # optional: worker deaths a point survives

    [grid]                             # every combination is a point
    "links.udp.loss" = [0.0, 0.1, 0.3]
    "robot.max_wheel_speed_mps" = [0.1, 0.15, 0.2]

    [random]                           # optional: `count` samples, crossed with the grid
    count = 8
    seed = 0
    "sensor.noise_std_us" = { uniform = [0.0, 40.0] }

    [overrides]                        # optional: the same for every point
    "links.udp.latency_ms" = 5.0

    [labels]                           # optional: axis labels for `rtod sweep plot`
    "robot.max_wheel_speed_mps" = "wheel speed [m/s]"

    [[plot]]                           # optional: what `rtod sweep plot DIR` draws
    metric = "collisions"
    agg = "rate"
    x = "links.udp.loss"
    y = "robot.max_wheel_speed_mps"

A dotted key walks the scenario's tables and lists: `links.udp.loss`,
`arena.boxes.0.cx`, `sensor.profile.1.1` (the distance of the profile's
second step). Structural mistakes (an unknown key, a value of the wrong
type, an empty grid, bad seeds) are a `SpecError` naming the key, before
anything runs; a value a scenario rejects (a loss of 1.5) fails its own
points only, each a result row with its error.
"""
from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import random
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .metrics import STANDARD, check_metric

SPEC_KEYS = ("scenario", "description", "duration_s", "seeds", "metrics", "retries", "grid", "random",
             "overrides", "labels", "plot")
DISTRIBUTIONS = ("uniform", "loguniform", "int", "choice")
PLOT_KEYS = ("metric", "agg", "x", "y", "title")
AGGS = ("mean", "median", "min", "max", "rate")


class SpecError(ValueError):
    pass


# runs a sweep may have unless --max-runs says otherwise (a day of 1 s runs
# on 2 workers is ~170 000)
DEFAULT_MAX_RUNS = 100_000


@dataclass
class Point:
    """One run: the values of the grid/random keys, a seed, and its id."""
    values: dict[str, Any]
    seed: int
    point_id: str
    overrides: dict = field(repr=False, default_factory=dict)


@dataclass
class SweepSpec:
    path: Path
    scenario: str
    base: dict                      # scenario data with duration and [overrides] applied
    source: str                     # the scenario's file (relative paths in it resolve there)
    seeds: list[int]
    grid: dict[str, list]
    random: dict[str, dict]
    random_count: int
    random_seed: int
    metrics: list[str]
    retries: int = 3
    description: str = ""
    labels: dict[str, str] = field(default_factory=dict)
    plots: list[dict] = field(default_factory=list)
    text: str = ""
    sample: int | None = None       # run only this many runs, spread evenly over the grid (`reduced`)

    @property
    def keys(self) -> list[str]:
        """Every swept key (grid first), one result column each."""
        return list(self.grid) + [k for k in self.random if k not in self.grid]

    def n_runs(self) -> int:
        """How many runs points() gives, computed without making them."""
        n = math.prod(len(v) for v in self.grid.values()) if self.grid else 1
        return n * (self.random_count if self.random else 1) * len(self.seeds)

    def points(self, max_runs: int | None = DEFAULT_MAX_RUNS) -> list[Point]:
        """Every run of the sweep; SpecError first when there would be more
        than max_runs (sized before any work: a typo in a grid must not
        take the machine's memory)."""
        n = self.n_runs()
        if max_runs is not None and n > max_runs:
            raise SpecError(f"{self.path}: the sweep has {n} runs (grid x random x seeds), more than "
                            f"--max-runs {max_runs}; raise --max-runs if you mean it")
        combos = [dict(zip(self.grid, vals)) for vals in itertools.product(*self.grid.values())] or [{}]
        if self.random:
            rng = random.Random(self.random_seed)
            samples = [{k: _draw(rng, dist) for k, dist in self.random.items()} for _ in range(self.random_count)]
            combos = [{**c, **s} for s in samples for c in combos]
        base_id = _digest({"scenario": self.base, "metrics": sorted(self.metrics)})
        out = []
        for values in combos:
            over = overrides_for(self.base, values)
            for seed in self.seeds:
                pid = _digest({"base": base_id, "values": values, "seed": seed})
                out.append(Point(values, seed, pid, over))
        if self.sample is not None and self.sample < len(out):
            n = self.sample
            picks = sorted({round(i * (len(out) - 1) / (n - 1)) for i in range(n)}) if n > 1 else [0]
            out = [out[i] for i in picks]
        return out

    def reduced(self, duration_s: float | None = None, sample: int | None = None) -> "SweepSpec":
        """The same sweep, shorter (`duration_s` per run) and/or smaller
        (`sample` runs spread evenly over the grid and seeds): the quick check
        of a spec that CI runs (rtod sweep --duration/--sample)."""
        import dataclasses

        spec = self
        if duration_s is not None:
            if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0):
                raise SpecError(f"--duration must be a number > 0, got {duration_s!r}")
            spec = dataclasses.replace(spec, base={**spec.base, "duration_s": float(duration_s)})
        if sample is not None:
            if not (isinstance(sample, int) and sample >= 1):
                raise SpecError(f"--sample must be a whole number >= 1, got {sample!r}")
            spec = dataclasses.replace(spec, sample=sample)
        return spec


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=repr).encode()).hexdigest()[:16]


def _draw(rng: random.Random, dist: dict):
    (kind, arg), = dist.items()
    if kind == "uniform":
        return rng.uniform(*arg)
    if kind == "loguniform":
        return math.exp(rng.uniform(math.log(arg[0]), math.log(arg[1])))
    if kind == "int":
        return rng.randint(*arg)
    return rng.choice(arg)


# ---------------------------------------------------------------- dotted keys
def _segments(key: str) -> list[str]:
    if not isinstance(key, str) or not key or any(not s for s in key.split(".")):
        raise SpecError(f"{key!r} is not a dotted scenario key (like links.udp.loss)")
    return key.split(".")


def lookup(data: dict, key: str, where: str = "[grid]"):
    """The value at a dotted key of scenario data; SpecError naming the key
    (and what is known at the point where it went wrong) otherwise."""
    cur: Any = data
    done: list[str] = []
    for seg in _segments(key):
        here = ".".join(done) or "the scenario"
        if isinstance(cur, dict):
            if seg not in cur:
                known = ", ".join(sorted(cur)) if cur else "nothing"
                raise SpecError(f"{where}: unknown scenario key {key!r} (known under {here}: {known})")
            cur = cur[seg]
        elif isinstance(cur, list):
            if not seg.lstrip("-").isdigit() or not (0 <= int(seg) < len(cur)):
                raise SpecError(f"{where}: {key!r}: {here} is a list of {len(cur)}; "
                                f"{seg!r} is not an index 0..{len(cur) - 1}")
            cur = cur[int(seg)]
        else:
            raise SpecError(f"{where}: {key!r}: {here} is a value ({cur!r}), not a table or list")
        done.append(seg)
    return cur


def overrides_for(base: dict, values: dict[str, Any]) -> dict:
    """Nested overrides for `Scenario.with_overrides` setting every dotted
    key: tables nest, a key through a list replaces that whole list (a copy
    of the base's with the element set)."""
    over: dict = {}
    for key, v in values.items():
        segs = key.split(".")
        b, o = base, over
        i = 0
        while i < len(segs) - 1 and isinstance(b[segs[i]], dict):
            b = b[segs[i]]
            o = o.setdefault(segs[i], {})
            i += 1
        if i == len(segs) - 1:
            o[segs[i]] = copy.deepcopy(v)
            continue
        lst = o.setdefault(segs[i], copy.deepcopy(b[segs[i]]))     # a list: replaced whole
        cur = lst
        for s in segs[i + 1:-1]:
            cur = cur[int(s)] if isinstance(cur, list) else cur[s]
        last = segs[-1]
        cur[int(last) if isinstance(cur, list) else last] = copy.deepcopy(v)
    return over


def _check_value(key: str, current, v, where: str) -> None:
    """Same kind of value as the scenario's current one (numbers for
    numbers, strings for strings...); free where the current is None or an
    element of a list (the scenario's own validation decides there)."""
    def kind(x):
        if isinstance(x, bool):
            return "true/false"
        if isinstance(x, (int, float)):
            return "a number"
        if isinstance(x, str):
            return "a string"
        if isinstance(x, list):
            return "a list"
        if isinstance(x, dict):
            return "a table"
        return type(x).__name__
    if current is None:
        return
    if isinstance(v, float) and not math.isfinite(v):
        raise SpecError(f"{where}: {key!r}: {v!r} is not a finite number")
    if kind(current) == "a table":
        raise SpecError(f"{where}: {key!r} is a table; sweep one of its keys ({', '.join(sorted(current))})")
    if kind(v) != kind(current):
        raise SpecError(f"{where}: {key!r} must be {kind(current)} (like the scenario's {current!r}), got {v!r}")


def _in_list(data: dict, key: str) -> bool:
    cur: Any = data
    for seg in key.split(".")[:-1]:
        cur = cur[int(seg)] if isinstance(cur, list) else cur[seg]
        if isinstance(cur, list):
            return True
    return False


# ---------------------------------------------------------------- loading
def load_spec(path: str | Path) -> SweepSpec:
    from rtod_emu.scenario import Scenario, ScenarioError

    p = Path(path)
    if not p.is_file():
        raise SpecError(f"sweep spec {str(p)!r} not found")
    try:
        text = p.read_text(encoding="utf-8")
        d = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise SpecError(f"{p}: not a valid TOML file: {e}") from None
    except OSError as e:
        raise SpecError(f"{p}: {e.strerror or e}") from None
    unknown = [k for k in d if k not in SPEC_KEYS]
    if unknown:
        raise SpecError(f"{p}: unknown key {unknown[0]!r} (known: {', '.join(SPEC_KEYS)})")
    if not isinstance(d.get("scenario"), str) or not d["scenario"]:
        raise SpecError(f"{p}: scenario must name a shipped scenario or a TOML path")
    scn_ref = d["scenario"]
    rel = p.parent / scn_ref
    try:
        scn = Scenario.load(rel if (Path(scn_ref).suffix and rel.is_file()) else scn_ref)
    except ScenarioError as e:
        raise SpecError(f"{p}: scenario: {e}") from None

    fixed: dict = {}
    if "duration_s" in d:
        dur = d["duration_s"]
        if isinstance(dur, bool) or not isinstance(dur, (int, float)) or not (0 < dur < math.inf):
            raise SpecError(f"{p}: duration_s must be a number > 0, got {dur!r}")
        fixed["duration_s"] = float(dur)
    ov = d.get("overrides", {})
    if not isinstance(ov, dict):
        raise SpecError(f"{p}: [overrides] must be a table of dotted keys")
    for k, v in ov.items():
        _check_value(k, lookup(scn.data, k, "[overrides]"), v, "[overrides]")
    try:
        scn = scn.with_overrides(**fixed, **overrides_for(scn.data, ov))
    except ScenarioError as e:
        raise SpecError(f"{p}: [overrides]: {e}") from None

    seeds = d.get("seeds")
    if not (isinstance(seeds, list) and seeds and
            all(isinstance(s, int) and not isinstance(s, bool) for s in seeds)):
        raise SpecError(f"{p}: seeds must be a non-empty list of integers, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise SpecError(f"{p}: seeds repeat: {seeds!r}")

    grid = d.get("grid", {})
    if not isinstance(grid, dict):
        raise SpecError(f"{p}: [grid] must be a table of dotted keys -> lists of values")
    for k, vals in grid.items():
        if "seed" == k:
            raise SpecError(f"{p}: [grid]: sweep seeds with `seeds = [...]`, not a grid key")
        cur = lookup(scn.data, k)
        if not isinstance(vals, list):
            raise SpecError(f"{p}: [grid] {k!r} must be a list of values, got {vals!r}")
        if not vals:
            raise SpecError(f"{p}: [grid] {k!r} is empty: give it at least one value")
        if not _in_list(scn.data, k):
            for v in vals:
                _check_value(k, cur, v, "[grid]")
        if len({json.dumps(v, sort_keys=True) for v in vals}) != len(vals):
            raise SpecError(f"{p}: [grid] {k!r} repeats a value: {vals!r}")

    rnd = dict(d.get("random", {}))
    if not isinstance(d.get("random", {}), dict):
        raise SpecError(f"{p}: [random] must be a table")
    r_count = rnd.pop("count", None)
    r_seed = rnd.pop("seed", 0)
    if rnd or r_count is not None:
        if not (isinstance(r_count, int) and not isinstance(r_count, bool) and r_count >= 1):
            raise SpecError(f"{p}: [random] count must be an integer >= 1, got {r_count!r}")
        if not isinstance(r_seed, int) or isinstance(r_seed, bool):
            raise SpecError(f"{p}: [random] seed must be an integer, got {r_seed!r}")
        if not rnd:
            raise SpecError(f"{p}: [random] has a count but no keys to sample")
    for k, dist in rnd.items():
        cur = lookup(scn.data, k, "[random]")
        if k in grid:
            raise SpecError(f"{p}: {k!r} is in both [grid] and [random]")
        if not (isinstance(dist, dict) and len(dist) == 1 and next(iter(dist)) in DISTRIBUTIONS):
            raise SpecError(f"[random] {k!r} must be one of {{ uniform = [lo, hi] }}, {{ loguniform = [lo, hi] }}, "
                            f"{{ int = [lo, hi] }}, {{ choice = [values] }}; got {dist!r}")
        (kind, arg), = dist.items()
        if not (isinstance(arg, list) and arg):
            raise SpecError(f"[random] {k!r}: {kind} needs a list, got {arg!r}")
        if kind != "choice":
            ok = (len(arg) == 2 and all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in arg)
                  and arg[0] <= arg[1] and (kind != "loguniform" or arg[0] > 0)
                  and (kind != "int" or all(isinstance(a, int) for a in arg)))
            if not ok:
                raise SpecError(f"[random] {k!r}: {kind} needs [lo, hi] with lo <= hi"
                                f"{' > 0' if kind == 'loguniform' else ''}{', integers' if kind == 'int' else ''}; "
                                f"got {arg!r}")
            sample = arg[0] if kind == "int" else float(arg[0])
        else:
            sample = arg[0]
        if not _in_list(scn.data, k):
            for v in (arg if kind == "choice" else [sample]):
                _check_value(k, cur, v, "[random]")
    if not grid and not rnd:
        raise SpecError(f"{p}: [grid] is empty: a sweep needs at least one key with values "
                        f"(or [random] samples); for one run use rtod demo")

    metrics = d.get("metrics", [])
    if not (isinstance(metrics, list) and all(isinstance(m, str) for m in metrics)):
        raise SpecError(f"{p}: metrics must be a list of metric names")
    for m in metrics:
        try:
            check_metric(m)
        except ValueError as e:
            raise SpecError(f"{p}: metrics: {e}") from None
    metrics = [m for m in dict.fromkeys(metrics) if m not in STANDARD]

    retries = d.get("retries", 3)
    if not (isinstance(retries, int) and not isinstance(retries, bool) and 0 <= retries <= 20):
        raise SpecError(f"{p}: retries must be an integer 0..20, got {retries!r}")
    labels = d.get("labels", {})
    if not (isinstance(labels, dict) and all(isinstance(v, str) for v in labels.values())):
        raise SpecError(f"{p}: [labels] must map dotted keys to strings")
    plots = d.get("plot", [])
    if not (isinstance(plots, list) and all(isinstance(x, dict) for x in plots)):
        raise SpecError(f"{p}: [[plot]] entries must be tables (metric, agg, x, y)")
    swept = list(grid) + [k for k in rnd]
    for i, pl in enumerate(plots):
        check_plot(pl, swept, [*STANDARD, *metrics], where=f"{p}: [[plot]] {i}")
    return SweepSpec(path=p, scenario=scn_ref, base=scn.data, source=scn.source, seeds=list(seeds),
                     grid=grid, random=rnd, random_count=r_count or 0, random_seed=r_seed, metrics=metrics,
                     retries=retries, description=str(d.get("description", "")), labels=labels, plots=plots,
                     text=text)


def check_plot(pl: dict, keys: list[str], metrics: list[str], where: str) -> None:
    unknown = [k for k in pl if k not in PLOT_KEYS]
    if unknown:
        raise SpecError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(PLOT_KEYS)})")
    if pl.get("metric") not in metrics:
        raise SpecError(f"{where}: metric must be one of the collected metrics ({', '.join(metrics)}), "
                        f"got {pl.get('metric')!r}")
    if pl.get("agg", "mean") not in AGGS:
        raise SpecError(f"{where}: agg must be one of {', '.join(AGGS)}, got {pl.get('agg')!r}")
    for axis in ("x", "y"):
        if axis in pl and pl[axis] not in keys:
            raise SpecError(f"{where}: {axis} must be a swept key ({', '.join(keys)}), got {pl[axis]!r}")
    if "x" not in pl:
        raise SpecError(f"{where}: x (a swept key) is required")
