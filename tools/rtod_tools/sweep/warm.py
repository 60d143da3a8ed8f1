"""Warm sweep runs: a worker keeps one template process per sweep (its
scenario and firmware) and forks the processes its runs run in from it.

The template is a single-threaded Python process (a Dask worker has threads,
which a fork must not copy) that imported the rig, built and ran one rig of
the sweep's scenario (every code path a run takes is loaded and warm), then
loaded pristine copies of the firmware modules that rig needed
(`rtod_emu.board.preload`), one set per run a run process serves, without
running them. A run process is an `os.fork()` of it that serves up to
`runs_per_child` runs, one after the other, then exits: each run builds its
rig from its own point, its Boards take a pristine set of firmware copies (as
fresh as a new load: nothing ever ran in them), it runs, and its row goes
back. Nothing a run does reaches the template; a run after another in the
same process gets the same result as on a rig built from scratch in a new
process (tools/tests/test_sweep_warm.py compares events.tsv and the rows),
as runs one after the other in one process always did; and a run that
crashes its process (a firmware segfault) is that run's row with an error,
not a dead worker (the next run gets a new process). A run whose row has an
error ends its process, so that the next one starts from the template again.
The first run process is forked at the end of the warm-up and runs a short
warm-up run of its own first (_prewarm), in the start-up.

Why several runs per process: a fresh fork's first run pays for its memory
(copy-on-write faults on every page of the template it writes to: the
Python objects its code paths touch, about 1 300 faults, 4-5 ms of kernel
time on this VM) and the process's exit (about 2 ms); the runs after it in
the same process fault about 130 times. What a run saves against a rig
built in a fresh process: copying and linking the firmware modules (about
0.1 s per run before), the imports and first-call costs.

    python -m rtod_tools.sweep.warm CMD_FD REPLY_FD     (started by Template)
"""
from __future__ import annotations

import gc
import os
import pickle
import resource
import struct
import subprocess
import sys
import threading
import time

from .point import empty_row, run_point

WARM_S = 0.2          # virtual seconds of the warm-up run in the template
RUNS_PER_CHILD = 12   # the most runs one forked process serves (runner.runs_per_child)
_base_scenario = None  # (base, source, its Scenario): the template's, built once (warm)
_warm_base: tuple = ()  # (base, source) the template warmed with: a task without "base" runs on it
_point_fn = None       # a point function other than run_point (a test's): runs in the template itself
_runs_per_child = 1    # this template's (warm)
_child = None          # the template's run process now serving (_Child), or None
_spent: list = []      # run processes that served their last run, not reaped yet (_Child)
_serve_fds: tuple = ()  # the template's own pipes to its worker (serve): a run process closes them
_HEADER = struct.Struct("<Q")


class TemplateError(RuntimeError):
    pass


# ---------------------------------------------------------------- framing
def _send(f, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    f.write(_HEADER.pack(len(data)) + data)
    f.flush()


def _recv(f):
    head = f.read(_HEADER.size)
    if len(head) < _HEADER.size:
        return None                     # the other end closed
    (n,) = _HEADER.unpack(head)
    data = f.read(n)
    if len(data) < n:
        return None
    return pickle.loads(data)


def _read_exact(fd: int, n: int) -> bytes | None:
    """n bytes from a raw fd, or None at its end: never more than asked (a
    reader that select()s on the fd must find the next message there, not
    in a buffer)."""
    parts, left = [], n
    while left:
        b = os.read(fd, left)
        if not b:
            return None
        parts.append(b)
        left -= len(b)
    return b"".join(parts)


def _recv_fd(fd: int):
    head = _read_exact(fd, _HEADER.size)
    if head is None:
        return None
    data = _read_exact(fd, _HEADER.unpack(head)[0])
    return None if data is None else pickle.loads(data)


def _with_base(task: dict) -> dict:
    """A task sent without its scenario data (the local executor's: every
    run of a sweep has the same) gets the template's."""
    if "base" in task or not _warm_base:
        return task
    return {**task, "base": _warm_base[0], "source": _warm_base[1]}


def _read_all(fd: int) -> bytes:
    chunks = []
    while True:
        b = os.read(fd, 1 << 16)
        if not b:
            return b"".join(chunks)
        chunks.append(b)


def _status_text(status: int) -> str:
    if os.WIFSIGNALED(status):
        import signal

        sig = os.WTERMSIG(status)
        try:
            name = signal.Signals(sig).name
        except ValueError:
            name = f"signal {sig}"
        return f"killed by {name}"
    return f"exit status {os.waitstatus_to_exitcode(status)}"


# ---------------------------------------------------------------- the template process
def warm(base: dict, source: str, runs_per_child: int = 1) -> dict:
    """Build and run one rig of the base scenario (imports, first calls),
    then preload the firmware copies such a rig loads, one set per run a
    run process serves. Returns what it preloaded (per run); a base that
    does not build preloads nothing (each run then loads its own modules and
    reports its own error)."""
    from rtod_emu import board
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    global _base_scenario, _runs_per_child, _warm_base
    t0 = time.perf_counter()
    before = board.loads.copy()
    _base_scenario = None
    _warm_base = (base, source)
    _runs_per_child = max(1, int(runs_per_child))
    try:
        scn = Scenario.from_dict(base, source)
        rig = LockstepRig(scn, trace=False)
        rig.run(duration_s=min(WARM_S, scn.duration_s))
    except Exception as e:  # noqa: BLE001 - the runs will say what is wrong with their own points
        return {"preloaded": {}, "runs_per_child": _runs_per_child, "warm_s": time.perf_counter() - t0,
                "startup_cpu_s": time.process_time(), "error": f"{type(e).__name__}: {e}"}
    # every run's overrides apply to this one (run_point), never given to a rig
    _base_scenario = (base, source, Scenario.from_dict(base, source))
    need = board.loads - before
    for (image, module_file), n in need.items():
        # + one set for the first run process's warm-up run (_prewarm)
        board.preload(image, module_file, n * (_runs_per_child + 1))
    # what is here now stays for every fork: out of the collector's sight, so
    # a run's collections do not write to (and copy) every page of it
    del rig
    gc.collect()
    gc.freeze()
    # the first run process, forked and warmed now, in the start-up: the
    # sweep's first runs do not wait for a fork and its first run's
    # copy-on-write faults (later run processes are forked as runs need them)
    global _child
    _end_child()
    _child = _Child(run_point, _runs_per_child, prewarm=True)
    return {"preloaded": {f"{i}{'' if m is None else ' (' + m + ')'}": n for (i, m), n in need.items()},
            "runs_per_child": _runs_per_child, "warm_s": time.perf_counter() - t0, "error": None,
            # this process's CPU so far (start, imports, the warm-up, the preloads)
            # and its first run process's warm-up: what runs do not pay
            "startup_cpu_s": time.process_time() + _child.prewarm_cpu_s}


def _pooled() -> int:
    from rtod_emu import board

    return board.preloaded()


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _usage() -> tuple[float, int]:
    """This process's CPU seconds and minor (copy-on-write) page faults."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime, r.ru_minflt


def _prewarm() -> None:
    """A short run of the template's scenario in a new run process, on the
    extra set of firmware copies the template preloaded for it: the pages
    a run writes to (the objects its code paths touch) become this
    process's own before its first real run, which then faults as little
    as a second run in a process does. A run after another in the same
    process is the run on a fresh rig (tools/tests/test_sweep_warm.py)."""
    if _base_scenario is None:
        return
    from rtod_tools.cosim import LockstepRig

    scn = _base_scenario[2].with_overrides()
    rig = LockstepRig(scn, trace=False)
    rig.run(duration_s=min(WARM_S, scn.duration_s))


def _child_main(cmd_fd: int, reply_fd: int, point_fn, runs: int, t_fork: float, prewarm: bool = False) -> None:
    """A run process: up to `runs` tasks from cmd_fd, a row each to reply_fd."""
    code = 0
    try:
        forked = time.perf_counter() - t_fork
        for fd in _serve_fds:      # the worker must see its template's pipes close with the template
            os.close(fd)
        with os.fdopen(cmd_fd, "rb") as cmd, os.fdopen(reply_fd, "wb") as reply:
            cpu_before, flt_before = 0.0, 0      # a fork starts with no CPU time or faults of its own
            if prewarm:
                _prewarm()
                cpu_before, flt_before = _usage()
                _send(reply, ("ready", cpu_before))     # the template waits for it: start-up, not a run's
            for i in range(runs):
                task = _recv(cmd)
                if task is None:
                    break
                t_got = time.perf_counter()
                task = _with_base(task)
                pooled = _pooled()
                if point_fn is run_point and _base_scenario and _base_scenario[:2] == (task["base"], task["source"]):
                    row = run_point(task, _base_scenario[2])
                else:
                    row = point_fn(task)
                row["fork_s"] = forked if i == 0 else 0.0
                row["pooled_modules"] = pooled - _pooled()       # firmware copies the run took from the template
                cpu, flt = _usage()
                row["proc_cpu_s"] = cpu - cpu_before             # this run's CPU in this process (the first: with the fork's)
                row["minflt"] = flt - flt_before                 # its copy-on-write (and new) page faults
                cpu_before, flt_before = cpu, flt
                # when the run process had it and when its row left, on the
                # machine's monotonic clock (every process's): the sweep's timeline
                row["t_run"] = (t_got, time.perf_counter())
                row["run_pid"], row["template_pid"] = os.getpid(), os.getppid()
                _send(reply, row)
                if row.get("error"):              # a failed run (a firmware crash ...) ends its process
                    break
    except BaseException:  # noqa: BLE001 - nothing may unwind into the template's loop
        code = 70
    finally:
        os._exit(code)


class _Child:
    """A forked run process and the template's ends of its pipes."""

    def __init__(self, point_fn=run_point, runs: int = 1, prewarm: bool = False):
        cmd_r, cmd_w = os.pipe()
        rep_r, rep_w = os.pipe()
        self.t_fork = time.perf_counter()
        pid = os.fork()
        if pid == 0:
            os.close(cmd_w)
            os.close(rep_r)
            _child_main(cmd_r, rep_w, point_fn, runs, self.t_fork, prewarm)
        os.close(cmd_r)
        os.close(rep_w)
        self.pid, self.left, self.cpu_reported = pid, runs, 0.0
        self._cmd = os.fdopen(cmd_w, "wb")
        self._reply = os.fdopen(rep_r, "rb")
        self.prewarm_cpu_s = 0.0
        if prewarm:
            try:
                ready = _recv(self._reply)
            except (OSError, pickle.UnpicklingError):
                ready = None
            if ready is None:           # it died warming up: the first run forks another
                self.end()
            else:
                self.prewarm_cpu_s = self.cpu_reported = ready[1]

    def run(self, task: dict) -> dict:
        """The task's row, or (the process died on it) a RunDied row."""
        t0 = time.perf_counter()
        try:
            _send(self._cmd, task)
            row = _recv(self._reply)
        except (BrokenPipeError, OSError):
            row = None
        self.left -= 1
        if row is not None:
            self.cpu_reported += row.get("proc_cpu_s", 0.0)
            if row.get("error"):
                self.end()
            return row
        status, ru = self.end()
        row = empty_row(task)
        row["error"] = f"RunDied: the run's process ended without a result ({_status_text(status)})"
        row["wall_time_s"] = round(time.perf_counter() - t0, 4)
        row["proc_cpu_s"] = max(0.0, ru.ru_utime + ru.ru_stime - self.cpu_reported)
        return row

    def close_pipes(self) -> None:
        for f in (self._cmd, self._reply):
            try:
                f.close()
            except OSError:
                pass

    def exited(self) -> bool:
        """Whether the process has ended (then end() does not wait)."""
        if self.pid is None:
            return True
        pid, status, ru = os.wait4(self.pid, os.WNOHANG)
        if pid == 0:
            return False
        self.pid, self._ended = None, (status, ru)
        return True

    def end(self):
        """Close the pipes, reap the process: (status, rusage); idempotent."""
        if self.pid is None:
            return self._ended
        self.close_pipes()
        _, status, ru = os.wait4(self.pid, 0)
        self.pid = None
        self._ended = (status, ru)
        return self._ended


def _end_child() -> None:
    """End the current run process and reap every spent one (their CPU is
    in RUSAGE_CHILDREN from then on)."""
    global _child
    if _child is not None:
        _child.end()
        _child = None
    while _spent:
        _spent.pop().end()


def _reap_spent() -> None:
    """Reap the spent run processes that have exited (never waits)."""
    for c in list(_spent):
        if c.exited():
            _spent.remove(c)


def run_forked(task: dict) -> dict:
    """One run in this template's current run process (forked when there is
    none, or the last one served its runs or failed). A process that served
    its last run is not waited for here: it exits while its row goes back
    (its exit, ~2 ms, is not on the way of the sweep's last row) and is
    reaped later."""
    global _child
    if _child is None or _child.pid is None or _child.left <= 0:
        if _child is not None and _child.pid is not None:
            _spent.append(_child)
        _child = None
        _reap_spent()
        _child = _Child(run_point, _runs_per_child)
    row = _child.run(task)
    if _child.left <= 0 and _child.pid is not None:
        _child.close_pipes()            # it has no more runs to wait for: it exits now
        _spent.append(_child)
        _child = None
    return row


def fork_run(task: dict, point_fn=run_point) -> dict:
    """One run in a forked process of its own: its row, with the process's
    CPU time (`proc_cpu_s`) and the fork's own cost (`fork_s`)."""
    child = _Child(point_fn, 1)
    try:
        return child.run(task)
    finally:
        child.end()


def serve(cmd_fd: int, reply_fd: int) -> int:
    """The template's loop: ("warm", base, source, runs_per_child) once, then
    ("runs", tasks) per batch, until the worker closes the pipe. ("fn",
    pickled function): the runs after it call that function here, in this
    process, instead of forking (a test's point function, as a Dask worker
    runs one in itself)."""
    global _serve_fds, _point_fn
    _serve_fds = (cmd_fd, reply_fd)
    try:
        with os.fdopen(cmd_fd, "rb") as cmd, os.fdopen(reply_fd, "wb") as reply:
            while True:
                msg = _recv(cmd)
                if msg is None:
                    return 0
                op = msg[0]
                if op == "warm":
                    _send(reply, ("warm", warm(*msg[1:])))
                elif op == "runs":                 # a batch: one message each way
                    if _point_fn is not None:
                        _send(reply, ("rows", [_point_fn(_with_base(task)) for task in msg[1]]))
                    else:
                        _send(reply, ("rows", [run_forked(task) for task in msg[1]]))
                elif op == "fn":
                    _point_fn = pickle.loads(msg[1])
                    _send(reply, ("fn", None))
                elif op == "cpu":                  # this process and its run processes, CPU seconds
                    _end_child()                   # (a living process's CPU is not in children_*)
                    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
                    _send(reply, ("cpu", me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime))   # (us, not os.times()'s 10 ms)
                else:
                    _send(reply, ("error", f"unknown request {op!r}"))
    finally:
        _end_child()


# ---------------------------------------------------------------- the worker's side
class Template:
    """A template process for one (scenario data, source) on this worker.
    `wait=False`: the warm-up is asked for, not waited for (its reply is the
    first `take()`; the local executor starts every worker's at once)."""

    def __init__(self, base: dict, source: str, runs_per_child: int = 1, wait: bool = True):
        cmd_r, cmd_w = os.pipe()
        rep_r, rep_w = os.pipe()
        try:
            # a process of its own, not a fork of the worker: a Dask worker has
            # threads, and a fork copies their locks in whatever state they are
            self.proc = subprocess.Popen([sys.executable, "-m", "rtod_tools.sweep.warm", str(cmd_r), str(rep_w)],
                                         pass_fds=(cmd_r, rep_w), stdin=subprocess.DEVNULL,
                                         stdout=subprocess.DEVNULL, close_fds=True)
        finally:
            os.close(cmd_r)
            os.close(rep_w)
        self._cmd = os.fdopen(cmd_w, "wb")
        self._reply = rep_r                 # read raw (_recv_fd): nothing read ahead of a select()
        self._lock = threading.Lock()
        self.info = None
        if wait:
            self.info = self._ask(("warm", base, source, runs_per_child))
        else:
            self.post(("warm", base, source, runs_per_child))

    def fileno(self) -> int:
        return self._reply

    def post(self, msg) -> bool:
        """Send a request without waiting for its reply; False if the process is gone."""
        try:
            _send(self._cmd, msg)
            return True
        except (BrokenPipeError, OSError, ValueError):
            return False

    def take(self):
        """The next reply (in the order of the requests), or None: the process ended."""
        try:
            return _recv_fd(self._reply)
        except (OSError, EOFError, pickle.UnpicklingError):
            return None

    def _ask(self, msg):
        with self._lock:
            got = self.take() if self.post(msg) else None
        if got is None:
            code = self.proc.poll()
            raise TemplateError(f"the sweep's template process died ({'running' if code is None else code})")
        return got[1]

    def run(self, task: dict) -> dict:
        return self._ask(("runs", [task]))[0]

    def run_many(self, tasks: list[dict]) -> list[dict]:
        return self._ask(("runs", tasks))

    def cpu_s(self) -> float:
        return self._ask(("cpu",))

    def close(self) -> None:
        try:
            self._cmd.close()
        except OSError:
            pass
        if self._reply is not None:
            os.close(self._reply)
            self._reply = None
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


# this process's templates, newest last; a worker keeps a few scenarios warm
KEEP = 2
_templates: dict[tuple, Template] = {}
_templates_lock = threading.Lock()


def template_key(task: dict) -> tuple:
    """One template per sweep (task["sweep"]) and scenario data: a worker
    that outlives a sweep does not run the next one on modules loaded (and
    checked against the sources) before it."""
    if task.get("sweep"):                # every run of a sweep has the same scenario data
        return ("sweep", task["sweep"])
    from .spec import _digest

    return ("scenario", _digest(task["base"]), task["source"])


def template_for(task: dict) -> Template:
    key = template_key(task)
    with _templates_lock:
        t = _templates.pop(key, None)
        if t is not None and t.proc.poll() is not None:
            t.close()
            t = None
        if t is None:
            t = Template(task["base"], task["source"], task.get("runs_per_child", 1))
        _templates[key] = t
        while len(_templates) > KEEP:
            _templates.pop(next(iter(_templates))).close()
        return t


def close_templates() -> None:
    with _templates_lock:
        while _templates:
            _templates.popitem()[1].close()


def warm_worker(task: dict) -> dict:
    """Start (or keep) this worker's template for the task's scenario: what
    a sweep asks every worker before its first run."""
    return template_for(task).info


def templates_cpu_s() -> float:
    """CPU seconds of this process's templates and the runs they forked."""
    with _templates_lock:
        ts = list(_templates.values())
    return sum(t.cpu_s() for t in ts)


def run_batch(tasks: list[dict], point_fn=None) -> list[dict]:
    """A Dask task: several runs, one after another. The default point runs
    forked from this worker's template; another `point_fn` (a test's) runs
    here in the worker, as it is."""
    if point_fn is not None and point_fn is not run_point:
        return [point_fn(t) for t in tasks]
    out = []
    i = 0
    while i < len(tasks):               # a batch is one sweep's: one template, as a rule
        key = template_key(tasks[i])
        j = i + 1
        while j < len(tasks) and template_key(tasks[j]) == key:
            j += 1
        try:
            out += template_for(tasks[i]).run_many(tasks[i:j])
        except TemplateError as e:
            for task in tasks[i:j]:
                row = empty_row(task)
                row["error"] = str(e)
                out.append(row)
        i = j
    return out


def _main(argv) -> int:
    try:
        return serve(int(argv[1]), int(argv[2]))
    except (BrokenPipeError, KeyboardInterrupt):
        # the worker went away (ended, or Ctrl-C reached the whole process
        # group): nothing to tell, and nobody to tell it to
        sys.stderr.flush()
        os._exit(0)


if __name__ == "__main__":
    sys.exit(_main(sys.argv))
