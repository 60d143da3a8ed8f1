#!/usr/bin/env python3
"""What a native build costs a developer: `rtod sketch build` from a fresh
checkout, an uncached and a cached sketch, setup's build of every module and
the stale guard's rebuild after a firmware edit (docs/benchmarks.md).

    python3 tools/bench/bench_sketch_build.py [--quick] [--json FILE] [--keep]

Runs on a scratch copy of the tree (its tracked and new files, an empty
build folder: a fresh checkout), each step as its own process, as a user
types it (wall time includes Python's start-up):

1. the first `rtod sketch build` (ROMEO) with nothing built: the ROMEO core
   compiled into its library, then the sketch;
2. a second, uncached sketch (ROMEO): the sketch only;
3. the same sketch again: cached (nothing to build);
4. the first HUZZAH32 sketch: the HUZZAH32 core, then the sketch;
then, unless --quick:
5. every module of the tree (`cmake --build` of the folder: what setup's pip
   install compiles, build/native being setup's build folder too);
6. a new sketch after that (the first sketch build after `make setup`);
7. the stale guard's rebuild of romeo_ble after an edit of its config.h.
The load average is printed before and after (the machine may be shared).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
from benchinfo import machine_line  # noqa: E402

SKETCH = """// a small sketch: the pins, Serial and millis()
const uint8_t LED = 13;
uint32_t last = 0;
void setup() {{ pinMode(LED, OUTPUT); Serial.begin(9600); Serial.println("{name}"); }}
void loop() {{
  if (millis() - last >= {period}) {{ last = millis(); digitalWrite(LED, !digitalRead(LED)); Serial.println(last); }}
}}
"""


def loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def sketch(root: Path, name: str, period: int) -> Path:
    d = root / name
    d.mkdir(parents=True)
    (d / f"{name}.ino").write_text(SKETCH.format(name=name, period=period))
    return d


def timed(cmd: list[str], tree: Path) -> tuple[float, subprocess.CompletedProcess]:
    env = dict(os.environ, RTOD_REPO=str(tree), PYTHONDONTWRITEBYTECODE="1")
    for k in ("RTOD_NATIVE_DIR", "RTOD_COVERAGE", "RTOD_STALE_FIRMWARE"):
        env.pop(k, None)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"bench_sketch_build: `{' '.join(cmd)}` failed ({r.returncode}):\n{r.stderr[-3000:]}")
    return dt, r


def sketch_build(tree: Path, folder: Path, board: str) -> dict:
    dt, r = timed([sys.executable, "-m", "rtod_tools.cli", "sketch", "build", str(folder), "--board", board,
                   "--json"], tree)
    out = json.loads(r.stdout)
    return {"wall_s": round(dt, 2), "build_s": out["build_s"], "rebuilt": out["rebuilt"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="steps 1-4 only (no build of every module)")
    ap.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    ap.add_argument("--keep", action="store_true", help="keep the scratch tree (its path is printed)")
    a = ap.parse_args(argv)

    sys.path.insert(0, str(ROOT / "tools"))
    from rtod_tools.coverage.mutate import copy_tree

    print(f"machine: {machine_line()}")
    print(f"load average before: {loadavg()}")
    scratch = Path(tempfile.mkdtemp(prefix="rtod-bench-build-"))
    tree, sketches = scratch / "tree", scratch / "sketches"
    tree.mkdir()
    copy_tree(ROOT, tree)
    rows: list[tuple[str, dict]] = []

    def row(what: str, fig: dict) -> None:
        rows.append((what, fig))
        print(f"  {what:58s} {fig['wall_s']:7.2f} s wall" +
              (f"  (build {fig['build_s']:.2f} s{'' if fig.get('rebuilt', True) else ', cached'})"
               if "build_s" in fig else ""), flush=True)

    try:
        row("1. first sketch build, fresh checkout (ROMEO core + sketch)",
            sketch_build(tree, sketch(sketches, "first", 500), "romeo"))
        second = sketch(sketches, "second", 250)
        row("2. uncached sketch (ROMEO)", sketch_build(tree, second, "romeo"))
        row("3. the same sketch again (cached)", sketch_build(tree, second, "romeo"))
        row("4. first HUZZAH32 sketch (HUZZAH32 core + sketch)",
            sketch_build(tree, sketch(sketches, "third", 100), "huzzah32"))
        if not a.quick:
            dt, _ = timed(["cmake", "--build", str(tree / "build" / "native")], tree)
            row("5. every module of the tree (setup's build)", {"wall_s": round(dt, 2)})
            row("6. a new sketch after setup (ROMEO)", sketch_build(tree, sketch(sketches, "fourth", 50), "romeo"))
            cfg = tree / "firmware" / "romeo_ble" / "config.h"
            cfg.write_text(cfg.read_text() + "\n// an edit\n")
            dt, r = timed([sys.executable, "-m", "rtod_emu.native", "romeo_ble"], tree)
            if "rtod: rebuilt firmware image romeo_ble (sketch/config.h)" not in r.stderr:
                raise SystemExit(f"bench_sketch_build: the edit was not rebuilt:\n{r.stderr[-2000:]}")
            row("7. stale-guard rebuild of romeo_ble after a config.h edit", {"wall_s": round(dt, 2)})
    finally:
        print(f"load average after: {loadavg()}")
        if a.keep:
            print(f"scratch tree kept: {scratch}")
        else:
            shutil.rmtree(scratch, ignore_errors=True)
    if a.json:
        Path(a.json).write_text(json.dumps({"machine": machine_line(), "rows": dict(rows)}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
