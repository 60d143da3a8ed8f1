#!/usr/bin/env python3
"""Each run's instruction count in a bench_sweep spec (callgrind), and the
2-worker schedule those counts give: a check of a sweep's balance that does
not move with the machine's load (bench_sweep.py's wall and CPU figures do).

The spec's runs one after the other in one process, each on a rig of its own
(`run_point`, as a sweep's run) taking pristine firmware copies preloaded
after a short warm-up run (the imports and first calls), as in a sweep's
template (warm.py); between runs
the process calls getppid(), and callgrind (`--dump-before=getppid`) writes a
profile there, so each dump is one run's instructions (the whole process:
Python, the rig, the native modules). Then `local.model_makespan` (the local
executor's dispatch) on those counts: in the order runs are handed out
(`local.longest_first` of the spec's order), longest first by the counts
themselves (were the costs known before the runs), and the ideal
(max(all / 2, the longest)).

    python tools/bench/callgrind_sweep.py [--spec e4|e3] [--duration S] [--points N] [--seeds K]

e4 (default): bench_sweep.py's `e4_arena 8x2 of 30 s`; e3: the shipped
e3_distance. Needs valgrind; E4 takes a few minutes (about 50x a run's CPU).
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

CHILD = """
import os, sys
from rtod_tools.sweep import load_spec
from rtod_tools.sweep.local import longest_first
from rtod_tools.sweep.point import run_point, task_for
spec = load_spec(sys.argv[1])
from rtod_emu import board
tasks = longest_first([task_for(spec, p) for p in spec.points()])
before = board.loads.copy()
run_point({**tasks[0], "base": {**spec.base, "duration_s": 0.2}, "overrides": {}})
for (image, module_file), n in (board.loads - before).items():     # as a sweep's template (warm.py)
    board.preload(image, module_file, n * len(tasks))
for t in tasks:
    os.getppid()
    row = run_point(t)
    print("RUN", t["point_id"], row["error"], flush=True)
os.getppid()
"""
SUMMARY = re.compile(rb"^summary:\s+(\d+)", re.M)


def counts(spec_path: Path, out_dir: Path) -> tuple[list[str], list[int]]:
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    r = subprocess.run(["valgrind", "--tool=callgrind", "--dump-before=getppid",
                        f"--callgrind-out-file={out_dir / 'cg.out'}", sys.executable, "-c", CHILD, str(spec_path)],
                       capture_output=True, env=env)
    runs = [ln.split()[1:] for ln in r.stdout.decode().splitlines() if ln.startswith("RUN ")]
    if r.returncode != 0 or any(err != "None" for _, err in runs):
        sys.exit(f"callgrind run failed ({r.returncode}): {r.stderr.decode()[-2000:]}")
    dumps = sorted(out_dir.glob("cg.out.*"), key=lambda p: int(p.name.rsplit(".", 1)[1]))
    per = [int(SUMMARY.search(p.read_bytes()).group(1)) for p in dumps]
    # dump k (1-based) ends at the k-th getppid(): the first is the start-up
    # and the warm-up run, then one per run (the last at the final getppid)
    return [pid for pid, _ in runs], per[1:1 + len(runs)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--spec", choices=("e4", "e3"), default="e4")
    ap.add_argument("--duration", type=float, default=30.0, help="e4: simulated seconds per run (default 30)")
    ap.add_argument("--points", type=int, default=8, help="e4: wheel speeds (default 8)")
    ap.add_argument("--seeds", type=int, default=2, help="e4: seeds per point (default 2)")
    a = ap.parse_args(argv)

    from bench_sweep import e4_spec_text
    from rtod_tools.sweep import load_spec, resolve_spec
    from rtod_tools.sweep.local import model_makespan

    with tempfile.TemporaryDirectory(prefix="rtod-cg-sweep-") as d:
        if a.spec == "e4":
            spec_path = Path(d) / "e4.toml"
            spec_path.write_text(e4_spec_text(a.duration, a.points, a.seeds))
            name = f"e4_arena {a.points}x{a.seeds} of {a.duration:g} s"
        else:
            spec_path, name = resolve_spec("e3_distance"), "e3_distance"
        ids, per = counts(spec_path, Path(d))
        values = {p.point_id: (p.values, p.seed) for p in load_spec(spec_path).points()}
    print(f"{name}: {len(per)} runs, instructions per run (M), in the order handed out:")
    for pid, n in zip(ids, per):
        v, seed = values[pid]
        print(f"  {', '.join(f'{k} {x}' for k, x in v.items())}, seed {seed}: {n / 1e6:.1f}")
    total, longest = sum(per), max(per)
    ideal = max(total / 2, longest)
    for label, order in (("in the order handed out", per), ("longest first by these counts", sorted(per, reverse=True))):
        t, busy = model_makespan([float(x) for x in order], 2)
        print(f"2 workers, {label}: {t / 1e6:.0f} M instructions on the busier worker "
              f"({' / '.join(f'{b / 1e6:.0f}' for b in busy)}): {total / t:.3f}x one worker")
    print(f"ideal: {ideal / 1e6:.0f} M ({total / ideal:.3f}x); all runs {total / 1e6:.0f} M, the longest "
          f"{longest / 1e6:.0f} M")
    return 0


if __name__ == "__main__":
    sys.exit(main())
