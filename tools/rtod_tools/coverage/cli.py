"""`rtod coverage ...`: firmware coverage and mutation score from the rig's tests.

    rtod coverage build                 the gcov build of every native module (build/coverage)
    rtod coverage run [-- PYTEST ARGS]  the suite on it, then `report` (make coverage)
    rtod coverage report                reports + test map from the last run's counts
    rtod coverage summary               the per-unit figures of the last report
    rtod coverage tests-for WHAT        the tests that ran a function, file or file:line
    rtod coverage demo [-- DEMO ARGS]   what one scenario exercises (`rtod demo` on the gcov build)
    rtod coverage mutate [UNIT ...]     mutation score of the firmware units (make mutate)

Folders (default under the tree): counts in build/coverage-data, reports in
out/coverage. tools/rtod_tools/coverage/README.md tells how it works.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from .folders import dirs, load_map, tree

# the suite as `make test` runs it first, minus the tests of the normal
# build's stale-module guard (they copy the tree and expect build/native)
DEFAULT_PYTEST = ["-n", "2", "--deselect", "emu/tests/test_native_guard.py"]


def coverage_env(**extra) -> dict:
    env = dict(os.environ, RTOD_COVERAGE="1")
    env.update(extra)
    return env


def build(t: Path) -> float:
    """Configure (once) and build every target of build/coverage."""
    t0 = time.perf_counter()
    os.environ["RTOD_COVERAGE"] = "1"
    from rtod_link import build_log, native

    problem = native.tool_problem()
    if problem:
        raise SystemExit(f"rtod coverage build: cannot build here: {problem}")
    bdir = native.native_build_dir(t)
    # every module of the tree (the listed sketches are not part of `all`)
    log = native.build_log_path(bdir, "all")
    with native.build_lock(bdir):
        try:
            native.configure_build(t, bdir)   # once: build/coverage with RTOD_COVERAGE=ON
        except native.FirmwareBuildError as e:
            raise SystemExit(f"rtod coverage build: {e}") from None
        rc, out = build_log.run(["cmake", "--build", str(bdir)], t, log, "coverage build")
    if rc != 0:
        raise SystemExit(f"rtod coverage build: {build_log.failure_message(out, log)}")
    return time.perf_counter() - t0


def _fresh(data: Path) -> None:
    if data.exists():
        shutil.rmtree(data)
    data.mkdir(parents=True)


def cmd_build(args) -> int:
    dt = build(tree())
    print(f"rtod coverage: build/coverage up to date ({dt:.1f} s)")
    return 0


def cmd_run(args) -> int:
    t, data, out = dirs(args)
    dt_build = 0.0 if args.no_build else build(t)
    _fresh(data)
    extra = list(args.pytest_args or [])
    if extra and extra[0] == "--":
        extra = extra[1:]
    cmd = [sys.executable, "-m", "pytest", "-p", "rtod_tools.coverage.pytest_plugin", "-q",
           *(extra or DEFAULT_PYTEST)]
    print("rtod coverage:", " ".join(cmd), flush=True)
    t0 = time.perf_counter()
    rc = subprocess.run(cmd, cwd=t, env=coverage_env(RTOD_COVERAGE_DATA=str(data))).returncode
    dt_tests = time.perf_counter() - t0
    t1 = time.perf_counter()
    _report(t, data, out, args.jobs, not args.no_map)
    print(f"rtod coverage: build {dt_build:.0f} s, tests {dt_tests:.0f} s, report {time.perf_counter() - t1:.0f} s"
          f" (pytest exit {rc})")
    return rc


def _report(t: Path, data: Path, out: Path, jobs: int, with_map: bool = True) -> None:
    from .report import report

    made = report(data, t, out, jobs=jobs, with_map=with_map)
    for name in ("firmware", "emu"):
        print(f"\n{name} coverage ({made[name] / 'index.html'}):")
        print((made[name] / "units.txt").read_text(), end="")
    if "map" in made:
        print(f"\ntest map: {made['map']}  (rtod coverage tests-for 'MaxHits::push')")


def cmd_report(args) -> int:
    t, data, out = dirs(args)
    if not (data / "tests").is_dir():
        raise SystemExit(f"rtod coverage report: no counts in {data} (run `rtod coverage run` first)")
    _report(t, data, out, args.jobs, not args.no_map)
    return 0


def cmd_summary(args) -> int:
    _, _, out = dirs(args)
    for name in ("firmware", "emu"):
        f = out / name / "units.txt"
        if not f.is_file():
            raise SystemExit(f"rtod coverage summary: {f} missing (run `rtod coverage run` first)")
        print(f"{name} coverage:")
        print(f.read_text())
    return 0


def who_ran(m: dict, what: str) -> tuple[list[str], list[int]]:
    """(what matched, test indices) for `file:line`, `file` or a function name."""
    files = m["lines"]
    if ":" in what and what.rsplit(":", 1)[1].isdigit():
        f, line = what.rsplit(":", 1)
        hits = [k for k in files if k == f or k.endswith("/" + f)]
        idx = sorted({i for k in hits for i in files[k].get(line, [])})
        return [f"{k}:{line}" for k in hits], idx
    hits = [k for k in files if k == what or k.endswith("/" + what)]
    if hits:
        return hits, sorted({i for k in hits for ids in files[k].values() for i in ids})
    matched, idx = [], set()
    for f, fns in m["functions"].items():
        for name, rec in fns.items():
            base = name.split("(")[0]
            if what == base or base.endswith("::" + what) or what == name:
                matched.append(f"{name}  ({f}:{rec['lines'][0]}-{rec['lines'][1]})")
                idx.update(rec["tests"])
    return matched, sorted(idx)


def cmd_tests_for(args) -> int:
    _, _, out = dirs(args)
    m = load_map(out)
    matched, idx = who_ran(m, args.what)
    if not matched:
        print(f"nothing in the map matches {args.what!r} (a function such as MaxHits::push, "
              "a file such as romeo_ble/maxhits.cpp, or file:line)", file=sys.stderr)
        return 1
    for w in matched:
        print(f"# {w}")
    tests = [m["tests"][i] for i in idx]
    for rec in sorted(tests, key=lambda r: r["nodeid"]):
        print(rec["nodeid"] if args.quiet else f"{rec['nodeid']}  ({rec['duration_s']:.2f} s, {rec['outcome']})")
    print(f"# {len(tests)} tests", file=sys.stderr)
    return 0


def cmd_demo(args) -> int:
    t = tree()
    out = Path(args.out).resolve() if args.out else t / "out" / "coverage-demo"
    data = out / "counts"
    extra = list(args.demo_args or [])
    if extra and extra[0] == "--":
        extra = extra[1:]
    build(t)
    _fresh(data)
    from .pytest_plugin import nodeid_key

    name = "rtod demo " + " ".join(extra)
    key = nodeid_key(name)
    (data / "tests").mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "rtod_tools.cli", "demo", *extra]
    t0 = time.perf_counter()
    rc = subprocess.run(cmd, cwd=t, env=coverage_env(GCOV_PREFIX=str(data / "tests" / key))).returncode
    rec = {"key": key, "nodeid": name, "duration_s": round(time.perf_counter() - t0, 3),
           "outcome": "passed" if rc == 0 else "failed"}
    (data / "tests" / "index-demo.jsonl").write_text(json.dumps(rec) + "\n")
    _report(t, data, out, args.jobs)
    return rc


def add_arguments(sub) -> None:
    p = sub.add_parser("coverage", help="firmware coverage and mutation score from the rig's tests",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    cs = p.add_subparsers(dest="coverage_command", metavar="ACTION")

    def common(q):
        q.add_argument("--data", help="counts folder (default build/coverage-data)")
        q.add_argument("--out", help="report folder (default out/coverage)")
        q.add_argument("--jobs", type=int, default=2, help="parallel gcov/gcovr jobs (default 2)")

    q = cs.add_parser("build", help="the gcov build of every native module (build/coverage)")
    q.set_defaults(func=cmd_build)
    q = cs.add_parser("run", help="the suite on the gcov build, then the reports (make coverage)")
    common(q)
    q.add_argument("--no-map", action="store_true", help="skip the per-test map (reports only)")
    q.add_argument("--no-build", action="store_true",
                   help="do not build the gcov board modules first (for tests that build their own, e.g. "
                        "firmware/tests' unit tests: the short CI run)")
    q.add_argument("pytest_args", nargs=argparse.REMAINDER,
                   help=f"pytest arguments after -- (default: {' '.join(DEFAULT_PYTEST)})")
    q.set_defaults(func=cmd_run)
    q = cs.add_parser("report", help="reports and test map from the last run's counts")
    common(q)
    q.add_argument("--no-map", action="store_true", help="skip the per-test map")
    q.set_defaults(func=cmd_report)
    q = cs.add_parser("summary", help="per-unit line and branch figures of the last report")
    common(q)
    q.set_defaults(func=cmd_summary)
    q = cs.add_parser("tests-for", help="the tests that ran a function, a file or file:line")
    common(q)
    q.add_argument("what", help="e.g. MaxHits::push, romeo_ble/maxhits.cpp, romeo_ble/maxhits.cpp:17")
    q.add_argument("-q", "--quiet", action="store_true", help="node ids only (to pass to pytest)")
    q.set_defaults(func=cmd_tests_for)
    q = cs.add_parser("demo", help="what one scenario exercises: `rtod demo` on the gcov build")
    q.add_argument("--out", help="report folder (default out/coverage-demo)")
    q.add_argument("--jobs", type=int, default=2)
    q.add_argument("demo_args", nargs=argparse.REMAINDER, help="`rtod demo` arguments after --")
    q.set_defaults(func=cmd_demo)
    from .mutate import add_arguments as mutate_arguments

    mutate_arguments(cs, common)


register = add_arguments
