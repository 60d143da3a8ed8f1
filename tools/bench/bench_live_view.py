#!/usr/bin/env python3
"""The live view's cost to the host: `rtod host`'s tick lateness p99 against
`rtod emu` on loopback, with the live view off and on, side by side.
Prints figures; asserts nothing.

    python tools/bench/bench_live_view.py [--quick] [--pairs N] [--seconds S]

Each trial is one `rtod emu --duration S+3` (E4 arena, real time) and one
`rtod host --duration S` against it, as a user runs them (subprocesses, free
loopback ports). Three modes, interleaved trial by trial so that the
machine's load drifts over all of them alike: `off` (no view), `host`
(`rtod host --view --web`: the viewer thread in the host's own process,
the worst case for its ticks) and `emu` (`rtod emu --view --web`, the
issue's setup). The host's figure is its own RealtimeRunner's lateness
(wall clock at a tick's start minus when it was due); per mode the median
over the trials of each trial's p99, and the spread (min..max).
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse  # noqa: E402
import json  # noqa: E402
import socket  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

MODES = ("off", "host", "emu")


def free_port(ip: str) -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((ip, 0))
        return s.getsockname()[1]


def trial(mode: str, seconds: float) -> dict:
    robot = ("127.0.0.2", free_port("127.0.0.2"))
    host = ("127.0.0.1", free_port("127.0.0.1"))
    emu_cmd = [sys.executable, "-m", "rtod_tools.cli", "emu", "--no-consoles", "--duration", f"{seconds + 3:g}",
               "--bind", f"{robot[0]}:{robot[1]}", "--host", f"{host[0]}:{host[1]}", "--json"]
    host_cmd = [sys.executable, "-m", "rtod_tools.cli", "host", "--robot", f"{robot[0]}:{robot[1]}",
                "--bind", f"{host[0]}:{host[1]}", "--duration", f"{seconds:g}", "--status-every", "0", "--json"]
    if mode == "emu":
        emu_cmd += ["--view", "--web"]
    if mode == "host":
        host_cmd += ["--view", "--web"]
    emu = subprocess.Popen(emu_cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        time.sleep(1.5)   # the robot boots and its socket is bound
        h = subprocess.run(host_cmd, capture_output=True, text=True, timeout=seconds + 60)
        emu.wait(timeout=seconds + 60)
    finally:
        if emu.poll() is None:
            emu.terminate()
            emu.wait(timeout=10)
    if h.returncode != 0:
        raise RuntimeError(f"rtod host exited {h.returncode}: {h.stderr.strip().splitlines()[-1:]}")
    return json.loads(h.stdout)["run"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 trials of 4 s per mode")
    ap.add_argument("--pairs", type=int, help="trials per mode [5; --quick 2]")
    ap.add_argument("--seconds", type=float, help="host run length per trial [20; --quick 4]")
    a = ap.parse_args(argv)
    n = a.pairs or (2 if a.quick else 5)
    secs = a.seconds or (4.0 if a.quick else 20.0)
    print(f"live view vs host tick lateness: {n} trials x {secs:g} s per mode, interleaved; {machine_line()}")
    p99 = {m: [] for m in MODES}
    p50 = {m: [] for m in MODES}
    for i in range(n):
        for m in MODES:
            r = trial(m, secs)
            p99[m].append(r["lateness_p99_us"])
            p50[m].append(r["lateness_p50_us"])
            print(f"  trial {i + 1} {m:4s}: p50 {r['lateness_p50_us']:8.1f} us  p99 {r['lateness_p99_us']:8.1f} us  "
                  f"max {r['lateness_max_us']:8.1f} us  late ticks {r['late_ticks']}", flush=True)
    print(f"{'view':10s} {'p50 median us':>14s} {'p99 median us':>14s} {'p99 min..max us':>18s} {'p99 - off us':>13s}")
    off = statistics.median(p99["off"])
    for m, label in (("off", "off"), ("host", "host --view"), ("emu", "emu --view")):
        med = statistics.median(p99[m])
        print(f"{label:10s} {statistics.median(p50[m]):14.1f} {med:14.1f} "
              f"{min(p99[m]):8.1f}..{max(p99[m]):<8.1f} {med - off:+13.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
