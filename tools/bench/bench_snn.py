#!/usr/bin/env python3
"""SNN backend benchmark: ns per tick. Prints figures; asserts nothing.

    python tools/bench/bench_snn.py [--quick]

- single-neuron reference backend (fixed, float64): `inject()` + `step()`
  per tick as the host runtime / emulator call them, recording off and on;
  on an active input (constant ISI 20 ms: the neuron is never quiescent)
  and on the idle input of a far object (ISI 1001 ms, mostly quiescent);
- batch (vectorised numpy) for N = 1, 100, 10000 neurons, ns per tick and
  ns per neuron-tick;
- pyNN.nest stepped (run(1 ms) per tick) on the same ISI-20 input, and the
  ratio to the reference backend.
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse
import platform
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "host"))

import numpy as np  # noqa: E402

from rtod_host.snn.network import NetworkSpec  # noqa: E402
from rtod_host.snn.reference import BatchReference, ReferenceBackend  # noqa: E402


def bench_single(mode: str, isi: int, ticks: int, record: bool) -> float:
    best = float("inf")
    for _ in range(3):
        b = ReferenceBackend(NetworkSpec(), mode, record=record)
        inject, step = b.inject, b.step
        t0 = time.perf_counter_ns()
        nxt = isi
        for t in range(ticks):
            if t == nxt:
                inject()
                nxt += isi
            step()
        best = min(best, (time.perf_counter_ns() - t0) / ticks)
    return best


def bench_loop_overhead(isi: int, ticks: int) -> float:
    def step():
        return []
    t0 = time.perf_counter_ns()
    nxt = isi
    for t in range(ticks):
        if t == nxt:
            nxt += isi
        step()
    return (time.perf_counter_ns() - t0) / ticks


def bench_batch(n: int, mode: str, ticks: int) -> float:
    b = BatchReference(n, NetworkSpec(), mode)
    rng = np.random.default_rng(0)
    isis = rng.integers(5, 200, n)
    t0 = time.perf_counter_ns()
    for t in range(ticks):
        b.step((t % isis) == 0)
    return (time.perf_counter_ns() - t0) / ticks


def bench_nest(ticks: int, isi: int = 20):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from rtod_host.snn.nest_backend import NestBackend
            b = NestBackend(NetworkSpec(), record=False)
    except Exception as e:  # noqa: BLE001
        return None, f"unavailable: {e}"
    try:
        t0 = time.perf_counter_ns()
        nxt = isi
        for t in range(ticks):
            if t == nxt:
                b.inject()
                nxt += isi
            b.step()
        ns = (time.perf_counter_ns() - t0) / ticks
    finally:
        b.close()
    return ns, ""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    ticks = 100_000 if a.quick else 1_000_000
    bticks = 500 if a.quick else 2000
    nticks = 1000 if a.quick else 5000

    print(f"machine: {machine_line()}")
    print(f"python {platform.python_version()}, numpy {np.__version__}")
    print(f"\nsingle neuron, reference backend, {ticks} ticks (best of 3), inject()+step() per tick incl. loop")
    print(f"  (empty loop with a no-op step(): {bench_loop_overhead(20, ticks):.0f} ns/tick)")
    ref20 = {}
    for mode in ("fixed", "float64"):
        for isi in (20, 1001):
            for rec in (False, True):
                ns = bench_single(mode, isi, ticks, rec)
                if isi == 20 and not rec:
                    ref20[mode] = ns
                print(f"  {mode:7s} ISI {isi:4d} ms  record={'on ' if rec else 'off'}  {ns:7.0f} ns/tick"
                      f"  ({1e9 / ns / 1000:7.0f} x real time at 1 ms/tick)")
    print(f"\nbatch (numpy), {bticks} ticks, random ISIs 5..200 ms")
    for mode in ("fixed", "float64"):
        for n in (1, 100, 10000):
            ns = bench_batch(n, mode, bticks)
            print(f"  {mode:7s} N={n:6d}  {ns / 1000:9.1f} us/tick  {ns / n:9.1f} ns/neuron-tick")
    print(f"\npyNN.nest stepped (run(1.0) per tick), ISI 20 ms, {nticks} ticks")
    ns, why = bench_nest(nticks)
    if ns is None:
        print("  " + why)
    else:
        print(f"  nest           {ns / 1000:9.1f} us/tick")
        for mode, r in ref20.items():
            print(f"  ratio nest / reference {mode}: {ns / r:8.0f} x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
