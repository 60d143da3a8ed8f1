#!/usr/bin/env python3
"""What an `rtod` process costs to start: the CPU (user + sys) of short
command lines with two versions of `rtod_tools/cli.py` side by side
(docs/ci.md, "What an rtod process costs").

    python3 tools/bench/bench_cli_start.py [--old REF] [--repeats N] [--pytest-repeats N] [--json FILE]

`--old` is a git ref whose cli.py is compared with the working tree's
(default main). Every process runs `python -m rtod_tools.cli ...` (or
pytest, whose rtod processes do) with `rtod_tools.cli` taken from a copy of
the one or the other file, the rest of the tree the same: a small
sitecustomize on PYTHONPATH redirects that one module, in both arms alike.
The arms alternate, N runs each; a process's CPU is its rusage from wait4
(its children's included, as /usr/bin/time). Prints per command line the
median and mean CPU per arm and new/old, then the same for
`pytest tools/tests/test_bad_inputs.py -p no:cacheprovider` (its ~50 rtod
processes) unless --pytest-repeats 0.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
from benchinfo import machine_line  # noqa: E402

_REDIRECT = '''\
import os, sys
from importlib.machinery import ModuleSpec, SourceFileLoader   # importlib.util costs ~20 ms


class _BenchCli:
    """rtod_tools.cli from the file in RTOD_BENCH_CLI (tools/bench/bench_cli_start.py)."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        if name == "rtod_tools.cli":
            path = os.environ["RTOD_BENCH_CLI"]
            return ModuleSpec(name, SourceFileLoader(name, path), origin=path)
        return None


sys.meta_path.insert(0, _BenchCli)
'''


def cpu_of(cmd: list[str], env: dict, cwd: Path) -> tuple[float, int]:
    """user + sys seconds of one process and its children, and its exit code."""
    p = subprocess.Popen(cmd, env=env, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    _, status, ru = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    return ru.ru_utime + ru.ru_stime, p.returncode


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old", default="main", help="git ref of the cli.py to compare with (default main)")
    ap.add_argument("--repeats", type=int, default=10, help="runs of each command line per arm (default 10)")
    ap.add_argument("--pytest-repeats", type=int, default=2,
                    help="runs of test_bad_inputs.py per arm (default 2; 0: none)")
    ap.add_argument("--json", type=Path, help="write the figures here too")
    a = ap.parse_args()

    work = Path(tempfile.mkdtemp(prefix="bench_cli_start_"))
    (work / "site").mkdir()
    (work / "site" / "sitecustomize.py").write_text(_REDIRECT)
    old = work / "cli_old.py"
    old.write_text(subprocess.run(["git", "-C", str(ROOT), "show", f"{a.old}:tools/rtod_tools/cli.py"],
                                  capture_output=True, text=True, check=True).stdout)
    new = work / "cli_new.py"
    new.write_text((ROOT / "tools/rtod_tools/cli.py").read_text())
    arms = {"old": old, "new": new}
    base = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(work / "site"),
                                                                      os.environ.get("PYTHONPATH")])))
    rtod = [sys.executable, "-m", "rtod_tools.cli"]
    lines = {
        "rtod --version": ["--version"],
        "rtod sketch --help": ["sketch", "--help"],
        "rtod trace --help": ["trace", "--help"],
        "rtod host --duration -1 (bad input, exit 2)": ["host", "--duration", "-1"],
        "rtod demo --duration 1 --json": ["demo", "--duration", "1", "--json", "--out", str(work / "demo")],
    }
    runs = {what: (a.repeats, [*rtod, *args]) for what, args in lines.items()}
    if a.pytest_repeats:
        runs["pytest tools/tests/test_bad_inputs.py"] = (
            a.pytest_repeats, [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                               str(ROOT / "tools/tests/test_bad_inputs.py")])
    print(f"machine: {machine_line()}")
    print(f"load average before: {os.getloadavg()}")
    print(f"old: {a.old}:tools/rtod_tools/cli.py; new: the working tree's; {' '.join(rtod)} ...")
    figures = {}
    for what, (n, cmd) in runs.items():
        cpu = {"old": [], "new": []}
        for _ in range(n):
            for arm, path in arms.items():
                s, rc = cpu_of(cmd, dict(base, RTOD_BENCH_CLI=str(path)), work)
                cpu[arm].append(s)
        med = {arm: statistics.median(v) for arm, v in cpu.items()}
        mean = {arm: statistics.fmean(v) for arm, v in cpu.items()}
        figures[what] = {"runs": n, "exit_code": rc, "cpu_s": cpu, "median_s": med, "mean_s": mean}
        print(f"{what}: {n} runs each (exit {rc}); CPU median old {med['old']:.3f} s, new {med['new']:.3f} s "
              f"(new/old {med['new'] / med['old']:.2f}); mean old {mean['old']:.3f} s, new {mean['new']:.3f} s")
    print(f"load average after: {os.getloadavg()}")
    if a.json:
        a.json.write_text(json.dumps({"machine": machine_line(), "old": a.old, "figures": figures}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
