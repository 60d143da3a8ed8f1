"""The two-neuron network replicated per sonar on the reference arithmetic
(rtod_host.snn.bank.ReferenceBank, chosen by rtod_host.pynn.pairs from the
built network): the replica's results tick for tick, its bulk paths
(per-sonar injector schedules, first_spike, the kernel's native loop) equal
to ticking, and only the networks it can run exactly are reduced."""
from __future__ import annotations

import random

import numpy as np
import pytest

pytest.importorskip("pyNN")

from rtod_host.link import MemoryTransport, RobotLink  # noqa: E402
from rtod_host.peer import BridgePeer  # noqa: E402
from rtod_host.pynn import pairs  # noqa: E402
from rtod_host.pynn.hosted import DEFAULT_SCRIPT, ScriptBackend  # noqa: E402
from rtod_host.runtime import HostStack  # noqa: E402
from rtod_host.snn.bank import ReferenceBank  # noqa: E402
from rtod_host.snn.registry import RIG_NETWORKS  # noqa: E402
from rtod_link.protocol import MsgType, encode_datagram, pack_payload  # noqa: E402

TRI = RIG_NETWORKS / "tri_sonar.py"
FIELDS = ("times_ms", "v", "gsyn_exc", "spikes_ms", "input_spikes_ms")
ROBOT = ("192.168.4.1", 8888)


@pytest.fixture(autouse=True)
def _no_stray_connections():
    """Live connections other tests left open bind to any later network
    whose labels fit (the replica's rule), callbacks and all, and keep it
    on the replica: close them."""
    from rtod_host.pynn import external_devices

    for conn in external_devices.open_connections():
        conn.close()


def _kernel():
    return pytest.importorskip("rtod_link.native").load_rig_module("kernel")


def _accelerator(mode):
    k = _kernel()
    return k.fixed_neuron_run if mode == "fixed" else k.float_neuron_run


def _random_inputs(seed, ticks, sonars=3):
    """Per tick the injector neurons that fire (dense enough to make every neuron spike)."""
    rnd = random.Random(seed)
    rates = [rnd.uniform(0.05, 0.5) for _ in range(sonars)]
    return [[j for j in range(sonars) if rnd.random() < rates[j]] for _ in range(ticks)]


def _drive(backend, inputs):
    out = []
    for fire in inputs:
        if fire:
            backend.inject_neurons(fire)
        out.append(list(backend.step()))
    return out, backend.recording()


@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_the_replicated_network_on_the_bank_equals_the_replica_tick_for_tick(mode):
    inputs = _random_inputs(3, 3000)
    got = {}
    for reduce in (True, False):   # one after the other: one PyNN network at a time
        b = ScriptBackend(script=str(TRI), mode=mode, reduce_pairs=reduce)
        try:
            assert b.reduced is reduce and b.sonars == 3
            got[reduce] = _drive(b, inputs)
        finally:
            b.close()
    (out_b, rec_b), (out_e, rec_e) = got[True], got[False]
    assert out_b == out_e
    assert {j for o in out_b for j in o} == {0, 1, 2}   # every sonar's neuron spiked
    for f in FIELDS:
        assert np.array_equal(getattr(rec_b, f), getattr(rec_e, f)), f


@pytest.mark.parametrize("accelerated", [False, True], ids=["python", "native"])
@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_bank_run_idle_with_one_schedule_per_neuron_and_first_spike(mode, accelerated):
    """run_idle(n, [(first_j, period_j)]) is inject_neurons of the neurons
    due at each tick offset, then step(), stopping after the first tick in
    which any spikes (all of them reported); first_spike predicts that tick
    and changes nothing. Random histories, schedules and lengths."""
    rnd = random.Random(11)
    hits = multi = 0
    for _ in range(150):
        pre = _random_inputs(rnd.randrange(1 << 30), rnd.randrange(0, 40))
        n = rnd.randrange(1, 300)
        sch = [(rnd.randrange(0, 30), rnd.randrange(1, 12)) if rnd.random() < 0.8 else (-1, 1) for _ in range(3)]
        a, b = ReferenceBank(3, mode=mode), ReferenceBank(3, mode=mode)
        if accelerated:
            b.set_accelerator(_accelerator(mode))
        for be in (a, b):
            _drive(be, pre)
        want = None
        for i in range(n):
            fire = [j for j, (f, p) in enumerate(sch) if f >= 0 and i >= f and (i - f) % p == 0]
            if fire:
                a.inject_neurons(fire)
            out = a.step()
            if out:
                want = (i, out)
                break
        before = ([x._native[1]() for x in b.neurons], [list(x._ring) for x in b.neurons],
                  [getattr(b.recording(), f).size for f in FIELDS])
        assert b.first_spike(n, sch) == (None if want is None else want[0])
        assert ([x._native[1]() for x in b.neurons], [list(x._ring) for x in b.neurons],
                [getattr(b.recording(), f).size for f in FIELDS]) == before
        assert b.run_idle(n, sch) == want
        hits += want is not None
        multi += want is not None and len(want[1]) > 1
        assert [x.raw_state() for x in a.neurons] == [x.raw_state() for x in b.neurons]
        assert [list(x._ring) for x in a.neurons] == [list(x._ring) for x in b.neurons]
        ra, rb = a.recording(), b.recording()
        for f in FIELDS:
            assert np.array_equal(getattr(ra, f), getattr(rb, f)), f
    assert hits > 50 and multi > 0


def test_a_single_schedule_feeds_the_neurons_inject_feeds():
    a, b = ReferenceBank(3, inject_default=(1,)), ReferenceBank(3, inject_default=(1,))
    b.set_accelerator(_accelerator("fixed"))
    want = None
    for i in range(200):
        if i % 5 == 0:
            a.inject()
        out = a.step()
        if out:
            want = (i, out)
            break
    assert want is not None and want[1] == [1]   # only neuron 1 is fed
    assert b.run_idle(200, (0, 5)) == want
    assert [x.raw_state() for x in a.neurons] == [x.raw_state() for x in b.neurons]
    with pytest.raises(ValueError, match="distinct neurons"):
        ReferenceBank(2, inject_default=(2,))


def _script(tmp_path, extra: str) -> str:
    p = tmp_path / "net.py"
    p.write_text(TRI.read_text() + "\n" + extra + "\n")
    return str(p)


def test_only_networks_the_bank_runs_exactly_are_reduced(tmp_path):
    cases = {
        "": "",
        "output.record('spikes')": "recorded",
        "live.add_receive_callback('output', lambda label, t, ids: None)": "callbacks",
        "sim.Projection(injector, output, sim.AllToAllConnector(), "
        "synapse_type=sim.StaticSynapse(weight=0.5, delay=1.0))": "synapse blocks",
        "output[1:2].set(v_thresh=-60.0)": "v_thresh differ",
    }
    for extra, why in cases.items():
        b = ScriptBackend(script=_script(tmp_path, extra))
        try:
            reason = pairs.why_not(b._state, b._net, [0])
            assert b.reduced is (why == ""), (extra, reason)
            assert why in reason   # "" in everything
            assert (hasattr(b, "first_spike") and hasattr(b, "set_accelerator")) is b.reduced
        finally:
            b.close()
    # the paper's script registers a receive callback: it stays on the replica
    b = ScriptBackend(script=str(DEFAULT_SCRIPT))
    try:
        assert not b.reduced and "callbacks" in pairs.why_not(b._state, b._net, [0])
    finally:
        b.close()


@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_bank_spikes_ahead_are_the_spikes_its_step_by_step_run_gives(mode):
    """spikes_ahead(n, schedules, limit): the (tick offset, neuron) of the
    first `limit` output spikes of n ticks run step by step with every
    injector on its schedule throughout (past each spiking tick), a tick's
    neurons in index order; the bank, its rings and its recording unchanged;
    None without the native loop. Random histories, schedules and lengths."""
    rnd = random.Random(5)
    spikes = multi = truncated = 0
    for _ in range(120):
        pre = _random_inputs(rnd.randrange(1 << 30), rnd.randrange(0, 40))
        n = rnd.randrange(1, 600)
        limit = rnd.choice([1, 3, 8, 1000])
        sch = [(rnd.randrange(0, 30), rnd.randrange(1, 12)) if rnd.random() < 0.8 else (-1, 1) for _ in range(3)]
        a, b = ReferenceBank(3, mode=mode), ReferenceBank(3, mode=mode)
        for be in (a, b):
            _drive(be, pre)
        assert b.spikes_ahead(n, sch, limit) is None   # pure Python: cannot tell
        b.set_accelerator(_accelerator(mode))
        want = []
        for i in range(n):
            fire = [j for j, (f, p) in enumerate(sch) if f >= 0 and i >= f and (i - f) % p == 0]
            if fire:
                a.inject_neurons(fire)
            want += [(i, j) for j in a.step()]
        before = ([x._native[1]() for x in b.neurons], [list(x._ring) for x in b.neurons],
                  [getattr(b.recording(), f).size for f in FIELDS])
        got = b.spikes_ahead(n, sch, limit)
        assert got == want[:limit]
        assert ([x._native[1]() for x in b.neurons], [list(x._ring) for x in b.neurons],
                [getattr(b.recording(), f).size for f in FIELDS]) == before
        spikes += len(got)
        multi += len({i for i, _ in want}) < len(want)
        truncated += len(want) > limit
    assert spikes > 300 and multi > 10 and truncated > 10


def test_the_three_sonar_hosts_spikes_ahead_are_the_datagrams_its_ticks_send():
    """HostStack.outputs_ahead with three sonars (the bank's spikes_ahead:
    OutputSpike, tick and neuron) and RobotLink.sends_ahead on them: the
    heartbeats and SPIKE datagrams, bytes and ticks, that the host's ticks
    then send when nothing arrives."""
    runs = []
    for _ in range(2):
        tr, s = _stack(True)
        for t, (sonar, us) in enumerate([(0, 400), (1, 250), (2, 300)]):
            tr.deliver(_tof_sonar(tr, t, us, sonar), ROBOT)
        s.tick()
        tr.take_sent()
        runs.append((tr, s))
    (_, a), (tb, b) = runs
    try:
        ahead = a.outputs_ahead(a.t_ms + 700, 1000)
        plan = a.link.sends_ahead(a.t_ms + 700, ahead, 1000)
        sent = []
        while b.t_ms < a.t_ms + 700:
            T = b.t_ms
            b.tick()
            sent += [(T, d) for d, _ in tb.take_sent()]
        assert [int(x) for x in ahead] == [T for T in b.out_t if T >= a.t_ms]
        assert [x.neuron for x in ahead] == list(b.out_neuron)[len(a.out_t):]
        assert set(b.out_neuron) == {0, 1, 2}
        assert plan == sent and len(plan) > len(ahead) > 20
    finally:
        a.close()
        b.close()


def _tof_sonar(tr, seq, us, sonar):
    return encode_datagram(MsgType.TOF_SONAR, seq + 1, pack_payload(MsgType.TOF_SONAR, us, 0, sonar),
                           tr.peer.session)


def _stack(accelerated):
    b = ScriptBackend(script=str(TRI))
    assert b.reduced
    if accelerated:
        b.set_accelerator(_accelerator("fixed"))
    tr = MemoryTransport()
    link = RobotLink(tr, ROBOT, session_nonce=iter(range(1, 100)).__next__)
    tr.peer = BridgePeer()
    link.service(0)
    tr.peer.serve(tr, link)
    stack = HostStack(link, b)
    return tr, stack


ARRIVALS = {37: [(0, 900), (1, 2294)], 400: [(2, 300)], 900: [(0, 5000), (1, 150)]}


def _run(scheduled: bool, accelerated: bool, end: int = 2500):
    tr, s = _stack(accelerated)
    seq = 0
    try:
        assert s.runs_injections and s.sonars == 3
        while s.t_ms < end:
            for sonar, us in ARRIVALS.get(s.t_ms, ()):
                tr.deliver(_tof_sonar(tr, seq, us, sonar), ROBOT)
                seq += 1
            nxt = min([k for k in ARRIVALS if k > s.t_ms] + [end])
            if scheduled and s.t_ms not in ARRIVALS and s.t_ms < s.link.next_due_ms():
                p, spikes = s.next_output_ms(nxt), len(s.out_t)
                assert s.run_scheduled(nxt - s.t_ms) >= 1
                if len(s.out_t) > spikes:   # it stopped after an output spike: the predicted one
                    assert p == s.t_ms - 1 == s.out_t[-1]
                else:
                    assert p is None or p >= s.t_ms
            else:
                s.tick()
        rec = s.backend.recording()
        return (list(s.inj_t), list(s.out_t), list(s.out_neuron), s.injector.spikes,
                [d for d, _ in tr.take_sent()], s.link.counters(), [getattr(rec, f).tolist() for f in FIELDS])
    finally:
        s.close()


@pytest.mark.parametrize("accelerated", [False, True], ids=["python", "native"])
def test_host_stack_runs_the_sonars_scheduled_as_it_ticks(accelerated):
    """HostStack.run_scheduled on the three-sonar network (one schedule per
    sonar's injector, ToFs changing between runs): the ticks' timelines,
    datagrams and recording exactly."""
    ticked = _run(False, False)
    bulk = _run(True, accelerated)
    assert bulk == ticked
    inj, out, neurons = ticked[:3]
    assert len(inj) > 100 and len(out) > 20 and set(neurons) == {0, 1, 2}


@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_e5_corridor_on_the_bank_fast_forwarded_equals_the_engine_stepped(mode, tmp_path):
    """The three-sonar robot in lockstep (what e5_corridor runs): the bank
    with fast-forward (the native loop, the host across its injections, the
    robot run ahead of the predicted spikes) and the replica's engine without
    give the same events.tsv byte for byte."""
    from rtod_emu.scenario import Scenario
    from rtod_tools.cosim import LockstepRig

    out = {}
    for reduce, ff in ((True, True), (False, False)):
        scn = Scenario.load("e5_corridor").with_overrides(duration_s=20.0, host={"mode": mode})
        be = ScriptBackend(script=str(TRI), mode=mode, reduce_pairs=reduce)
        try:
            assert be.reduced is reduce
            rig = LockstepRig(scn, trace=True, fast_forward=ff, backend=be)
            rig.run()
            out[reduce] = (rig.trace.write_tsv(tmp_path / f"{reduce}.tsv").read_bytes(), list(rig.host.out_neuron))
        finally:
            be.close()
    assert out[True] == out[False]
    assert len(set(out[True][1])) >= 2   # spikes of more than one sonar
