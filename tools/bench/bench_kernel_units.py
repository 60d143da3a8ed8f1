#!/usr/bin/env python3
"""The kernel's C++ units (emu/kernel: PyRandom, UartChannel, SpikeLine,
HcSr04, MotorTracker) against their Python models: ns per call. The C++
figures are loops inside the module (no Python in the loop: what the
kernel's scheduler pays); the Python figures call the models. Prints
figures; asserts nothing.

    python3 tools/bench/bench_kernel_units.py [--quick]
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse
import random
import time


def per_call(fn, n: int) -> float:
    t = time.perf_counter()
    fn(n)
    return (time.perf_counter() - t) / n * 1e9


def py_uart(n: int, mismatch: bool = False) -> None:
    from rtod_emu.models import UartChannel
    ch = UartChannel("bench", 0.0, 0.0) if mismatch else UartChannel("bench", 0.01, 0.01, seed=1)
    t = 0
    for i in range(n):
        if mismatch:
            t += 1041667
            ch.carry([(t, (i * 37) & 0xFF)], 9600, 38400, now_ns=t)
        else:
            t += 260417
            ch.carry([(t, t & 0xFF)], 38400, 38400, now_ns=t)


def py_spike(n: int) -> None:
    from rtod_emu.models import SpikeLine
    sl, t = SpikeLine(), 0
    for _ in range(n):
        sl.carry([(t + 1000, 1), (t + 1500, 0)], t + 1500)
        t += 1500


def py_hcsr04(n: int) -> None:
    from rtod_emu.models import HcSr04, ProfileSource, profiles
    s = HcSr04(ProfileSource(profiles.steps([(0.0, 50.0), (1.0, None), (2.0, 120.0)])), noise_std_us=17.0)
    t = 0
    for _ in range(n):
        t += 60_000_000
        s.on_trig_edges([(t, 1), (t + 10_000, 0)])


def py_motors(n: int) -> None:
    from rtod_emu.models.motors import MotorTracker
    from rtod_emu.models import MotorPins
    m, t = MotorTracker(MotorPins()), 0
    for c in range(n // 2):
        t += 300_000
        m.feed(t, 7 if c & 1 else 4, 0, (c >> 1) & 1)
        m.feed(t, 6 if c & 1 else 5, 1, 255)
        m.flush(t + 1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer calls")
    a = ap.parse_args(argv)
    from rtod_link.native import load_rig_module
    K = load_rig_module("kernel")
    nc = 200_000 if a.quick else 2_000_000     # C++ calls
    npy = 5_000 if a.quick else 50_000         # Python calls

    def py_draws(what):
        def run(n):
            r = random.Random(1)
            f = {"random": r.random, "gauss": lambda: r.gauss(0.0, 1.0), "randbelow8": lambda: r.randrange(8)}[what]
            for _ in range(n):
                f()
        return run

    print(machine_line())
    print(f"{'unit (one call)':48s} {'C++ ns':>10s} {'Python ns':>10s}")
    rows = [
        ("PyRandom.random", K._bench_rng(nc, "random"), per_call(py_draws("random"), npy)),
        ("PyRandom.gauss", K._bench_rng(nc, "gauss"), per_call(py_draws("gauss"), npy)),
        ("PyRandom.randbelow(8) (Python: randrange(8))", K._bench_rng(nc, "randbelow8"),
         per_call(py_draws("randbelow8"), npy)),
        ("UartChannel.carry, 1 byte, faults armed", K._bench_uart(nc, 1), per_call(py_uart, npy)),
        ("UartChannel.carry, 64 bytes (per byte)", K._bench_uart(nc // 64, 64) / 64, None),
        ("UartChannel.carry, 1 byte 9600 -> 38400", K._bench_uart_mismatch(nc // 4),
         per_call(lambda n: py_uart(n, mismatch=True), npy // 4)),
        ("SpikeLine.carry, one pulse", K._bench_spike(nc), per_call(py_spike, npy)),
        ("HcSr04.on_trig_edges, one ping, steps + noise", K._bench_hcsr04(nc), per_call(py_hcsr04, npy)),
        ("MotorTracker.feed (+ flush)", K._bench_motors(nc), per_call(py_motors, npy)),
    ]
    for name, c, p in rows:
        print(f"{name:48s} {c:10.1f} {'' if p is None else f'{p:10.0f}':>10s}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
