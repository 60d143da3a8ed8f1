#!/usr/bin/env python3
"""rtod_host.pynn (the replica as a PyNN backend) against pyNN.nest on the
same PyNN script: per-tick cost for 1, 1,000 and 100,000 neurons. Prints
figures; asserts nothing.

    python tools/bench/bench_pynn.py [--quick] [--sizes 1,1000,100000] [--ticks T] [--sims S,...]
                                     [--callgrind] [--json FILE]

The script (`build` below, run unchanged on both simulators): N
IF_curr_exp neurons (PyNN defaults, tau_refrac 2 ms, initial v uniform in
[-65, -55] from a seeded numpy generator), 80 % excitatory / 20 % inhibitory (PopulationViews), driven by
N // 10 (at least 1) SpikeSourcePoisson inputs at 20 Hz; every neuron gets
K = min(100, size) synapses from each of: the inputs, the excitatory and the
inhibitory neurons (FixedNumberPreConnector with replacement, seeded
NumpyRNG; so at N = 100,000 about 2.2e7 synapses), delays 1 ms (recurrent
1.5 ms -> 2 ticks on the replica), time step 1 ms. Each (simulator, N) runs
in its own process: build, 20 ms warm-up, then sim.run(T) timed; per tick
= wall time / T (and the process's CPU time / T, steadier on a loaded
machine). NEST runs one thread (PyNN's default). Build times are
printed too (PyNN's own connector code makes the connections for both).
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

K_MAX = 100
RATE_HZ = 20.0
WEIGHTS = {"input": 0.6, "exc": 0.12, "inh": -0.5}  # nA
SIMS = ("rtod-fixed", "rtod-float64", "nest")
# also: the fixed-point replica on its numpy path (the C++ kernel off: the
# oracle, and the implementation before the kernel), for side-by-side runs
EXTRA_SIMS = ("rtod-numpy",)


def build(sim, n: int, seed: int = 1234):
    """The benchmark network (any PyNN simulator module)."""
    n_in = max(1, n // 10)
    cells = sim.Population(n, sim.IF_curr_exp(tau_refrac=2.0), label="cells")
    import numpy as np
    # an explicit array (pyNN.nest 0.13 fails on a RandomDistribution for a population of one)
    cells.initialize(v=np.random.default_rng(seed).uniform(-65.0, -55.0, n))
    inputs = sim.Population(n_in, sim.SpikeSourcePoisson(rate=RATE_HZ), label="inputs")
    n_exc = max(1, int(round(0.8 * n)))
    exc = cells[:n_exc] if n_exc < n else cells
    inh = cells[n_exc:] if n_exc < n else None
    rng = sim.NumpyRNG(seed=seed + 1)
    prjs = []

    def fan_in(pre, receptor, w, delay):
        k = min(K_MAX, pre.size)
        if k < 1:
            return
        prjs.append(sim.Projection(pre, cells, sim.FixedNumberPreConnector(k, with_replacement=True, rng=rng),
                                   sim.StaticSynapse(weight=w, delay=delay), receptor_type=receptor))
    fan_in(inputs, "excitatory", WEIGHTS["input"], 1.0)
    fan_in(exc, "excitatory", WEIGHTS["exc"], 1.5)
    if inh is not None:
        fan_in(inh, "inhibitory", WEIGHTS["inh"], 1.5)
    cells.record("spikes")
    return cells, prjs


def worker(kind: str, n: int, ticks: int, callgrind: bool = False) -> dict:
    warnings.simplefilter("ignore")
    os.environ.setdefault("PYNEST_QUIET", "1")
    if kind == "nest":
        import nest
        import pyNN.nest as sim
        nest.set_verbosity("M_ERROR")
        setup = dict(timestep=1.0, min_delay=1.0, spike_precision="on_grid")
    else:
        import rtod_host.pynn as sim
        from rtod_host.pynn import native
        native.ENABLED = kind != "rtod-numpy"
        mode = "fixed" if kind == "rtod-numpy" else kind.split("-", 1)[1]
        setup = dict(timestep=1.0, min_delay=1.0, mode=mode, realtime=False)
    toggle = None
    if callgrind:  # count the timed run only (valgrind --instr-atstart=no)
        from rtod_host.pynn import native as _nat
        toggle = _nat.kernel().callgrind_instrumentation
    t0 = time.perf_counter()
    sim.setup(**setup)
    cells, prjs = build(sim, n)
    n_syn = sum(p.size() for p in prjs)
    sim.run(20.0)  # warm-up (the replica builds its engine here)
    t1 = time.perf_counter()
    c1 = time.process_time()
    if toggle is not None and not toggle(True):
        raise SystemExit("--callgrind: not running under callgrind (or the kernel was built without valgrind's header)")
    sim.run(float(ticks))
    if toggle is not None:
        toggle(False)
    c2 = time.process_time()
    t2 = time.perf_counter()
    spikes = sum(len(st) for st in cells.get_data("spikes").segments[0].spiketrains)
    sim.end()
    return {"sim": kind, "n": n, "synapses": int(n_syn), "build_s": round(t1 - t0, 2), "ticks": ticks,
            "us_per_tick": (t2 - t1) / ticks * 1e6, "cpu_us_per_tick": (c2 - c1) / ticks * 1e6, "rate_hz": spikes / n / ((20 + ticks) / 1000.0)}


def callgrind_total(path: str) -> int:
    """The Ir total of a callgrind output file (its `totals:` line; the
    `summary:` line is 0 with --instr-atstart=no)."""
    with open(path) as fh:
        for line in fh:
            if line.startswith("totals:"):
                return int(line.split()[1])
    raise ValueError(f"{path}: no totals line")


def run_one(kind: str, n: int, ticks: int, timeout: float, callgrind: bool = False) -> dict:
    cmd = [sys.executable, __file__, "--worker", kind, str(n), str(ticks)]
    out = None
    if callgrind:
        import tempfile
        out = tempfile.NamedTemporaryFile(prefix="bench_pynn_cg_", suffix=".out", delete=False).name
        # PYTHONHASHSEED fixed so that the count repeats
        cmd = ["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={out}",
               sys.executable, __file__, "--worker", kind, str(n), str(ticks), "--callgrind"]
    env = {**os.environ, "PYTHONHASHSEED": "0"} if callgrind else None
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {"sim": kind, "n": n, "error": f"timeout after {timeout:.0f} s"}
    if r.returncode != 0:
        tail = ([x for x in r.stderr.strip().splitlines() if not x.startswith("==")] or ["?"])[-1]
        return {"sim": kind, "n": n, "error": tail}
    res = json.loads(r.stdout.strip().splitlines()[-1])
    if out is not None:
        res["instructions_per_tick"] = callgrind_total(out) / ticks
        os.unlink(out)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="sizes 1, 1000, 10000 and fewer ticks")
    ap.add_argument("--sizes", help="comma-separated network sizes [1,1000,100000]")
    ap.add_argument("--ticks", type=int, help="timed ticks per run (default by size)")
    ap.add_argument("--sims", default=",".join(SIMS),
                    help=f"comma-separated simulators [{','.join(SIMS)}; also {','.join(EXTRA_SIMS)}]")
    ap.add_argument("--callgrind", action="store_true",
                    help="instead of timing: instructions per tick of the timed run under valgrind's callgrind "
                         "(whole process: Python, numpy, the kernel; exact, whatever the machine's load)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    ap.add_argument("--worker", nargs=3, metavar=("SIM", "N", "TICKS"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        print(json.dumps(worker(a.worker[0], int(a.worker[1]), int(a.worker[2]), callgrind=a.callgrind)))
        return 0
    sims = [x for x in a.sims.split(",") if x]
    if not sims or set(sims) - set(SIMS + EXTRA_SIMS):
        print(f"bench_pynn: --sims: choose from {', '.join(SIMS + EXTRA_SIMS)}", file=sys.stderr)
        return 2
    if a.callgrind:
        import shutil
        if shutil.which("valgrind") is None:
            print("bench_pynn: --callgrind needs valgrind (apt-get install valgrind)", file=sys.stderr)
            return 2
    sizes = [int(x) for x in a.sizes.split(",")] if a.sizes else ([1, 1000, 10000] if a.quick else [1, 1000, 100000])
    print("bench_pynn:", machine_line())
    print(f"network: N IF_curr_exp, N//10 Poisson inputs at {RATE_HZ:g} Hz, fan-in min(100, size) from inputs, "
          f"exc, inh; dt 1 ms; one process per run")
    rows = []
    for n in sizes:
        ticks = a.ticks or (2000 if n <= 1000 else 200) // (4 if a.quick else 1)
        for kind in sims:
            r = run_one(kind, n, ticks, timeout=1800 * (20 if a.callgrind else 1), callgrind=a.callgrind)
            rows.append(r)
            if "error" in r:
                print(f"  N={n:>6} {kind:13s} failed: {r['error']}", flush=True)
                continue
            cg = f"{r['instructions_per_tick']:14,.0f} instructions/tick  " if a.callgrind else ""
            print(f"  N={n:>6} {kind:13s} {cg}{r['us_per_tick']:12.1f} us/tick  (CPU {r['cpu_us_per_tick']:.1f}; "
                  f"{r['synapses']} synapses, {r['rate_hz']:.1f} Hz/neuron, build {r['build_s']} s, "
                  f"{r['ticks']} ticks)", flush=True)
    unit = "instructions/tick" if a.callgrind else "us/tick (CPU us/tick)"
    print(f"\n| N | synapses | {' | '.join(f'{k} {unit}' for k in sims)} | nest / rtod-fixed |")
    print("|---|---|" + "---|" * len(sims) + "---|")
    for n in sizes:
        by = {r["sim"]: r for r in rows if r["n"] == n and "error" not in r}

        def cell(r):
            if not r:
                return "-"
            if a.callgrind:
                return f"{r['instructions_per_tick']:,.0f}"
            return f"{r['us_per_tick']:.1f} ({r['cpu_us_per_tick']:.1f})"
        f, ne = by.get("rtod-fixed"), by.get("nest")
        key = "instructions_per_tick" if a.callgrind else "us_per_tick"
        ratio = f"{ne[key] / f[key]:.2f}" if f and ne else "-"
        syn = next((r["synapses"] for r in by.values()), "-")
        print(f"| {n} | {syn} | {' | '.join(cell(by.get(k)) for k in sims)} | {ratio} |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"machine": machine_line(), "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
