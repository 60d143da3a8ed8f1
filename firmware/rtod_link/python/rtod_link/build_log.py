"""Running a native build so that it talks while it works and its errors come first.

A CMake/Ninja build of a board module prints tens of lines per step; the
compiler's message is somewhere in the middle and the cold build of a
board's core is silent for half a minute when captured. Here:

* `run` writes the whole output to a log file and prints progress lines to
  stderr as the build goes: what finished (`[k/n] <step>`) and the seconds
  since the start, at most one a second, and a "still building" line after
  10 s without one (a long compile).
* `first_error` finds the first error in a build's output: the compiler's
  `file:line:col: error: message` (also `fatal error`), a linker's
  `file:line: undefined reference ...`, a `CMake Error at file:line`, else
  the first line that says error.
* `failure_message` is what a failed build reports: that first error as the
  first line, then the path of the full log.

Used by rtod_link.native (stale-guard rebuilds), rtod_emu.native (`rtod
sketch build/run`, firmware variants), `rtod coverage build` and
tools/setup.sh (run as a script: `--tee` for the progress of pip's build,
then the first error of its log).
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

__all__ = ["Progress", "run", "tee", "first_error", "failure_message"]

# gcc/clang: "/abs/sketch.ino:2:3: error: 'x' was not declared in this scope"
_COMPILER = re.compile(r"^(?P<loc>[^\s:][^:]*:\d+(?::\d+)?): (?:fatal )?error: (?P<msg>.+)$")
# ld: "/abs/sketch.ino:3: undefined reference to `foo()'" (after an "in function" line)
_LINKER = re.compile(r"^(?P<loc>[^\s:][^:]*:\d+): (?P<msg>(?:undefined reference|multiple definition) .+)$")
_CMAKE = re.compile(r"^CMake Error at (?P<loc>\S+:\d+)")
# Ninja "[3/17] Building CXX object ...", make "[ 45%] Building CXX object ..."
_STEP = re.compile(r"^\[\s*(?P<k>\d+)(?:/(?P<n>\d+)|%)\] (?P<what>.+)$")
_OBJECT = re.compile(r"^Building (?:CXX|C) object CMakeFiles/(?P<target>[^/]+)\.dir/(?P<src>.+)\.o$")
_HEARTBEAT_S = 10.0


def first_error(text: str) -> str | None:
    """The first error of a build's output as `file:line: message`, or the
    first line that says error, or None."""
    lines = text.splitlines()
    for ln in lines:
        m = _COMPILER.match(ln.strip())
        if m:
            return f"{m['loc']}: error: {m['msg']}"
    for ln in lines:
        m = _LINKER.match(ln.strip())
        if m:
            return f"{m['loc']}: {m['msg']}"
    for i, ln in enumerate(lines):
        m = _CMAKE.match(ln.strip())
        if m:
            msg = next((x.strip() for x in lines[i + 1:] if x.strip()), "")
            return f"{m['loc']}: CMake Error: {msg}"
    for ln in lines:
        s = ln.strip()
        if re.search(r"\berror\b", s, re.I) and not s.startswith(("FAILED:", "ninja: build stopped")):
            return s
    return None


def failure_message(output: str, log: Path | str, what: str = "the build") -> str:
    """First line: the first error (or, without one, the last line of the
    output); second line: where the full log is."""
    first = first_error(output)
    if first is None:
        tail = [x.strip() for x in output.splitlines() if x.strip()]
        first = f"{what} failed: {tail[-1] if tail else 'no output'}"
    return f"{first}\nfull build log: {log}"


def _short(what: str) -> str:
    m = _OBJECT.match(what)
    if m:
        return f"{m['target']}: {m['src'].rsplit('/', 1)[-1]}"
    if what.startswith("Linking "):   # "Linking CXX shared module _romeo_ble.cpython-311-....so"
        return "linking " + what.rsplit(" ", 1)[-1].rsplit("/", 1)[-1].split(".", 1)[0]
    return what


class Progress:
    """Progress lines `rtod: <label>: [k/n] <step>, <t> s` to stderr for the
    lines of a build's output fed to it: the first step, then at most one
    every min_interval_s, the last step always, and a "still building" line
    after 10 s without one. Used as a context manager (the heartbeat runs inside it)."""

    def __init__(self, label: str, quiet: bool = False, min_interval_s: float = 1.0,
                 heartbeat_s: float = _HEARTBEAT_S):
        self.label, self.quiet, self.min_interval_s, self.heartbeat_s = label, quiet, min_interval_s, heartbeat_s
        self.t0 = self.last = time.perf_counter()   # last: the last line printed
        self.printed_any = False
        self.step = ""
        self._lock = threading.Lock()
        self._done = threading.Event()

    def say(self, text: str) -> None:
        with self._lock:
            self.last = time.perf_counter()
            self.printed_any = True
            print(f"rtod: {self.label}: {text}, {self.last - self.t0:.1f} s", file=sys.stderr, flush=True)

    def feed(self, line: str) -> None:
        m = _STEP.match(line.strip())
        if not m:
            return
        self.step = _short(m["what"])
        last = m["n"] is not None and m["k"] == m["n"]
        due = not self.printed_any or time.perf_counter() - self.last >= self.min_interval_s
        if not self.quiet and (last or due):
            self.say(f"[{m['k']}{'/' + m['n'] if m['n'] else '%'}] {self.step}")

    def _heartbeat(self) -> None:
        while not self._done.wait(min(1.0, self.heartbeat_s / 4)):
            if time.perf_counter() - self.last >= self.heartbeat_s:
                self.say(f"still building (last done: {self.step or 'configure'})")

    def __enter__(self) -> "Progress":
        if not self.quiet:
            threading.Thread(target=self._heartbeat, daemon=True).start()
        return self

    def __exit__(self, *exc) -> None:
        self._done.set()


def run(cmd: list[str], cwd: Path | str, log: Path | str, label: str, env: dict | None = None,
        quiet: bool = False, heartbeat_s: float = _HEARTBEAT_S) -> tuple[int, str]:
    """Run a build command: its output (stdout and stderr) into `log`,
    progress lines to stderr as it goes (Progress, unless quiet). Returns
    (exit status, the whole output)."""
    log = Path(log)
    log.parent.mkdir(parents=True, exist_ok=True)
    out: list[str] = []
    full_env = dict(os.environ if env is None else env)
    full_env.setdefault("NINJA_STATUS", "[%f/%t] ")   # finished/total: a line when a step ends
    with open(log, "w") as f, Progress(label, quiet, heartbeat_s=heartbeat_s) as progress:
        f.write(f"$ {' '.join(cmd)}\n")
        p = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             errors="replace", env=full_env)
        try:
            for line in p.stdout:
                f.write(line)
                out.append(line)
                progress.feed(line)
            rc = p.wait()
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    return rc, "".join(out)


def tee(stream, log: Path | str, label: str) -> None:
    """Copy a build's output from `stream` into `log`, with progress lines
    (`... | python build_log.py --tee LOG --label LABEL`: tools/setup.sh)."""
    with open(log, "w") as f, Progress(label) as progress:
        for line in stream:
            f.write(line)
            f.flush()
            progress.feed(line)


def main(argv: list[str] | None = None) -> int:
    """`python build_log.py LOG`: print the first error of a build log, then
    the log's path; `python build_log.py --tee LOG --label LABEL`: copy stdin
    into LOG with progress lines (tools/setup.sh runs pip's build through it).
    Stdlib only: it runs before the rig is installed."""
    import argparse

    ap = argparse.ArgumentParser(prog="build_log.py", description=main.__doc__.split("\n")[0])
    ap.add_argument("log")
    ap.add_argument("--tee", action="store_true", help="copy stdin into LOG with progress lines")
    ap.add_argument("--label", default="build")
    a = ap.parse_args(argv)
    if a.tee:
        tee(sys.stdin, a.log, a.label)
        return 0
    try:
        text = Path(a.log).read_text(errors="replace")
    except OSError as e:
        print(f"build_log.py: {e}", file=sys.stderr)
        return 2
    print(failure_message(text, a.log))
    return 0


if __name__ == "__main__":
    sys.exit(main())
