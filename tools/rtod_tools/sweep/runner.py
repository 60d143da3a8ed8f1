"""Running a sweep: on this machine or on Dask, results to Parquet, resumable.

- Where: on this machine (no `scheduler`), `workers` template processes fed
  one run at a time by this process, without Dask (local.py: the executor
  with the least CPU beside the runs); with a scheduler's address
  (`tcp://host:8786`), that Dask cluster's workers (they need the rig
  installed); `executor="dask"` without an address: a Dask `LocalCluster`
  of `workers` processes (one thread each: a rig is single-threaded Python).
  The rows are the same whichever way and however many workers
  (tools/tests/test_sweep.py).
- Runs: each worker keeps a warmed template process of the sweep's scenario
  and forks its run processes from it, each serving up to `runs_per_child`
  runs (warm.py: no firmware modules loaded per run). On Dask, short runs
  share a task (`batch` runs per task, see `batch_size`); locally a worker
  holds its run and the next, and the rest go to whichever finishes first.
- Each finished point is appended to `DIR/journal.jsonl` at once (the
  resume record), and `DIR/results.parquet` is written from it at the end
  (also after Ctrl-C): one row per point of the current spec.
- Resume: a point whose id is in the journal is not run again (its id is a
  hash of the scenario data, the point's values, its seed and the metrics);
  `retry_failed` re-runs the rows that carry an error.
- A point that raises is a row with `error`, and so is a run whose forked
  process dies (a firmware crash). A worker that dies holding a task
  (running it, or holding it next in line) has Dask reschedule the task, up
  to `retries` times (the scheduler's allowed-failures); the `retries`
  column of its rows is that count (the scheduler's `suspicious` count of
  the task); past it the rows say KilledWorker. Locally the same: a worker
  (template) process that dies takes its running and next run with it, each
  counted and run again on a new worker (local.py).
"""
from __future__ import annotations

import json
import logging
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

from .metrics import INT_METRICS, STANDARD
from .point import empty_row, run_point, task_for
from .spec import SweepSpec

JOURNAL = "journal.jsonl"
RESULTS = "results.parquet"
SUMMARY = "summary.json"
CONNECT_TIMEOUT_S = 15
WORKER_WAIT_S = 60
# simulated seconds one Dask task holds at most: runs shorter than this share
# a task (a task's round trip through the scheduler costs milliseconds; a
# 3 s run of E3 is about 15 ms of work)
BATCH_SIM_S = 30.0


class SweepError(RuntimeError):
    pass


@dataclass
class SweepResult:
    out: str
    results: str
    scenario: str
    points: int                      # settings combinations (grid x random samples)
    seeds: int
    runs_total: int                  # points x seeds: the rows of results.parquet
    runs_run: int = 0                # by this invocation
    runs_skipped: int = 0            # already in the journal (resumed)
    failed: int = 0                  # rows with an error, in the whole results file
    failed_this_run: int = 0
    retried: int = 0                 # runs of this invocation Dask rescheduled after a worker died
    reschedules: int = 0             # the sum of their `retries`
    workers: int = 0
    executor: str = ""               # "local" (this machine, no Dask) or "dask"
    scheduler: str = ""              # the Dask scheduler's address ("" locally)
    wall_s: float = 0.0
    sim_s: float = 0.0               # simulated seconds run by this invocation
    sim_s_per_wall_s: float | None = None
    mean_run_wall_s: float | None = None
    startup_s: float = 0.0           # the cluster and the workers' warmed templates (in wall_s)
    runs_wall_s: float = 0.0         # from the first task submitted to the last row (in wall_s)
    runs_cpu_s: float = 0.0          # this process's CPU in that time (with a LocalCluster: its scheduler's too)
    batch: int = 0                   # runs per Dask task (locally: runs per message, 1)
    runs_per_child: int = 0          # runs per forked run process (warm.py)
    worker_deaths: int = 0           # local: worker processes that died (each replaced)
    worker_cpu_s: list = field(default_factory=list)   # local: each worker's CPU in the runs phase
    interrupted: bool = False
    plots: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


# ---------------------------------------------------------------- journal / parquet
def read_journal(out: Path) -> dict[str, dict]:
    """point_id -> its latest row (a torn last line from a kill is skipped)."""
    rows: dict[str, dict] = {}
    p = out / JOURNAL
    if p.is_file():
        for line in p.read_text(encoding="utf-8").splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(r, dict) and "point_id" in r:
                rows[r["point_id"]] = r
    elif (out / RESULTS).is_file():          # a results file without its journal: resume from it
        from ..arrow import without_pandas

        without_pandas()
        import pyarrow.parquet as pq

        for r in pq.read_table(out / RESULTS).to_pylist():
            rows[r["point_id"]] = r
    return rows


def _column_type(values: list):
    import pyarrow as pa

    vals = [v for v in values if v is not None]
    if vals and all(isinstance(v, bool) for v in vals):
        return pa.bool_(), values
    if vals and all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
        return pa.int64(), values
    if vals and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return pa.float64(), [None if v is None else float(v) for v in values]
    if all(isinstance(v, str) for v in vals):
        return pa.string(), values
    return pa.string(), [None if v is None else json.dumps(v) for v in values]


def columns(spec: SweepSpec) -> list[str]:
    return ["point_id", *spec.keys, "seed", *STANDARD, *spec.metrics, "error", "retries"]


def write_results(spec: SweepSpec, out: Path, rows: list[dict]) -> Path:
    """results.parquet: one row per point, columns in `columns(spec)` order
    (a metric with no value is null; swept values of mixed kinds as JSON)."""
    from ..arrow import without_pandas

    without_pandas()
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays, fields = [], []
    for c in columns(spec):
        vals = [r.get(c) for r in rows]
        if c in INT_METRICS or c in ("seed", "retries"):
            typ = pa.int64()
        elif c in STANDARD or c in spec.metrics and c not in INT_METRICS:
            typ, vals = _column_type(vals)
            if typ == pa.int64():
                typ, vals = pa.float64(), [None if v is None else float(v) for v in vals]
        elif c in ("point_id", "error"):
            typ = pa.string()
        else:
            typ, vals = _column_type(vals)
        arrays.append(pa.array(vals, type=typ))
        fields.append(pa.field(c, typ))
    table = pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata={
        b"rtod_sweep": json.dumps({"spec": str(spec.path), "scenario": spec.scenario, "keys": spec.keys,
                                   "grid": list(spec.grid), "metrics": [*STANDARD, *spec.metrics],
                                   "labels": spec.labels, "plots": spec.plots,
                                   "description": spec.description}).encode()}))
    tmp = out / (RESULTS + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, out / RESULTS)
    return out / RESULTS


def read_summary(out: Path) -> dict:
    """DIR/summary.json, or {} when there is none (or it is unreadable)."""
    try:
        return json.loads((out / SUMMARY).read_text())
    except (OSError, json.JSONDecodeError):
        return {}


# ---------------------------------------------------------------- progress
class SweepProgress:
    """`sweep NAME [####......] 12/24 runs (4 resumed), 1 failed, 0 retried, ETA 0:34` on stderr."""

    def __init__(self, label: str, total: int, skipped: int, enabled: bool, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = enabled and getattr(self.stream, "isatty", lambda: False)()
        self.label, self.total, self.skipped = label, total, skipped
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, done: int, failed: int, retried: int) -> None:
        if not self.enabled:
            return
        ran = done - self.skipped
        left = self.total - done
        el = time.perf_counter() - self.t0
        eta = "?" if ran <= 0 else _hms(el / ran * left)
        w = 30
        frac = 1.0 if self.total == 0 else done / self.total
        bar = "#" * int(frac * w) + "." * (w - int(frac * w))
        res = f" ({self.skipped} resumed)" if self.skipped else ""
        self.stream.write(f"\r{self.label} [{bar}] {done}/{self.total} runs{res}, {failed} failed, "
                          f"{retried} retried, ETA {eta}   ")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


def _hms(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


# ---------------------------------------------------------------- the cluster
def _suspicious(dask_scheduler=None, keys=()):
    # runs on the scheduler (pickled by value: the scheduler need not have the rig)
    return {k: dask_scheduler.tasks[k].suspicious for k in keys if k in dask_scheduler.tasks}


_suspicious.__module__ = "__main__"      # cloudpickle: by value


class _Cluster:
    """A Client on a new LocalCluster or on an existing scheduler; closes
    what it opened (and only that)."""

    def __init__(self, workers: int | None, scheduler: str | None, retries: int,
                 connect_timeout_s: float = CONNECT_TIMEOUT_S):
        import dask
        from distributed import Client, LocalCluster

        self.cluster = None
        # one task per worker thread at a time (saturation 1.0): a worker that
        # dies then takes only the run it was running with it, so `retries`
        # counts that run alone (a scheduler of its own keeps its settings)
        # counted out of the runs' CPU (bench_sweep.py): the workers' sampling
        # profiler (every 10 ms) and a system monitor every 0.5 s
        # and what wakes every process up many times a second, on the cores the
        # runs need (2 workers on 2 cores): the event loops' tick monitor (20 ms,
        # only a warning about a blocked loop), the memory monitors (100 ms),
        # work stealing (nothing to steal: saturation 1.0 queues the tasks on
        # the scheduler)
        self._cfg = dask.config.set({"distributed.scheduler.allowed-failures": retries,
                                     "distributed.scheduler.worker-saturation": 1.0,
                                     "distributed.admin.system-monitor.gil.enabled": False,
                                     "distributed.worker.profile.enabled": False,
                                     "distributed.admin.system-monitor.interval": "2s",
                                     "distributed.admin.tick.interval": "1s",
                                     "distributed.worker.memory.monitor-interval": "500ms",
                                     "distributed.scheduler.work-stealing": False})
        self._cfg.__enter__()
        try:
            if scheduler:
                try:
                    self.client = Client(scheduler, timeout=f"{connect_timeout_s}s")
                except (OSError, TimeoutError) as e:
                    raise SweepError(f"cannot reach the Dask scheduler at {scheduler} within "
                                     f"{connect_timeout_s:g} s: {e}") from None
                try:
                    self.client.wait_for_workers(1, timeout=WORKER_WAIT_S)
                except TimeoutError:
                    self.client.close()
                    raise SweepError(f"the Dask scheduler at {scheduler} has no workers "
                                     f"(waited {WORKER_WAIT_S} s); start one: dask worker {scheduler}") from None
                self.address = scheduler
            else:
                n = workers or os.cpu_count() or 1
                # no dashboard; the scheduler's small HTTP server on a free
                # loopback port (not 8787: two sweeps at once would clash).
                # Logs: a run's own failure is its row's error and a worker's
                # death is counted and retried by the runner; what the
                # workers would log besides is shutdown noise (a heartbeat
                # racing the scheduler's close), printed as a traceback
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                            host="127.0.0.1", dashboard_address=None,
                                            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                            silence_logs=logging.CRITICAL)
                self.client = Client(self.cluster)
                self.address = self.cluster.scheduler_address
        except BaseException:
            self.close()
            raise

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def close(self) -> None:
        client = getattr(self, "client", None)
        if client is not None:
            client.close()
        if self.cluster is not None:
            self.cluster.close()
        if self._cfg is not None:
            self._cfg.__exit__(None, None, None)
            self._cfg = None


# ---------------------------------------------------------------- the sweep
def prepare_out(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".rtod-write-test"
        probe.touch()
        probe.unlink()
    except OSError as e:
        raise SweepError(f"cannot write to --out {out}: {e.strerror or e}") from None


def batch_size(n_runs: int, duration_s: float, workers: int) -> int:
    """Runs per Dask task: up to BATCH_SIM_S simulated seconds, and at least
    4 tasks per worker (the last tasks left keep every worker busy)."""
    by_time = max(1, int(BATCH_SIM_S // max(float(duration_s), 1e-9)))
    by_balance = max(1, math.ceil(n_runs / (4 * max(1, workers))))
    return min(by_time, by_balance)


def runs_per_child(n_runs: int, workers: int) -> int:
    """Runs one forked run process serves (warm.py): a worker's share of the
    sweep and a quarter more, at most warm.RUNS_PER_CHILD (each is a set of
    firmware copies the worker's template preloads once, ~3 ms in the
    start-up). The quarter: runs go to whichever worker is free, so a worker
    may run more than its share, and a run past what its run process
    serves waits for a new fork (that run's copy-on-write faults, the old
    process's exit: ~7 ms on the 2-core VM, on that worker's way to the
    sweep's end)."""
    from .warm import RUNS_PER_CHILD

    share = math.ceil(n_runs / max(1, workers))
    return max(1, min(RUNS_PER_CHILD, n_runs, math.ceil(share * 1.25)))


def _warm_workers(c, task: dict) -> None:
    """Every worker's template started at once, before the first run (a
    worker that joins later starts its own at its first run)."""
    from .warm import warm_worker

    ws = list(c.scheduler_info(n_workers=-1)["workers"])
    fs = [c.submit(warm_worker, task, key=f"rtod-sweep-warm-{i}-{task['sweep']}", pure=False,
                   workers=[w], allow_other_workers=False) for i, w in enumerate(ws)]
    for f in fs:
        try:
            f.result()
        except Exception:  # noqa: BLE001 - a worker that cannot warm up says why in its runs' rows
            pass
        f.release()


EXECUTORS = ("local", "dask")


def run_sweep(spec: SweepSpec, out: str | Path, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, retry_failed: bool = False,
              point_fn: Callable[[dict], dict] = run_point,
              connect_timeout_s: float = CONNECT_TIMEOUT_S, max_runs: int | None = None,
              batch: int | None = None, executor: str | None = None) -> SweepResult:
    """`executor`: "local" (the default without `scheduler`) or "dask" (a
    LocalCluster without `scheduler`). `batch`: runs per Dask task (default:
    `batch_size`). The default `point_fn` runs forked from each worker's
    warmed template (warm.py); another one (a test's) runs in the worker
    process itself (the template, locally)."""
    import uuid

    from .spec import DEFAULT_MAX_RUNS

    executor = executor or ("dask" if scheduler else "local")
    if executor not in EXECUTORS:
        raise SweepError(f"unknown executor {executor!r} (one of {', '.join(EXECUTORS)})")
    if executor == "local" and scheduler:
        raise SweepError("a --scheduler address runs on Dask, not locally")
    points = spec.points(DEFAULT_MAX_RUNS if max_runs is None else max_runs)   # sized before any work
    out = Path(out)
    prepare_out(out)
    (out / "spec.toml").write_text(spec.text, encoding="utf-8")
    done = read_journal(out)
    todo = [p for p in points if p.point_id not in done or (retry_failed and done[p.point_id].get("error"))]
    ids = {p.point_id for p in points}
    res = SweepResult(out=str(out), results=str(out / RESULTS), scenario=spec.scenario,
                      points=len(points) // len(spec.seeds), seeds=len(spec.seeds), runs_total=len(points),
                      runs_skipped=len(points) - len(todo))
    prog = SweepProgress(f"sweep {spec.path.stem}", len(points), res.runs_skipped, enabled=progress)
    n_failed = sum(1 for pid in ids if pid in done and done[pid].get("error"))

    t0 = time.perf_counter()
    point_walls = []
    if todo:
        # a template per sweep: a worker that outlives this sweep (--scheduler)
        # does not run the next one on firmware modules loaded before it
        sweep_id = uuid.uuid4().hex[:12]
        jp = out / JOURNAL
        torn = jp.is_file() and jp.stat().st_size > 0 and not jp.read_bytes().endswith(b"\n")
        n_done = res.runs_skipped
        journal = jp.open("a", encoding="utf-8")
        if torn:                   # a run killed mid-line: start on a fresh one
            journal.write("\n")

        def record(row: dict) -> None:
            """A finished run: counted, journaled at once."""
            nonlocal n_done, n_failed
            res.reschedules += row["retries"]
            res.retried += 1 if row["retries"] else 0
            old = done.get(row["point_id"])
            n_failed += bool(row.get("error")) - bool(old and old.get("error"))
            if row.get("error"):
                res.failed_this_run += 1
            if row.get("sim_time_s"):
                res.sim_s += row["sim_time_s"]
            if row.get("wall_time_s") is not None:
                point_walls.append(row["wall_time_s"])
            done[row["point_id"]] = row
            journal.write(json.dumps(row) + "\n")
            journal.flush()
            res.runs_run += 1
            n_done += 1

        try:
            if executor == "local":
                _run_local(spec, res, todo, sweep_id, workers, point_fn, record,
                           lambda: prog(n_done, n_failed, res.retried), t0)
            else:
                _run_dask(spec, res, todo, sweep_id, workers, scheduler, point_fn, batch, connect_timeout_s,
                          record, lambda: prog(n_done, n_failed, res.retried), t0)
        except KeyboardInterrupt:
            res.interrupted = True
        finally:
            prog.close()
            journal.close()
    res.executor = executor
    res.wall_s = round(time.perf_counter() - t0, 3)
    rows = [done[p.point_id] for p in points if p.point_id in done]
    write_results(spec, out, rows)
    res.failed = sum(1 for pid in ids if pid in done and done[pid].get("error"))
    res.sim_s = round(res.sim_s, 3)
    if res.runs_run and res.wall_s > 0:
        res.sim_s_per_wall_s = round(res.sim_s / res.wall_s, 2)
    if point_walls:
        res.mean_run_wall_s = round(sum(point_walls) / len(point_walls), 4)
    res.plots = read_summary(out).get("plots", [])
    (out / SUMMARY).write_text(json.dumps(res.to_dict(), indent=2) + "\n")
    if res.interrupted:
        raise KeyboardInterrupt
    return res


def _tasks(spec, res, todo, sweep_id) -> list[dict]:
    """The runs to do as the workers take them, with the runs each forked
    run process serves (for `res.workers` workers; either executor)."""
    res.runs_per_child = runs_per_child(len(todo), res.workers)
    return [{**task_for(spec, p), "sweep": sweep_id, "runs_per_child": res.runs_per_child} for p in todo]


def _run_local(spec, res, todo, sweep_id, workers, point_fn, record, show, t0) -> None:
    """This machine, no Dask (local.py)."""
    from .local import LocalPool

    n = max(1, min(workers or os.cpu_count() or 1, len(todo)))     # no worker without a run
    res.workers, res.batch = n, 1
    tasks = _tasks(spec, res, todo, sweep_id)
    pool = LocalPool(tasks[0], n, point_fn)
    try:
        pool.wait_warm()
        res.startup_s = round(time.perf_counter() - t0, 3)
        t_runs, c_runs = time.perf_counter(), time.process_time()
        show()

        def on_row(row):
            record(row)
            show()
        pool.run(tasks, spec.retries, on_row)
        res.runs_wall_s = round(time.perf_counter() - t_runs, 3)
        res.runs_cpu_s = round(time.process_time() - c_runs, 4)
        res.worker_deaths = pool.deaths
        res.worker_cpu_s = [None if c is None else round(c, 4) for c in pool.cpu_s()]
    finally:
        pool.close()


def _run_dask(spec, res, todo, sweep_id, workers, scheduler, point_fn, batch, connect_timeout_s,
              record, show, t0) -> None:
    """A Dask cluster: a LocalCluster, or the one at `scheduler`."""
    from .warm import run_batch

    cl = _Cluster(workers, scheduler, spec.retries, connect_timeout_s)
    res.scheduler, res.workers = cl.address, cl.n_workers
    try:
        from distributed import as_completed

        c = cl.client
        tasks = _tasks(spec, res, todo, sweep_id)
        if point_fn is run_point:
            _warm_workers(c, tasks[0])
        res.batch = batch or batch_size(len(tasks), spec.base.get("duration_s") or 0.0, res.workers)
        res.startup_s = round(time.perf_counter() - t0, 3)
        t_runs, c_runs = time.perf_counter(), time.process_time()
        by_key = {}
        futures = []
        for i in range(0, len(tasks), res.batch):
            chunk = tasks[i:i + res.batch]
            f = c.submit(run_batch, chunk, None if point_fn is run_point else point_fn,
                         key=f"rtod-sweep-{chunk[0]['point_id']}-{len(chunk)}", pure=False,
                         retries=spec.retries)
            by_key[f.key] = chunk
            futures.append(f)
        show()
        for finished in as_completed(futures).batches():
            try:
                deaths = c.run_on_scheduler(_suspicious, keys=[f.key for f in finished])
            except Exception:  # noqa: BLE001 - a count we cannot read is not a failure
                deaths = {}
            for f, row in _rows_of(finished, by_key):
                row["retries"] = int(deaths.get(f.key, 0))
                record(row)
            for f in finished:
                f.release()
            show()
        res.runs_wall_s = round(time.perf_counter() - t_runs, 3)
        res.runs_cpu_s = round(time.process_time() - c_runs, 4)
    finally:
        cl.close()


def _rows_of(futures, by_key):
    """(future, row) for every run of every finished task."""
    for f in futures:
        tasks = by_key[f.key]
        # result(), not status: a finished task whose result lived on a worker
        # that died since is "lost" and computed again (result() waits for
        # that); its rows are no error
        try:
            rows = f.result()
        except KeyboardInterrupt:
            raise
        except BaseException as e:  # noqa: BLE001 - KilledWorker, or cancelled: the scheduler went away
            rows = []
            for task in tasks:
                row = empty_row(task)
                row["error"] = f"{type(e).__name__}: {e}"
                rows.append(row)
        for row in rows:
            yield f, row


def finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
