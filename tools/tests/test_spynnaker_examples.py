"""tools/spynnaker_examples.py on small stand-ins for its two checkouts
(the real ones are not in the repository; docs/snn.md has the real run):
the import line is the only change, spike counts of both simulators are
printed side by side, a NotImplementedError is reported as such, and PyNN's
scenario layout runs with both simulators."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

TOOL = Path(__file__).resolve().parents[1] / "spynnaker_examples.py"

SCRIPT = '''"""A sPyNNaker-style script."""
import pyNN.spiNNaker as p

p.setup(timestep=1.0, n_boards_required=1)
p.set_number_of_neurons_per_core(p.IF_curr_exp, 10)
src = p.Population(1, p.SpikeSourceArray(spike_times=[[5.0, 25.0, 45.0]]), label="src")
cells = p.Population(3, p.IF_curr_exp, label="cells")
p.Projection(src, cells, p.AllToAllConnector(), p.StaticSynapse(weight=20.0, delay=1.0))
cells.record("spikes")
p.run(60)
print("simulated with", p.name())
p.end()
'''

MISSING = '''import pyNN.spiNNaker as sim
sim.setup(timestep=1.0)
sim.Population(1, sim.extra_models.IFCondExpStoc())
sim.run(10)
'''

SCENARIO = '''from .fixtures import run_with_simulators


@run_with_simulators("nest", "neuron")
def test_one_cell(sim):
    sim.setup(timestep=0.1)
    p = sim.Population(1, sim.IF_curr_exp(i_offset=1.0))
    p.record("spikes")
    sim.run(100.0)
    assert len(p.get_data().segments[0].spiketrains[0]) > 1
    sim.end()


@run_with_simulators("neuron", "brian2")
def test_not_for_nest(sim):
    sim.setup(timestep=0.1)
    sim.Population(1, sim.HH_cond_exp())


@run_with_simulators("nest")
def test_wrong(sim):
    assert sim.__name__ == "pyNN.nest", "a failure of the replica's"
'''


def _run(*args):
    return subprocess.run([sys.executable, str(TOOL), *args], capture_output=True, text=True, timeout=600)


def test_scripts_side_by_side(tmp_path):
    ex = tmp_path / "PyNN8Examples"
    (ex / "examples").mkdir(parents=True)
    (ex / "examples" / "chain.py").write_text(SCRIPT)
    (ex / "examples" / "stoc.py").write_text(MISSING)
    r = _run("--examples", str(ex), "--only", "examples", "--scripts", "examples/chain.py,examples/stoc.py")
    assert r.returncode == 0, r.stderr
    # 3 cells x 3 inputs x 3 spikes each (20 nA, tau_refrac 0.1 ms), the same on both simulators
    assert "| examples/chain.py | ok | 27 | ok | 27 |" in r.stdout
    assert "| examples/stoc.py | NotImplementedError: extra_models.IFCondExpStoc is not implemented" in r.stdout
    assert "1 of 2 run to the end, 1 stop with a NotImplementedError" in r.stdout
    # nothing of the checkout was changed
    assert (ex / "examples" / "chain.py").read_text() == SCRIPT


def test_scenarios_run_on_both(tmp_path):
    sc = tmp_path / "PyNN" / "test" / "system" / "scenarios"
    sc.mkdir(parents=True)
    (sc / "__init__.py").write_text("")
    (sc / "fixtures.py").write_text("raise RuntimeError('replaced by the tool')\n")
    (sc / "test_one.py").write_text(SCENARIO)
    r = _run("--pynn", str(tmp_path / "PyNN"), "--only", "scenarios")
    assert r.returncode == 0, r.stderr
    assert "| test_one::test_one_cell | passed | passed | pass |" in r.stdout
    # every scenario runs on rtod_host.pynn, also those PyNN marks for other simulators only
    assert "| test_one::test_not_for_nest | failed | not marked for NEST | not exported: HH_cond_exp |" in r.stdout
    assert "| test_one::test_wrong | failed | passed | FAIL (the replica's): AssertionError: a failure" in r.stdout
    assert "rtod_host.pynn: 2 failed, 1 passed" in r.stdout and "pyNN.nest: 2 passed" in r.stdout
    assert "features sPyNNaker 7.4.1 exports: 1 (test_one::test_wrong)" in r.stdout


def test_missing_checkout_is_a_clear_error(tmp_path):
    r = _run("--examples", str(tmp_path / "nope"), "--only", "examples")
    assert r.returncode == 2 and "error: --examples DIR" in r.stderr and "Traceback" not in r.stderr
