"""sPyNNaker's live I/O API on rtod_host.pynn: SpikeInjector,
activate_live_output_for, SpynnakerLiveSpikesConnection, in lockstep and in
real time (no wall-clock assertions: real-time runs are checked by replaying
what arrived through the reference backend)."""
from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("pyNN")

import rtod_host.pynn as sim  # noqa: E402
from rtod_host.snn.network import DEFAULT_CELL  # noqa: E402
from rtod_host.snn.reference import constant_isi_train, run_train  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ext = sim.external_devices


def live_network(realtime=None, send_labels=("injector",), receive_labels=("output",)):
    sim.setup(timestep=1.0, realtime=realtime)
    conn = ext.SpynnakerLiveSpikesConnection(receive_labels=list(receive_labels), send_labels=list(send_labels),
                                             local_port=None)
    inj = sim.Population(1, ext.SpikeInjector(database_notify_port_num=conn.local_port), label="injector")
    out = sim.Population(1, sim.IF_curr_exp(**DEFAULT_CELL), label="output")
    sim.Projection(inj, out, sim.OneToOneConnector(), sim.StaticSynapse(weight=1.0, delay=1.0),
                   receptor_type="excitatory")
    ext.activate_live_output_for(out, database_notify_port_num=conn.local_port)
    return conn, inj, out


def test_lockstep_live_spikes_give_the_reference_output():
    conn, inj, out = live_network(realtime=False)
    got, no_time, inits = [], [], []
    started = threading.Event()
    conn.add_receive_callback("output", lambda label, t, ids: got.append((label, t, ids)))
    conn.add_receive_no_time_callback("output", lambda label, i, payload: no_time.append((label, i, payload)))
    conn.add_init_callback("injector", lambda *a: inits.append(a))
    conn.add_start_resume_callback("injector", lambda label, c: started.set())
    train = constant_isi_train(20, 600)
    for k in train:
        sim.run_until(k + 1)  # ticks up to k computed
        conn.send_spike("injector", 0)  # arrives during tick k -> acts at k + 1
    sim.run_until(600)
    ref = run_train(train, 600)
    assert [t for _, t, _ in got] == ref.spikes_ms.tolist() and len(got) > 5
    assert all(label == "output" and ids == [0] for label, _, ids in got)
    assert no_time == [("output", 0, None)] * len(got)
    assert inits == [("injector", 1, 21.0, 1.0)]  # (label, n_neurons, run_time_ms of the first run, timestep)
    assert started.wait(10)  # start/resume callbacks run on their own thread, as on sPyNNaker
    conn.close()
    sim.end()


def test_send_spikes_during_a_run_from_another_thread_in_real_time():
    conn, inj, out = live_network()
    inj.record("spikes")
    out.record("spikes")
    got = []
    conn.add_receive_callback("output", lambda label, t, ids: got.append(t))

    def sender(label, c):
        for _ in range(12):
            time.sleep(0.015)
            c.send_spikes(label, [0])
    conn.add_start_resume_callback("injector", sender)
    sim.run(350)  # real time: a live connection is bound
    injected = [int(t) for t in inj.get_data().segments[0].spiketrains[0].magnitude]
    outputs = [int(t) for t in out.get_data().segments[0].spiketrains[0].magnitude]
    conn.close()
    sim.end()
    assert len(injected) >= 10
    # whatever ticks the spikes landed on, the output is the reference's for that train
    assert outputs == run_train(injected, 350).spikes_ms.tolist() and outputs
    assert got == outputs


def test_request_stop_ends_run_forever():
    conn, inj, out = live_network()

    def sender(label, c):
        for _ in range(5):
            time.sleep(0.01)
            c.send_spike(label, 0)
        ext.request_stop()
    conn.add_start_resume_callback("injector", sender)
    ext.run_forever()
    assert sim.get_current_time() > 0
    conn.close()
    sim.end()


def test_live_labels_and_ids_are_checked():
    conn, inj, out = live_network(realtime=False, send_labels=("injektor",))
    with pytest.raises(sim.ConfigurationError, match="injektor"):
        sim.run(1)
    with pytest.raises(sim.ConfigurationError, match="not one of this connection's labels"):
        conn.add_receive_callback("outptu", lambda *a: None)
    with pytest.raises(sim.ConfigurationError, match="send labels"):
        conn.send_spike("output", 0)
    conn.close()
    sim.end()
    conn, inj, out = live_network(realtime=False)
    with pytest.raises(ValueError, match="outside population 'injector'"):
        conn.send_spike("injector", 3)
    conn.close()
    sim.end()
    sim.setup(timestep=1.0, realtime=False)
    conn = ext.SpynnakerLiveSpikesConnection(receive_labels=["output"], local_port=None)
    sim.Population(1, sim.IF_curr_exp(), label="output")  # never activated for live output
    with pytest.raises(sim.ConfigurationError, match="not activated for live output"):
        sim.run(1)
    conn.close()
    sim.end()


@pytest.mark.realtime
def test_paper_script_in_real_time_against_rtod_emu():
    """examples/two_neuron.py as a program (the paper's host) against the
    emulated robot; its output is the reference's for what it injected, and
    its spikes reached the robot's spike line."""
    from rtod_tools.rig import free_udp_port

    robot_port = free_udp_port("127.0.0.1")
    host_port = free_udp_port("127.0.0.1")
    robot = ["--scenario", "e1_threshold", "--firmware", "romeo_ble_test", "--bind", f"127.0.0.1:{robot_port}",
             "--host", f"127.0.0.1:{host_port}", "--duration", "6", "--json"]
    paper_host = [str(ROOT / "examples" / "two_neuron.py"), "--robot", f"127.0.0.1:{robot_port}",
                  "--bind", f"127.0.0.1:{host_port}", "--duration", "3", "--synth-tof", "1177", "--json"]
    with subprocess.Popen([sys.executable, "-m", "rtod_tools.cli", "emu", *robot], stdout=subprocess.PIPE,
                          stderr=subprocess.DEVNULL, text=True) as emu:
        try:
            host = subprocess.run([sys.executable, *paper_host], capture_output=True, text=True, timeout=60)
            emu_out = emu.communicate(timeout=60)[0]
        except BaseException:
            emu.kill()
            raise
    assert host.returncode == 0, host.stderr
    h = json.loads(host.stdout)
    inj = [int(t) for t in h["injector_spikes_ms"]]
    out = [int(t) for t in h["output_spikes_ms"]]
    assert h["tof_received"] > 3 and len(inj) > 20 and len(out) > 10
    assert out == run_train(inj, 3000).spikes_ms.tolist()
    assert [t for t, _ in h["sent"]] == out
    assert json.loads(emu_out)["spike_pulses"] >= len(out) - 2  # the last ones may still be in flight
