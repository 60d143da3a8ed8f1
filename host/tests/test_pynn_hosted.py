"""Network scripts as the host stack's network (rtod_host.pynn.hosted):
the default network is the paper's PyNN script, backend pynn-rtod runs a
user's script in lockstep (rtod demo / scenarios), `rtod snn` and
`rtod host` accept a script, errors name the problem."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyNN")

from rtod_tools import cli_host  # noqa: E402
from rtod_host import cli_snn
from rtod_host.config import HostConfig  # noqa: E402
from rtod_host.pynn import hosted  # noqa: E402
from rtod_host.snn.network import NetworkError  # noqa: E402
from rtod_host.snn.registry import load_network
from rtod_host.snn.reference import constant_isi_train, run_train, run_train_on  # noqa: E402
from rtod_host.snn.registry import make_backend  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TWO = ROOT / "examples" / "two_neuron.py"
SENSORS = ROOT / "examples" / "two_sensors.py"


def test_the_default_network_is_the_papers_script():
    """default_network.toml (the reference backend's fast path) is exactly
    what the default PyNN script describes to; examples/two_neuron.py is
    that script."""
    assert TWO.resolve() == hosted.DEFAULT_SCRIPT
    spec = load_network(TWO)
    assert isinstance(spec, hosted.ScriptNetworkSpec) and spec.reducible
    assert spec.as_dict() == load_network(None).as_dict()
    assert spec.weight_shift == 1  # chosen by the sPyNNaker rule from the script's weights


@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_pynn_rtod_backend_equals_reference_spike_for_spike(mode):
    for isi in (154, 155, 37):
        train = constant_isi_train(isi, 2500)
        b = make_backend("pynn-rtod", load_network(TWO), mode=mode)
        try:
            rec = run_train_on(b, train, 2500)
        finally:
            b.close()
        ref = run_train(train, 2500, mode=mode)
        assert rec.spikes_ms.tolist() == ref.spikes_ms.tolist()
        assert np.array_equal(rec.v, ref.v) and np.array_equal(rec.gsyn_exc, ref.gsyn_exc)
        assert rec.input_spikes_ms.tolist() == train


def test_param_overrides_reach_the_scripts_network():
    over = {"v_thresh": -60.5, "weight_nA": 0.75, "delay_ms": 3.0}
    train = constant_isi_train(60, 2000)
    b = make_backend("pynn-rtod", load_network(TWO, over))
    try:
        rec = run_train_on(b, train, 2000)
    finally:
        b.close()
    ref = run_train(train, 2000, spec=load_network(None, over))
    assert rec.spikes_ms.tolist() == ref.spikes_ms.tolist() and len(ref.spikes_ms) > 0
    assert np.array_equal(rec.v, ref.v)


def test_lockstep_scenario_trace_is_identical_to_the_reference_backend(tmp_path):
    """The paper's script run by the emulator's scheduler (what rtod demo
    does with host.backend = "pynn-rtod"): same events.tsv byte for byte."""
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    out = {}
    for backend, net in (("reference", None), ("pynn-rtod", str(TWO))):
        scn = Scenario.load("e4_arena").with_overrides(duration_s=12.0, host={"backend": backend, "network": net})
        rig = LockstepRig(scn, trace=True, allow_network_scripts=True)   # the test names the script
        rig.run()
        out[backend] = (rig.trace.write_tsv(tmp_path / f"{backend}.tsv").read_bytes(), list(rig.host.out_t))
        rig.host.close()
    assert out["pynn-rtod"] == out["reference"] and len(out["reference"][1]) > 0


def run_cli(argv, capsys):
    p = argparse.ArgumentParser()
    cli_snn.register(p.add_subparsers())
    a = p.parse_args(argv)
    rc = a.func(a)
    o = capsys.readouterr()
    return rc, o.out, o.err


def test_rtod_snn_response_threshold_with_the_script(capsys):
    for isi, fires in ((154, True), (155, False)):
        rc, out, _ = run_cli(["snn", "response", "--backend", "pynn-rtod", "--network", str(TWO),
                              "--isi-ms", str(isi), "--duration-ms", "3000", "--json"], capsys)
        d = json.loads(out)
        assert rc == 0 and d["backend"] == "pynn-rtod"
        assert (d["n_output"] > 0) is fires
        assert d["output_spikes_ms"] == run_train(constant_isi_train(isi, 3000), 3000).spikes_ms.tolist()


def test_two_sensor_example_runs_through_rtod_snn(capsys):
    rc, out, _ = run_cli(["snn", "response", "--backend", "pynn-rtod", "--network", str(SENSORS),
                          "--isi-ms", "100,200", "--duration-ms", "2000", "--json"], capsys)
    d = json.loads(out)
    assert rc == 0 and [o["label"] for o in d["outputs"]] == ["output_left", "output_right"]
    left = run_train(constant_isi_train(100, 2000), 2000).spikes_ms.tolist()
    assert d["outputs"][0]["spikes_ms"] == {"0": left} and left
    assert d["outputs"][1]["spikes_ms"] == {"1": []}  # ISI 200 > 154: silent
    assert d["min_firing_potential_mV"] is None  # not the two-neuron network: no windows
    rc, _, err = run_cli(["snn", "response", "--network", str(SENSORS), "--isi-ms", "100"], capsys)
    assert rc == 2 and "not the two-neuron network" in err and "pynn-rtod" in err


def test_rtod_host_builds_the_script_backend():
    cfg = HostConfig(backend="pynn-rtod", network_file=str(SENSORS), mode="float64")
    b = cli_host.build_backend(cfg)
    try:
        assert b.name == "pynn-rtod" and b.mode == "float64"
        assert [q.label for q in b.outputs] == ["output_left", "output_right"] and b.injector.label == "injector"
    finally:
        b.close()
    with pytest.raises(cli_host.HostError, match="two-neuron"):
        cli_host.build_backend(HostConfig(backend="reference", network_file=str(SENSORS)))


BAD = {
    "no_live_output": ("import rtod_host.pynn as sim\nsim.setup(timestep=1.0)\n"
                       "i = sim.Population(1, sim.external_devices.SpikeInjector(), label='injector')\n",
                       "activates no population for live output"),
    "two_injectors": ("import rtod_host.pynn as sim\nsim.setup(timestep=1.0)\n"
                      "a = sim.Population(1, sim.external_devices.SpikeInjector(), label='a')\n"
                      "b = sim.Population(1, sim.external_devices.SpikeInjector(), label='b')\n"
                      "sim.external_devices.activate_live_output_for(a)\n", "label one 'injector'"),
    "timestep": ("import rtod_host.pynn as sim\nsim.setup(timestep=0.1)\n"
                 "i = sim.Population(1, sim.external_devices.SpikeInjector(), label='injector')\n"
                 "o = sim.Population(1, sim.IF_curr_exp(), label='output')\n"
                 "sim.external_devices.activate_live_output_for(o)\n", "1 ms ticks"),
    "raises": ("import rtod_host.pynn as sim\nsim.setup(timestep=1.0)\nsim.Population(1, sim.IF_curr_exp(cm=-1))\n",
               "cm must be > 0"),
    "runs_and_ends": ("import rtod_host.pynn as sim\nsim.setup(timestep=1.0)\n"
                      "i = sim.Population(1, sim.external_devices.SpikeInjector(), label='injector')\n"
                      "o = sim.Population(1, sim.IF_curr_exp(), label='output')\n"
                      "sim.Projection(i, o, sim.OneToOneConnector(), sim.StaticSynapse(weight=2.0))\n"
                      "sim.external_devices.activate_live_output_for(o)\nsim.run(1000)\nraise SystemExit(3)\n", None),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scripts_give_clear_errors(case, tmp_path):
    text, match = BAD[case]
    p = tmp_path / f"{case}.py"
    p.write_text(text)
    if match is None:
        # sim.run() hands the network over to the rig: what follows never runs
        spec = load_network(p)
        assert spec.reducible and spec.weight_nA == 2.0 and spec.weight_shift == 2
        return
    with pytest.raises(NetworkError, match=match):
        load_network(p)
    with pytest.raises(NetworkError, match="not found"):
        load_network(tmp_path / "missing.py")


def test_hosted_mode_ends_with_the_script():
    """Only the script's own sim.run() hands over; afterwards (even with the
    backend still open) the module runs networks as usual."""
    import rtod_host.pynn as sim

    b = make_backend("pynn-rtod", load_network(TWO))
    b.step()
    sim.setup(timestep=1.0)
    p = sim.Population(1, sim.IF_curr_exp(i_offset=1.0))
    p.record("spikes")
    sim.run(100)
    assert sim.get_current_time() == 100.0 and len(p.get_data().segments[0].spiketrains[0]) > 0
    sim.end()
    b.close()


def _spynnaker_python():
    import importlib.util
    import os
    import sys

    if os.environ.get("RTOD_SPYNNAKER_PYTHON"):
        return os.environ["RTOD_SPYNNAKER_PYTHON"]
    return sys.executable if importlib.util.find_spec("spynnaker") is not None else None


@pytest.mark.skipif(_spynnaker_python() is None, reason="sPyNNaker not installed (set RTOD_SPYNNAKER_PYTHON)")
@pytest.mark.parametrize("example", [TWO, SENSORS], ids=["two_neuron", "two_sensors"])
def test_examples_build_on_spynnaker_with_only_the_import_line_changed(example, tmp_path):
    """The examples on sPyNNaker 7.4.1 itself (virtual board: the network
    and the live connection are built with sPyNNaker's own classes; nothing
    runs - with a receive label a virtual board would wait forever)."""
    import os
    import subprocess

    text = example.read_text()
    lines = [ln for ln in text.splitlines() if ln.startswith("import rtod_host.pynn as sim")]
    assert len(lines) == 1
    board = tmp_path / example.name
    board.write_text(text.replace(lines[0], "import pyNN.spiNNaker as sim"))
    assert sum(a != b for a, b in zip(text.splitlines(), board.read_text().splitlines())) == 1
    (tmp_path / ".spynnaker.cfg").write_text("[Machine]\nmachine_name = None\nversion = 5\nvirtual_board = True\n")
    check = (f"import runpy\nns = runpy.run_path({str(board)!r}, run_name='check')\n"
             "sim = ns['sim']\nprint('MODULE', sim.__name__)\n"
             "print('LABELS', sorted(p.label for p in [ns['injector']] + list(ns.get('outputs') or [ns['output']])))\n"
             "ns['live'].close()\nsim.end()\n")
    p = subprocess.run([_spynnaker_python(), "-c", check], cwd=tmp_path, env=dict(os.environ, HOME=str(tmp_path)),
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert "MODULE pyNN.spiNNaker" in p.stdout and "'injector'" in p.stdout


def test_a_described_scripts_live_connections_close_with_it():
    """load_network(SCRIPT) runs the script to describe its network; the
    live connections it opened end with that network. Left open, the next
    network the process loaded bound them, callbacks and all, and was no
    longer reduced to the reference bank (an e5_corridor rig after this
    file's tests took another path than alone)."""
    from rtod_host.pynn import external_devices as ext

    tri = Path(hosted.__file__).parent / "networks" / "tri_sonar.py"   # e5_corridor's network
    b = make_backend("pynn-rtod", load_network(tri))
    try:
        assert b.reduced   # alone, the three-sonar script runs on the bank
    finally:
        b.close()
    before = ext.last_serial()
    load_network(TWO)   # its script opens a live connection with a callback
    assert ext.last_serial() > before and ext.open_connections(since=before) == []
    b = make_backend("pynn-rtod", load_network(tri))
    try:
        assert b.reduced
    finally:
        b.close()
    assert ext.open_connections(since=before) == []


def test_a_second_engine_network_stops_the_first_with_a_clear_error():
    """The replica's simulator holds one network at a time: a backend run
    on its engine (not reduced) whose network another script replaced says
    so instead of running the other's (it saw none of its spikes), and its
    close leaves the newer network alone."""
    train = constant_isi_train(60, 1500)
    lone = hosted.ScriptBackend(load_network(TWO), reduce_pairs=False)
    try:
        want = run_train_on(lone, train, 1500).spikes_ms.tolist()
    finally:
        lone.close()
    assert want
    old = hosted.ScriptBackend(load_network(TWO), reduce_pairs=False)
    new = hosted.ScriptBackend(load_network(TWO), reduce_pairs=False)
    try:
        with pytest.raises(hosted.ScriptError, match="another network was loaded in this process"):
            run_train_on(old, train, 1500)
        old.close()
        assert run_train_on(new, train, 1500).spikes_ms.tolist() == want
    finally:
        old.close()
        new.close()
