#!/usr/bin/env python3
"""sPyNNaker scripts and PyNN's own system scenarios on rtod_host.pynn and
on pyNN.nest, side by side (a measurement, not part of `make test`: the
repository holds nothing of theirs, and this tool fetches nothing).

    python tools/spynnaker_examples.py --examples DIR --pynn DIR [--only examples|scenarios]
                                       [--scripts a.py,b.py] [--timeout S] [--no-nest] [--json FILE]

--examples is a local checkout of https://github.com/SpiNNakerManchester/PyNN8Examples,
--pynn one of https://github.com/NeuralEnsemble/PyNN at tag 0.13.0 (its
test/system/scenarios are used).

Examples: each script of SCRIPTS is copied to a scratch folder with its
import lines changed and nothing else - `import pyNN.spiNNaker as X` ->
`import rtod_host.pynn as X` (and `from spynnaker.pyNN.utilities import
neo_convertor` -> `from rtod_host.pynn.utilities import neo_convertor`).
For pyNN.nest the same line imports a shim written to the scratch folder:
pyNN.nest plus sPyNNaker's own calls as no-ops (name(), set_number_of_neurons_per_core,
setup's board arguments, external_devices absent), so where NEST can run a
script at all the two spike counts stand side by side. Each run is a child
process (matplotlib Agg, plt.show() a no-op) that counts, when the script
calls end() (or at its exit), every spike recorded by the simulator's
populations. A script "runs to the end" when it exits 0.

Scenarios: PyNN's test/system/scenarios copied to a scratch folder, its
fixtures.py replaced so that every test runs with rtod_host.pynn and those
PyNN marks for NEST also with pyNN.nest; pytest's junit report gives the outcome of
each; the first line of each rtod_host.pynn failure is printed, and
`SPYNNAKER_FEATURES` marks the failures whose features sPyNNaker 7.4.1
exports (docs/snn.md).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

TREE = Path(__file__).resolve().parents[1]

# 20 scripts of PyNN8Examples that use only sPyNNaker's standard models and
# API (no board-only devices, no extra_models beyond the standard ones, no
# structural plasticity or neuromodulation)
SCRIPTS = (
    "balanced_random/balanced_random.py",
    "examples/current_injection_example.py",
    "examples/external_devices_examples/live_examples/spike_io.py",
    "examples/external_devices_examples/live_examples/synfire_if_curr_exp_live.py",
    "examples/hbp_neuroguidebook_example.py",
    "examples/if_curr_alpha.py",
    "examples/if_curr_delta.py",
    "examples/pynnBrunnel.py",
    "examples/simple_STDP.py",
    "examples/spike_time_compare.py",
    "examples/stdp_curve.py",
    "examples/stdp_example.py",
    "examples/stdp_pairing.py",
    "examples/synfire_if_cond_exp.py",
    "examples/synfire_if_curr_exp.py",
    "examples/synfire_if_curr_exp_random.py",
    "examples/synfire_izk_curr_exp.py",
    "examples/va_benchmark.py",
    "learning/simple.py",
    "synfire/synfire.py",
)
# more scripts that the tool can run (--scripts), not counted in the 20
EXTRA_SCRIPTS = (
    "examples/stdp_curve_cond.py", "examples/stdp_example_cond.py", "examples/stdp_example_izk.py",
    "examples/stdp_example_get_plastic_params.py", "examples/synfire_if_curr_exp_get_weights.py",
    "examples/synfire_if_curr_exp_large_array.py", "learning/random_dist.py", "learning/stdp.py",
    "examples/external_devices_examples/live_examples/balanced_random_live_rate.py",
    "examples/extra_models_examples/stdp_example_izk_cond.py", "examples/extra_models_examples/IF_curr_delta.py",
)

IMPORT_RE = re.compile(r"^(\s*)import\s+pyNN\.spiNNaker\s+as\s+(\w+)", re.M)
CONVERTOR_RE = re.compile(r"^(\s*)from\s+spynnaker\.pyNN\.utilities\s+import\s+neo_convertor", re.M)

NEST_SHIM = '''"""pyNN.nest with sPyNNaker's own calls as no-ops (written by tools/spynnaker_examples.py)."""
from pyNN.nest import *  # noqa
import pyNN.nest as _nest
from pyNN.nest import simulator  # noqa

_BOARD_ARGS = ("time_scale_factor", "n_chips_required", "n_boards_required", "database_socket_addresses")


def setup(timestep=None, min_delay="auto", max_delay=None, **extra):
    for k in _BOARD_ARGS:
        extra.pop(k, None)
    kw = dict(extra)
    if timestep is not None:
        kw["timestep"] = timestep
    # sPyNNaker takes delays up to 144 time steps without asking
    kw["max_delay"] = max_delay if max_delay is not None else 144.0 * (timestep or 0.1)
    kw.setdefault("spike_precision", "on_grid")
    return _nest.setup(min_delay=min_delay, **kw)


class Population(_nest.Population):
    """Drops sPyNNaker's additional_parameters / seed (board-side options)."""

    def __init__(self, size, cellclass, cellparams=None, structure=None, initial_values={}, label=None,
                 additional_parameters=None, **spynnaker_only):
        super().__init__(size, cellclass, cellparams if cellparams is not None else (
            None if not isinstance(cellclass, type) else {}), structure, initial_values, label)


class OneToOneConnector(_nest.OneToOneConnector):
    """PyNN 0.13's OneToOneConnector fails on 1 -> 1 with numpy >= 2.1; the
    same single connection through FromListConnector."""

    def connect(self, projection):
        if projection.pre.size == 1 and projection.post.size == 1:
            c = _nest.FromListConnector([(0, 0)], safe=self.safe, callback=self.callback)
            return c.connect(projection)
        return super().connect(projection)


def get_machine():
    return None


_record = _nest.Population.record


def _record_all(self, variables, to_file=None, sampling_interval=None, locations=None):
    # record("all"), as sPyNNaker takes it (PyNN 0.13 iterates the letters)
    if isinstance(variables, str) and variables == "all":
        variables = list(self.celltype.recordable)
    return _record(self, variables, to_file, sampling_interval, locations)


_nest.Population.record = _record_all


def name():
    return "NEST"


def set_number_of_neurons_per_core(*a, **k):
    pass


def set_number_of_synapse_cores(*a, **k):
    pass
'''

RUNNER = r'''
import atexit, json, os, runpy, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
plt.show = lambda *a, **k: None
backend, script = sys.argv[1], sys.argv[2]
sys.argv = [script]
import importlib
sim = importlib.import_module(backend)
result = {"spikes": None}

def count():
    if result.get("done"):
        return
    total, per = None, {}
    try:
        for rec in list(sim.simulator.state.recorders):
            if not any(getattr(v, "name", v) == "spikes" and ids for v, ids in rec.recorded.items()):
                continue
            pop = rec.population
            n = int(sum(pop.get_spike_counts().values()))
            per[str(pop.label)] = per.get(str(pop.label), 0) + n
            total = (total or 0) + n
    except Exception as e:  # noqa: BLE001
        result["count_error"] = f"{type(e).__name__}: {e}"
    result["done"] = True
    result["spikes"] = "not recorded" if total is None else total
    result["per_population"] = per

_end = sim.end
def end(*a, **k):
    count()
    return _end(*a, **k)
sim.end = end

def report():
    count()
    print("@@RESULT " + json.dumps(result), flush=True)
atexit.register(report)
os.chdir(os.path.dirname(os.path.abspath(script)))
runpy.run_path(script, run_name="__main__")
'''


def rewrite(text: str, module: str) -> str:
    text = IMPORT_RE.sub(lambda m: f"{m.group(1)}import {module} as {m.group(2)}", text)
    return CONVERTOR_RE.sub(lambda m: f"{m.group(1)}from rtod_host.pynn.utilities import neo_convertor", text)


def run_script(src: Path, module: str, scratch: Path, timeout: float) -> dict:
    text = src.read_text()
    if not IMPORT_RE.search(text):
        return {"status": "no pyNN.spiNNaker import line"}
    dst = scratch / module.replace(".", "_") / src.name
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(rewrite(text, module))
    (dst.parent / "_nest_shim.py").write_text(NEST_SHIM)
    (dst.parent / "_runner.py").write_text(RUNNER)
    env = dict(os.environ, MPLBACKEND="Agg", PYNEST_QUIET="1", PYTHONPATH=os.pathsep.join(
        [str(dst.parent)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    try:
        r = subprocess.run([sys.executable, str(dst.parent / "_runner.py"), module, str(dst)], capture_output=True,
                           text=True, timeout=timeout, env=env, cwd=dst.parent)
    except subprocess.TimeoutExpired:
        return {"status": f"timeout after {timeout:.0f} s"}
    res = {}
    for line in r.stdout.splitlines():
        if line.startswith("@@RESULT "):
            res = json.loads(line[len("@@RESULT "):])
    if r.returncode == 0:
        res["status"] = "ok"
    else:
        tb = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
        last = next((ln for ln in reversed(tb) if re.match(r"^[\w.]+(Error|Exception|Interrupt)\b", ln)),
                    tb[-1] if tb else f"exit {r.returncode}")
        res["status"] = last.strip()[:200]
    return res


def run_examples(root: Path, scripts, nest: bool, timeout: float) -> list:
    rows = []
    with tempfile.TemporaryDirectory(prefix="rtod-spynnaker-examples-") as tmp:
        scratch = Path(tmp)
        for rel in scripts:
            src = root / rel
            if not src.exists():
                rows.append({"script": rel, "rtod": {"status": "missing in the checkout"}, "nest": {}})
                continue
            row = {"script": rel, "rtod": run_script(src, "rtod_host.pynn", scratch, timeout)}
            row["nest"] = run_script(src, "_nest_shim", scratch, timeout) if nest else {}
            rows.append(row)
            print(f"  {rel}: rtod {row['rtod'].get('status')} ({row['rtod'].get('spikes')}), "
                  f"nest {row['nest'].get('status', '-')} ({row['nest'].get('spikes', '-')})", flush=True)
    return rows


def print_examples(rows: list) -> None:
    print("\n| script | rtod_host.pynn | spikes | pyNN.nest | spikes |")
    print("|---|---|---|---|---|")
    for r in rows:
        a, b = r["rtod"], r["nest"]
        sa = a.get("spikes") if a.get("status") == "ok" else "-"
        sb = b.get("spikes") if b.get("status") == "ok" else "-"
        print(f"| {r['script']} | {a.get('status', '-')} | {sa} | {b.get('status', '-')} | {sb} |")
    ok = sum(r["rtod"].get("status") == "ok" for r in rows)
    nie = sum(str(r["rtod"].get("status", "")).startswith("NotImplementedError") for r in rows)
    print(f"\nrtod_host.pynn: {ok} of {len(rows)} run to the end, {nie} stop with a NotImplementedError, "
          f"{len(rows) - ok - nie} other")


# ---------------------------------------------------------------- scenarios

FIXTURES = '''import importlib
import pytest

NAMES = {"rtod": "rtod_host.pynn", "nest": "pyNN.nest"}


class _Sim:
    def __init__(self, key):
        self.key = key

    def _module(self):
        return importlib.import_module(NAMES[self.key])

    @property
    def __name__(self):
        return "pyNN.nest" if self.key == "nest" else "rtod_host.pynn"

    def __getattr__(self, name):
        return getattr(self._module(), name)


def run_with_simulators(*sim_names):
    # every scenario on rtod_host.pynn (also those PyNN marks for other
    # simulators only), pyNN.nest where PyNN marks it
    keys = ["rtod"] + (["nest"] if "nest" in sim_names else [])
    return pytest.mark.parametrize("sim", [pytest.param(_Sim(k), id=k) for k in keys])
'''

# scenarios whose features sPyNNaker 7.4.1 exports (a failure of one of
# these on rtod_host.pynn is a defect of the replica)
SPYNNAKER_UNSUPPORTED = re.compile(
    r"TsodyksMarkram|SimpleStochastic|EIF_cond|IF_cond_alpha|HH_cond_exp|SpikeSourceGamma|"
    r"SpikeSourcePoissonRefractory|PointNeuron|AdExp|composed|morphio|multicompartment|"
    r"NoisyCurrentSource: dt")


# scenarios that test what sPyNNaker does not have, although their feature
# names look exported (each with the reason; docs/snn.md)
NOT_SPYNNAKER = {
    "test_recording::test_issue259": "off-grid spike times (setup(spike_precision='off_grid'), NEST's); sPyNNaker "
                                     "fires a source spike in the time step that contains it",
    "test_electrodes::test_issue512": "expects step times rounded to the nearest step with duplicates removed; "
                                      "sPyNNaker truncates (int(t * steps per ms)) and keeps them; fails on "
                                      "pyNN.nest 0.13 too",
}


def run_scenarios(pynn: Path, timeout: float) -> list:
    src = pynn / "test" / "system" / "scenarios"
    if not src.is_dir():
        raise SystemExit(f"error: {src} not found (--pynn must be a PyNN checkout with test/system/scenarios)")
    with tempfile.TemporaryDirectory(prefix="rtod-pynn-scenarios-") as tmp:
        dst = Path(tmp) / "scenarios"
        shutil.copytree(src, dst)
        (dst / "fixtures.py").write_text(FIXTURES)
        (dst / "__init__.py").write_text("")
        xml = Path(tmp) / "junit.xml"
        env = dict(os.environ, MPLBACKEND="Agg", PYNEST_QUIET="1")
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:xdist", "-W", "ignore",
               f"--junitxml={xml}", "--rootdir", tmp, "-o", "python_files=test_*.py", str(dst)]
        try:
            subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=tmp)
        except subprocess.TimeoutExpired:
            raise SystemExit(f"error: scenarios timed out after {timeout:.0f} s") from None
        rows = []
        for case in ET.parse(xml).getroot().iter("testcase"):
            name = case.get("name")
            m = re.match(r"(.+)\[(rtod|nest)\]$", name)
            if not m:
                continue
            test = f"{Path(case.get('classname', '').replace('.', '/')).name}::{m.group(1)}"
            outcome, msg = "passed", ""
            for tag in ("failure", "error", "skipped"):
                el = case.find(tag)
                if el is not None:
                    outcome = "skipped" if tag == "skipped" else "failed"
                    msg = (el.get("message") or "").strip().splitlines()[0][:160] if el.get("message") else ""
            rows.append({"test": test, "sim": m.group(2), "outcome": outcome, "message": msg})
        return rows


# scenarios whose features sPyNNaker 7.4.1 exports but which its arithmetic
# fails, the replica being bit-exact to it (each with the figure; docs/snn.md)
CHIP_FAILS = {
    "test_scenario2::test_scenario2": "fails on the chip too: at dt 0.01 ms exp_TC = expk(-kdivk(dt, 20)) = "
                                      "32751/2^15 (1 - exp_TC 3.8 % above 0.0005) and the flooring V update gains "
                                      "0.5 LSB a step: 4.9 % (tolerance 0.5 %)",
    "test_scenario3::test_scenario3": "fails on the chip too: sPyNNaker's additive A_plus/A_minus are absolute "
                                      "weight steps (NEST: A x w_max); A = 0.01 > w_max = 0.0025 saturates every "
                                      "pair; with A = 0.01 x w_max the replica passes",
}
# scenarios skipped for a missing library whose feature sPyNNaker lacks anyway
NOT_EXPORTED_SKIPS = {
    "test_scenario5::test_scenario5": "multicompartment neurons (pyNN.morphology)",
}


def verdict(test: str, r: dict) -> str:
    """pass / fail: why / not exported: feature / not sPyNNaker's: why."""
    outcome, msg = r.get("outcome", "-"), r.get("message", "")
    if outcome == "passed":
        return "pass"
    if outcome == "skipped":
        if test in NOT_EXPORTED_SKIPS:
            return f"not exported: {NOT_EXPORTED_SKIPS[test]}"
        return f"skipped: {msg}"
    if outcome != "failed":
        return outcome
    if test in NOT_SPYNNAKER:
        return f"not sPyNNaker's: {NOT_SPYNNAKER[test]}"
    if test in CHIP_FAILS:
        return CHIP_FAILS[test]
    m = SPYNNAKER_UNSUPPORTED.search(msg)
    if m:
        feature = re.match(r"NotImplementedError: ([\w.]+(?:: dt)?)", msg)
        return f"not exported: {feature.group(1) if feature else m.group(0)}"
    return f"FAIL (the replica's): {msg}"


def print_scenarios(rows: list) -> None:
    by: dict = {}
    for r in rows:
        by.setdefault(r["test"], {})[r["sim"]] = r
    print("\n| scenario | rtod_host.pynn | pyNN.nest | verdict |")
    print("|---|---|---|---|")
    counts = {"rtod": {}, "nest": {}}
    defects, chip, not_exported = [], [], []
    for test, sims in by.items():
        a, b = sims.get("rtod", {}), sims.get("nest", {})
        for k, r in (("rtod", a), ("nest", b)):
            if r:
                counts[k][r["outcome"]] = counts[k].get(r["outcome"], 0) + 1
        v = verdict(test, a) if a else "-"
        print(f"| {test} | {a.get('outcome', '-')} | {b.get('outcome') if b else 'not marked for NEST'} | {v} |")
        if v.startswith("FAIL"):
            defects.append(test)
        elif v.startswith("fails on the chip"):
            chip.append(test)
        elif v.startswith(("not exported", "not sPyNNaker's")):
            not_exported.append(test)
    for k in ("rtod", "nest"):
        print(f"{'rtod_host.pynn' if k == 'rtod' else 'pyNN.nest'}: "
              + ", ".join(f"{v} {o}" for o, v in sorted(counts[k].items())))
    print(f"not exported by sPyNNaker 7.4.1 or not its behaviour: {len(not_exported)}; "
          f"failing on the chip too (the replica bit-exact): {len(chip)}"
          + (f" ({', '.join(chip)})" if chip else ""))
    print(f"rtod_host.pynn failures in features sPyNNaker 7.4.1 exports: {len(defects)}"
          + (f" ({', '.join(defects)})" if defects else ""))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--examples", type=Path, help="local checkout of SpiNNakerManchester/PyNN8Examples")
    ap.add_argument("--pynn", type=Path, help="local checkout of NeuralEnsemble/PyNN (tag 0.13.0)")
    ap.add_argument("--only", choices=("examples", "scenarios"))
    ap.add_argument("--scripts", help="comma-separated script paths (default: the 20 of SCRIPTS; 'all' adds "
                                      "EXTRA_SCRIPTS)")
    ap.add_argument("--timeout", type=float, default=600.0, help="per script (s) [600]")
    ap.add_argument("--no-nest", action="store_true", help="run rtod_host.pynn only")
    ap.add_argument("--json", type=Path, help="also write the results as JSON")
    a = ap.parse_args(argv)
    out = {}
    if a.only != "scenarios":
        if a.examples is None or not a.examples.is_dir():
            print("error: --examples DIR (a PyNN8Examples checkout) is required", file=sys.stderr)
            return 2
        scripts = SCRIPTS if not a.scripts else (SCRIPTS + EXTRA_SCRIPTS if a.scripts == "all"
                                                  else tuple(a.scripts.split(",")))
        print(f"PyNN8Examples at {a.examples}: {len(scripts)} scripts, import line changed only")
        out["examples"] = run_examples(a.examples, scripts, not a.no_nest, a.timeout)
        print_examples(out["examples"])
    if a.only != "examples":
        if a.pynn is None or not a.pynn.is_dir():
            print("error: --pynn DIR (a PyNN checkout) is required", file=sys.stderr)
            return 2
        print(f"\nPyNN system scenarios from {a.pynn}")
        out["scenarios"] = run_scenarios(a.pynn, a.timeout * 6)
        print_scenarios(out["scenarios"])
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
