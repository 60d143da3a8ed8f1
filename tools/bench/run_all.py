#!/usr/bin/env python3
"""Run every benchmark in tools/bench/ and print their output (`make bench`).

    python3 tools/bench/run_all.py [--quick]

Runs, in this order, whichever of these exist: bench_snn.py, bench_host.py, bench_flood.py,
bench_firmware.py, bench_emu.py, bench_replay.py, bench_pynn.py, bench_sweep.py,
bench_sketch_build.py, bench_live_view.py -- each as its own subprocess with this
Python, `--quick` passed through when given. A benchmark that fails (non-zero
exit, or cannot be started) is reported and the others still run; the exit
status is 1 if any failed, else 0. A script that does not exist yet is listed
as skipped (not a failure).
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
ORDER = ("bench_snn.py", "bench_host.py", "bench_flood.py", "bench_firmware.py", "bench_emu.py", "bench_replay.py",
         "bench_pynn.py", "bench_sweep.py", "bench_sketch_build.py", "bench_live_view.py")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="pass --quick to every benchmark (short runs)")
    a = ap.parse_args(argv)

    results: list[tuple[str, str, float]] = []
    for name in ORDER:
        script = HERE / name
        if not script.is_file():
            results.append((name, "skipped (not present)", 0.0))
            continue
        cmd = [sys.executable, str(script)] + (["--quick"] if a.quick else [])
        print(f"\n===== {name}{' --quick' if a.quick else ''} =====", flush=True)
        t0 = time.perf_counter()
        try:
            rc = subprocess.run(cmd, cwd=str(ROOT)).returncode
            status = "ok" if rc == 0 else f"FAILED (exit {rc})"
        except OSError as e:
            status = f"FAILED (could not start: {e})"
        except KeyboardInterrupt:
            status = "FAILED (interrupted)"
            results.append((name, status, time.perf_counter() - t0))
            break
        dt = time.perf_counter() - t0
        results.append((name, status, dt))
        if status != "ok":
            print(f"===== {name}: {status} -- continuing with the next benchmark", flush=True)

    print("\n===== summary =====")
    w = max(len(n) for n, _, _ in results)
    for name, status, dt in results:
        t = f"{dt:7.1f} s" if status != "skipped (not present)" else " " * 9
        print(f"  {name.ljust(w)}  {t}  {status}")
    failed = [n for n, s, _ in results if s.startswith("FAILED")]
    if failed:
        print(f"{len(failed)} benchmark(s) failed: {', '.join(failed)}")
        return 1
    print("all benchmarks that exist ran")
    return 0


if __name__ == "__main__":
    sys.exit(main())
