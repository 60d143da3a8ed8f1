"""What machine a benchmark ran on (shared by the scripts in tools/bench/)."""
from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict:
    info = {"platform": platform.platform(), "cpu": cpu_model(), "cpus": os.cpu_count(),
            "python": platform.python_version()}
    try:
        import numpy
        info["numpy"] = numpy.__version__
    except ImportError:
        pass
    return info


def machine_line() -> str:
    m = machine()
    extra = f", numpy {m['numpy']}" if "numpy" in m else ""
    return f"{m['platform']}; CPU {m['cpu']} x{m['cpus']}; Python {m['python']}{extra}"


def loopback_peer(target, host_addr, *args):
    """A peer process for a host benchmark: `target(peer_ip, host_addr, *args,
    ready, results)` in a spawned process on 127.0.0.2 (127.0.0.1 where the
    machine does not route it), which puts its bound address on `ready` and
    its figures on `results`. Returns (process, its address, results)."""
    import multiprocessing as mp
    import socket

    ctx = mp.get_context("spawn")
    ready, results = ctx.Queue(), ctx.Queue()
    peer_ip = "127.0.0.2"
    try:
        t = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        t.bind((peer_ip, 0))
        t.close()
    except OSError:
        peer_ip = "127.0.0.1"
    proc = ctx.Process(target=target, args=(peer_ip, host_addr, *args, ready, results), daemon=True)
    proc.start()
    return proc, tuple(ready.get(timeout=30)), results


# ------------------------------------------------------------------ the machine's own drift
# This kind of VM (a nested guest, no steal time reported) runs the same
# instructions at speeds that differ by up to ~2x from one second to the
# next: a CPU-time figure measures the code and the machine's moment
# together. A fixed piece of work timed beside the runs says how far the
# machine moved during a benchmark (its spread), so that a figure read in a
# slow moment is not taken for a regression.
GAUGE_LOOPS = 300_000


def gauge_ms() -> float:
    """CPU ms of a fixed pure-Python loop (GAUGE_LOOPS multiply-adds): about
    11 ms on an idle 2-core AMD EPYC VM in its fast moments."""
    import time

    t = time.process_time()
    s = 0
    for i in range(GAUGE_LOOPS):
        s += i * i
    return 1e3 * (time.process_time() - t)


def gauge_line(samples: list[float]) -> str:
    lo, hi = min(samples), max(samples)
    return (f"machine drift during the run: a fixed Python loop took {lo:.1f}-{hi:.1f} ms CPU over "
            f"{len(samples)} samples (slowest / fastest {hi / lo:.2f}x)")


def _main(argv=None) -> int:
    """`python3 tools/bench/benchinfo.py gauge`: one sample of the gauge (ms);
    `... log [--count N] [--every S]`: N samples S seconds apart, each with
    its UTC time and the load average, then the fastest / median / slowest;
    `... summary FILE`: a line on the samples in FILE (one per line)."""
    import argparse
    import sys
    import time

    ap = argparse.ArgumentParser(prog="benchinfo.py", description="This machine's own speed (a fixed Python loop).")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("gauge", help="one sample, ms of CPU")
    lg = sub.add_parser("log", help="samples over time, then fastest / median / slowest")
    lg.add_argument("--count", type=int, default=60, help="samples (default 60)")
    lg.add_argument("--every", type=float, default=10.0, help="seconds between samples (default 10)")
    sm = sub.add_parser("summary", help="a line on the samples in FILE (one per line)")
    sm.add_argument("file")
    a = ap.parse_args(argv)
    if a.cmd == "gauge":
        print(f"{gauge_ms():.2f}")
        return 0
    if a.cmd == "log":
        if a.count < 1 or a.every < 0:
            ap.error("--count must be >= 1 and --every >= 0")
        xs = []
        for i in range(a.count):
            if i:
                time.sleep(a.every)
            xs.append(gauge_ms())
            print(f"{time.strftime('%H:%M:%S', time.gmtime())}  {xs[-1]:6.2f} ms  load {os.getloadavg()[0]:.2f}",
                  flush=True)
        xs.sort()
        print(f"gauge: {xs[0]:.1f} / {xs[len(xs) // 2]:.1f} / {xs[-1]:.1f} ms (fastest / median / slowest of {a.count})")
        return 0
    try:
        xs = sorted(float(x) for x in Path(a.file).read_text().split())
    except (OSError, ValueError) as e:
        print(f"benchinfo: cannot read the gauge samples: {e}", file=sys.stderr)
        return 2
    if not xs:
        print("no gauge samples")
        return 0
    print(f"a fixed Python loop took {xs[0]:.1f} / {xs[len(xs) // 2]:.1f} / {xs[-1]:.1f} ms CPU "
          f"(fastest / median / slowest of {len(xs)} samples; ~11 ms in this VM kind's fast moments)")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
