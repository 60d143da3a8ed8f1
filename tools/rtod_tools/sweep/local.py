"""A sweep on this machine without Dask: `workers` template processes
(warm.py), and this process handing them runs one at a time as they finish.

Why not a LocalCluster: a sweep's runs got cheap (an E3 run is ~6 ms of
CPU, an E4 run of 30 s ~30 ms), and on the 2 cores they run on, Dask's
client, scheduler and worker event loops (and a scheduler round trip per
task, which is why short runs had to share tasks and so lost balancing)
took CPU and wall time beside them: 2 workers made 1.5-1.6x one. Here the
runs phase is this process asleep in select() on the workers' pipes, woken
once per finished run to write its row and send the next one.

- A worker is a template process (warm.Template: the scenario imported,
  built and run once, firmware copies preloaded) forking the processes its
  runs run in, as on a Dask worker; a custom point function (a test's) runs
  in the template itself, as a Dask worker runs one in itself.
- Balancing: runs go out longest first (by simulated seconds: the only
  estimate before a run), every worker a run before any gets a second;
  every worker holds its running run and the next one (so it never waits
  for this process between runs); the rest stay here and go to whichever
  worker finishes first. The last runs (no more left than workers) go one
  at a time, to the first worker free: a long run delays only itself.
  model_makespan is this rule run on given per-run costs (bench_sweep.py
  models a measured sweep's schedule with it).
- A run is sent without the scenario's data (a template has it already):
  one small pickle each way per run.
- A worker process that dies (the OOM killer; a point function that exits)
  takes its running and its next run with it: each is counted (`retries`)
  and run again on a new worker, up to `retries` times, then it is a row
  with `KilledWorker: ...`, as on Dask. A run that was on a dying worker
  runs with nothing queued behind it from then on, so that a run which
  kills every worker it runs on does not take others with it again.
"""
from __future__ import annotations

import select
import signal
import time
from collections import deque
from typing import Callable

from .point import empty_row, run_point
from .warm import Template

DEPTH = 2                 # runs a worker holds: the one it runs and the next
START_DEATHS = 3          # worker processes in a row that die in their warm-up: the sweep's runs fail


def may_send(held: int, pending: int, workers: int) -> bool:
    """Whether a worker holding `held` runs gets one more now, `pending` runs
    left here: up to DEPTH, except near the end, where a run held behind
    another could wait there while a worker that finishes first has nothing:
    the last runs (no more left than workers) go one at a time to whichever
    worker is free."""
    return held < DEPTH and not (held and pending <= workers)


def model_makespan(costs: list[float], workers: int, gap_s: float = 0.0) -> tuple[float, list[float]]:
    """The runs phase this executor takes for runs of these costs (seconds
    each, in the order they are handed out) on `workers` free cores, by the
    dispatch above (may_send), with `gap_s` between a worker's runs: (the
    makespan, each worker's busy seconds). A load-independent check of a
    measured sweep: given each run's CPU, what its schedule alone costs."""
    pending = deque(costs)
    held: list[deque] = [deque() for _ in range(max(1, workers))]
    ends: list[float | None] = [None] * len(held)      # when each worker's running run ends
    busy = [0.0] * len(held)
    t = 0.0

    def fill() -> None:
        for upto in range(1, DEPTH + 1):        # as LocalPool._fill_all
            for w in range(len(held)):
                while pending and len(held[w]) < upto and may_send(len(held[w]), len(pending), len(held)):
                    held[w].append(pending.popleft())
                    if ends[w] is None:     # an idle worker starts it now (after its gap, but for its first run)
                        ends[w] = t + (gap_s if busy[w] else 0.0) + held[w][0]

    fill()
    while any(e is not None for e in ends):
        t, w = min((e, w) for w, e in enumerate(ends) if e is not None)
        busy[w] += held[w].popleft()
        ends[w] = t + gap_s + held[w][0] if held[w] else None
        fill()
    return t, busy


def longest_first(tasks: list[dict]) -> list[dict]:
    """The runs in the order they are handed out: the longest first, by the
    only estimate there is before a run (its simulated seconds: a grid over
    duration_s), equal ones in the spec's order. A long run handed out last
    would be the sweep's tail on one worker while the others sit idle."""
    def sim_s(task: dict) -> float:
        d = (task.get("overrides") or {}).get("duration_s", (task.get("base") or {}).get("duration_s"))
        return float(d) if isinstance(d, (int, float)) else 0.0

    return sorted(tasks, key=lambda t: -sim_s(t))


def _slim(task: dict) -> dict:
    return {k: v for k, v in task.items() if k not in ("base", "source")}


class _Worker:
    def __init__(self, first: dict, fn_bytes: bytes | None):
        self.tpl = Template(first["base"], first["source"], first.get("runs_per_child", 1), wait=False)
        self.expect: deque = deque(["warm"])        # what each reply answers, in order
        self.held: deque = deque()                  # the runs sent to it, oldest first
        self.ran = 0                                # rows it returned
        self.sent_at: deque = deque()               # when each held run was sent (perf_counter)
        if fn_bytes is not None:
            self.tpl.post(("fn", fn_bytes))
            self.expect.append("fn")

    def fileno(self) -> int:
        return self.tpl.fileno()

    def send(self, task: dict) -> bool:
        self.held.append(task)
        self.expect.append(task)
        self.sent_at.append(time.perf_counter())
        return self.tpl.post(("runs", [_slim(task)]))

    @property
    def warming(self) -> bool:
        return bool(self.expect) and not isinstance(self.expect[0], dict)

    def end(self) -> str:
        """Reap a dead worker: its exit as text."""
        self.tpl.close()
        code = self.tpl.proc.returncode
        if code is not None and code < 0:
            try:
                return f"killed by {signal.Signals(-code).name}"
            except ValueError:
                return f"killed by signal {-code}"
        return f"exit status {code}"

    def cpu_s(self) -> float | None:
        """CPU seconds of its template and the runs it forked, since its start-up."""
        if self.expect or not self.tpl.post(("cpu",)):
            return None
        got = self.tpl.take()
        if got is None:
            return None
        return got[1] - (self.tpl.info or {}).get("startup_cpu_s", 0.0)


class LocalPool:
    """`workers` template processes for one sweep's tasks (every task has the
    same "base" and "source")."""

    def __init__(self, first_task: dict, workers: int, point_fn: Callable[[dict], dict] = run_point):
        self.first = first_task
        self.fn_bytes = None
        if point_fn is not run_point:
            import cloudpickle          # a test's function, by value when its module asks for it

            self.fn_bytes = cloudpickle.dumps(point_fn)
        self.pending: deque = deque()   # runs not sent to a worker yet
        self.suspicious: dict[str, int] = {}    # point_id -> worker deaths while a worker held it
        self.killed: list[dict] = []    # rows made here (past `retries`), not yet handed on
        self.retries = 0
        self.start_deaths = 0
        self.broken = ""                # why no worker can start (START_DEATHS of them died before a run)
        self.deaths = 0                 # worker processes that died (each replaced)
        self.workers = [_Worker(first_task, self.fn_bytes) for _ in range(max(1, workers))]

    def wait_warm(self) -> None:
        """Every worker's warm-up reply (start-up, before the first run is sent)."""
        for w in list(self.workers):
            while w.warming:
                if not self._take(w, None):
                    break

    def _take(self, w: _Worker, on_row) -> bool:
        """One reply of worker w; False if it died (it is replaced)."""
        got = w.tpl.take()
        if got is None:
            self._died(w)
            return False
        what = w.expect.popleft()
        if isinstance(what, dict):
            w.held.popleft()
            w.ran += 1
            # the sweep's timeline (bench_sweep): sent, and its row back here
            sent = (w.sent_at.popleft(), time.perf_counter())
            for row in got[1]:
                row["retries"] = self.suspicious.get(row["point_id"], 0)
                row["t_sent"] = sent
                on_row(row)
            return True
        if what == "warm":
            w.tpl.info = got[1]
        if not w.warming:
            self.start_deaths = 0       # a worker that starts: the ones before died of something passing
        return True

    def _died(self, w: _Worker) -> None:
        how = w.end()
        self.deaths += 1
        self.workers.remove(w)
        if w.warming:                   # in its warm-up: the runs behind it never started
            self.start_deaths += 1
            self.pending.extendleft(reversed(w.held))
            w.held.clear()
        for task in reversed(w.held):
            pid = task["point_id"]
            n = self.suspicious[pid] = self.suspicious.get(pid, 0) + 1
            if n > self.retries:
                row = empty_row(task)
                row["error"] = (f"KilledWorker: the run's worker process died {n} times while holding it "
                                f"(the last: {how})")
                row["retries"] = n
                self.killed.append(row)
            else:
                self.pending.appendleft(task)
        if self.start_deaths >= START_DEATHS:
            self.broken = f"TemplateError: the sweep's worker processes die before any run ({how})"
            self._fail_pending()
        else:
            self.workers.append(_Worker(self.first, self.fn_bytes))

    def _fail_pending(self) -> None:
        for task in self.pending:
            row = empty_row(task)
            row["error"] = self.broken
            row["retries"] = self.suspicious.get(task["point_id"], 0)
            self.killed.append(row)
        self.pending.clear()

    def _fill_all(self) -> None:
        """Every worker a run before any gets a second (a worker given its
        running and its next run at once, from the longest first, would
        hold the two longest)."""
        for upto in range(1, DEPTH + 1):
            for w in self.workers:
                self._fill(w, upto)         # a new worker's runs wait behind its warm-up, in its pipe

    def _fill(self, w: _Worker, upto: int = DEPTH) -> None:
        while self.pending and len(w.held) < upto and may_send(len(w.held), len(self.pending), len(self.workers)):
            nxt = self.pending[0]
            # a run that was on a dying worker: nothing beside it on its worker
            if w.held and (self.suspicious.get(nxt["point_id"]) or self.suspicious.get(w.held[-1]["point_id"])):
                return
            self.pending.popleft()
            if not w.send(nxt):
                return                  # it died: its reply pipe says so at the next select

    def run(self, tasks: list[dict], retries: int, on_row: Callable[[dict], None]) -> None:
        """Every task's row to on_row(row), in the order they finish (`retries`
        set: the times a worker died holding the run)."""
        self.pending = deque(longest_first(tasks))
        self.retries = retries
        if self.broken:
            self._fail_pending()
        while True:
            for row in self.killed:
                on_row(row)
            self.killed.clear()
            self._fill_all()
            busy = [w for w in self.workers if w.expect]
            if not busy:
                if self.killed:
                    continue
                assert not self.pending, "runs left and no worker to run them"
                return
            ready, _, _ = select.select(busy, [], [])
            for w in ready:
                self._take(w, on_row)

    def cpu_s(self) -> list[float | None]:
        """Per worker: its CPU (template and run processes) since its start-up."""
        return [w.cpu_s() for w in self.workers]

    def close(self) -> None:
        for w in self.workers:
            w.tpl.close()
        self.workers = []

