"""The host's heartbeats sent by the kernel's robot run (emu/kernel/host_beats.h,
tools/rtod_tools/cosim.py): the network's draws from the kernel's stream
equal the Python model's, HostBeats' port of UdpNetwork.send gives the same
arrivals, payloads and counters, the link's heartbeats and spikes known
ahead are the bytes it sends, and a rig whose robot runs send the heartbeats gives
the run of the Python path, record for record."""
from __future__ import annotations

import hashlib
import random

import pytest

from rtod_emu.models import UdpNetwork
from rtod_link.native import load_rig_module
from rtod_emu.robot import HOST_ADDR, ROBOT_ADDR
from rtod_emu.scenario import Scenario
from rtod_host.link import MemoryTransport, RobotLink
from rtod_host.peer import BridgePeer
from rtod_tools.cosim import LockstepRig, _ip_int

K = load_rig_module("kernel")
MS = 1_000_000
FAULTS = dict(latency_ns=2 * MS, jitter_ns=1 * MS, loss=0.15, duplicate=0.25, reorder=0.2, corrupt=0.2,
              loss_to={ROBOT_ADDR: 0.1}, cuts_to={ROBOT_ADDR: [(40 * MS, 55 * MS)]})
# the WiFi effect the kernel has ported: stalls (overlapping ones merge), held or dropping
STALLS = [{}, {"stalls": [(20 * MS, 10 * MS), (25 * MS, 30 * MS), (200 * MS, 40 * MS)], "stall_mode": "hold"},
          {"stalls": [(20 * MS, 10 * MS), (300 * MS, 80 * MS)], "stall_mode": "drop"}]


def entries(net: UdpNetwork) -> list[tuple]:
    """What is in flight, in delivery order: (arrival, order, src, dst, payload, sent, copy)."""
    return [(a, o, d.src, d.dst, d.payload, d.sent_ns, d.copy) for a, o, d in sorted(net._queue)]


def counters(net: UdpNetwork) -> dict:
    return {k: vars(c) for k, c in net.stats.items()}


@pytest.mark.parametrize("stalls", STALLS)
@pytest.mark.parametrize("seed", [0, 7, 2 ** 40 + 3])
def test_the_kernels_stream_draws_what_the_python_model_draws(seed, stalls):
    py = UdpNetwork(seed=seed, **FAULTS, **stalls)
    nat = UdpNetwork(seed=seed, **FAULTS, **stalls)
    py._rng.random()                     # a stream already under way continues where it stands
    nat._rng.random()
    nat.attach_stream(K.NetStream())
    rng = random.Random(seed + 1)
    for i in range(400):
        src, dst = (HOST_ADDR, ROBOT_ADDR) if i % 3 else (ROBOT_ADDR, HOST_ADDR)
        payload = bytes(rng.randrange(256) for _ in range(rng.choice((0, 1, 17, 30))))
        t = i * 250_000
        py.send(t, src, dst, payload)
        nat.send(t, src, dst, payload)
    assert entries(py) == entries(nat)
    assert counters(py) == counters(nat)
    assert nat._stream.rng.getstate() == py._rng.getstate()      # the same draws, word for word
    assert nat._stream.wifi.getstate() == py._wrng.getstate()
    assert sum(c["corrupted"] for c in counters(py).values()) > 10   # every fault taken
    assert sum(c["reordered"] for c in counters(py).values()) > 10
    assert sum(c["duplicated"] for c in counters(py).values()) > 10
    assert counters(py)[(HOST_ADDR, ROBOT_ADDR)]["cut_lost"] > 0


def host_beats(net: UdpNetwork):
    lo, hi = net.reorder_delay_ns
    return K.HostBeats(net._stream, net.latency_ns, net.jitter_ns, net.loss_for(ROBOT_ADDR), net.duplicate,
                       net.reorder, lo, hi, net.corrupt, net.cuts_to.get(ROBOT_ADDR, []), _ip_int(HOST_ADDR[0]),
                       HOST_ADDR[1], net.draws_wifi, net.stall_windows(), net.stall_mode == "hold")


@pytest.mark.parametrize("stalls", STALLS)
def test_host_beats_sends_as_the_network_model_sends_interleaved_with_its_sends(stalls):
    """Heartbeats sent by HostBeats between the Python model's own sends (the
    other direction) leave the network as if the model had sent all of them."""
    py = UdpNetwork(seed=11, **FAULTS, **stalls)
    nat = UdpNetwork(seed=11, **FAULTS, **stalls)
    nat.attach_stream(K.NetStream())
    beats = host_beats(nat)
    rng = random.Random(5)
    t = 0
    for burst in range(60):
        up = bytes(rng.randrange(256) for _ in range(20))
        py.send(t, ROBOT_ADDR, HOST_ADDR, up)
        nat.send(t, ROBOT_ADDR, HOST_ADDR, up)
        hb_t = [t + (k + 1) * MS for k in range(rng.randrange(4))]
        hb = [bytes(rng.randrange(256) for _ in range(25)) for _ in hb_t]
        for ti, d in zip(hb_t, hb):
            py.send(ti, HOST_ADDR, ROBOT_ADDR, d)
        beats.plan(hb_t, hb, nat._order)
        beats.send_before(t + 10 * MS)
        assert beats.sent == len(hb_t)
        nat.sent_by_kernel(HOST_ADDR, ROBOT_ADDR, beats)
        t += 10 * MS
    assert entries(py) == entries(nat)
    assert counters(py) == counters(nat)
    assert (nat._order, nat._n_sent) == (py._order, py._n_sent)
    assert nat._stream.wifi.getstate() == py._wrng.getstate()
    if stalls:
        down = counters(py)[(HOST_ADDR, ROBOT_ADDR)]
        assert down["stalled" if stalls["stall_mode"] == "hold" else "stall_lost"] > 0


def test_host_beats_sends_only_what_was_sent_before_the_instant():
    net = UdpNetwork(seed=3, latency_ns=2 * MS, jitter_ns=0)
    net.attach_stream(K.NetStream())
    beats = host_beats(net)
    beats.plan([100 * MS, 200 * MS], [b"a" * 20, b"b" * 20], net._order)
    beats.send_before(200 * MS)
    assert beats.sent == 1
    assert [(a, s, p) for a, _, s, _, p in beats.in_flight()] == [(102 * MS, 100 * MS, b"a" * 20)]
    with pytest.raises(ValueError, match="ascend"):
        beats.plan([2, 1], [b"", b""], 0)


def open_link(key):
    tr = MemoryTransport()
    link = RobotLink(tr, ROBOT_ADDR, key=key, session_nonce=iter(range(1, 1000)).__next__)
    peer = BridgePeer(key=key)
    link.service(0)
    peer.serve(tr, link)
    assert link.session_open
    return tr, link


@pytest.mark.parametrize("key", [None, b"k" * 16])
def test_the_sends_known_ahead_are_the_bytes_the_link_sends(key):
    tr_a, a = open_link(key)
    tr_b, b = open_link(key)
    tr_a.take_sent()
    tr_b.take_sent()
    a.tof_ack = b.tof_ack = 77
    spikes = [57, 200, 201, 340, 420]
    ahead = a.sends_ahead(350, spikes, 8)
    assert [T for T, _ in ahead] == [57, 100, 200, 200, 201, 300, 340]   # a tick's heartbeat before its spike
    assert a.sends_ahead(350, spikes, 3) == ahead[:3]
    assert a.sends_ahead(350, spikes, 8) == ahead   # again, from the cache: the same bytes
    for T in range(1, 350):
        b.service(T)
        if T in spikes:
            b.send_spike(T, 0)
    assert [d for d, _ in tr_b.take_sent()] == [d for _, d in ahead]
    assert tr_a.take_sent() == []        # nothing sent, nothing changed
    assert a.tx_seq == b.tx_seq - len(ahead)
    a.tap = lambda *args: None
    assert not a.sends_known(1) and a.sends_ahead(1000, [], 4) == []   # a tap sees every datagram


def events_and_summary(rig, tmp_path, name):
    s = rig.run()
    # how the run was cut into kernel calls (passes the fast-forward skipped, quanta
    # stepped) and its speed differ; everything the run did is the same
    for k in ("wall_time_s", "speed_x_realtime", "time_breakdown_s", "quanta_stepped", "passes_skipped"):
        s.pop(k)
    return hashlib.sha256(rig.trace.write_tsv(tmp_path / name).read_bytes()).hexdigest(), s


@pytest.mark.parametrize("links", [None, {"udp": {"loss": 0.1, "duplicate": 0.1, "reorder": 0.1, "corrupt": 0.05}}])
def test_robot_runs_across_the_heartbeats_give_the_python_paths_run(tmp_path, links):
    scn = Scenario.load("e4_arena").with_overrides(duration_s=12.0, **({"links": links} if links else {}))
    kernel = LockstepRig(scn)
    assert kernel._beats is not None
    python = LockstepRig(scn)
    python._beats = None                 # the host's ticks send every heartbeat
    stepped = LockstepRig(scn, fast_forward=False)
    a = events_and_summary(kernel, tmp_path, "a.tsv")
    b = events_and_summary(python, tmp_path, "b.tsv")
    c = events_and_summary(stepped, tmp_path, "c.tsv")
    assert a == b
    assert a[0] == c[0]
    c = kernel.host.link.counters()
    assert c["tx_heartbeats"] >= 110 and kernel.kernel_sends > c["tx_heartbeats"] // 2
    assert c["tx_spikes"] >= 1
    assert python.kernel_sends == 0


def test_the_stalls_scenario_runs_across_its_stalls_as_the_python_path(tmp_path):
    scn = Scenario.load("wifi_stall")
    kernel = LockstepRig(scn)
    assert kernel._beats is not None
    python = LockstepRig(scn)
    python._beats = None
    assert events_and_summary(kernel, tmp_path, "a.tsv") == events_and_summary(python, tmp_path, "b.tsv")
    down = kernel.net.stats[(HOST_ADDR, ROBOT_ADDR)]
    assert down.stalled > 0 and kernel.kernel_sends > down.sent // 2


def test_a_network_with_a_tail_delay_keeps_the_python_path(tmp_path):
    scn = Scenario.load("wifi_stall").with_overrides(duration_s=1.0, links={"udp": {"tail": "lognormal",
                                                                                    "tail_ms": 1.0,
                                                                                    "tail_shape": 0.5}})
    rig = LockstepRig(scn)
    assert rig._beats is None
    stepped = LockstepRig(scn, fast_forward=False)
    assert events_and_summary(rig, tmp_path, "a.tsv")[0] == events_and_summary(stepped, tmp_path, "b.tsv")[0]
    assert rig.kernel_sends == 0 and rig.host.link.tx_heartbeats >= 9
    assert rig.net.stats[(HOST_ADDR, ROBOT_ADDR)].tail_delayed > 0


@pytest.mark.parametrize("mode", ["fixed", "float64"])
@pytest.mark.parametrize("tof_us", [300, 600, 900])
def test_the_spikes_ahead_are_the_ticks_the_host_then_spikes_at(mode, tof_us):
    """HostStack.outputs_ahead (the reference backend's spikes_ahead: the
    native tick loop continued past each spike, the injector on schedule)
    predicts the output spikes the host's ticks then give, tick for tick."""
    from rtod_host.runtime import HostStack
    from rtod_host.snn.reference import ReferenceBackend

    def stack():
        be = ReferenceBackend(mode=mode)
        be.set_accelerator(K.fixed_neuron_run if mode == "fixed" else K.float_neuron_run)
        tr = MemoryTransport()
        h = HostStack(RobotLink(tr, ROBOT_ADDR), be, send_spikes=False)
        h.injector.set_tof(tof_us)
        return h

    a, b = stack(), stack()
    for h in (a, b):
        for _ in range(37):
            h.tick()
    ahead = a.outputs_ahead(a.t_ms + 900, 1000)
    assert a.t_ms == 37 and len(a.out_t) == len(b.out_t)    # nothing changed
    while b.t_ms < 37 + 900:
        b.tick()
    assert ahead == [T for T in b.out_t if T >= 37]
    assert len(ahead) >= 2                                   # spikes after the first predicted too
    assert a.outputs_ahead(a.t_ms + 900, 1) == ahead[:1]
    assert a.outputs_ahead(a.t_ms, 3) == []


def test_the_summarys_decisions_are_the_runs_computed_once(monkeypatch):
    from rtod_emu import decisions as dec

    calls = []
    real = dec.from_trace
    monkeypatch.setattr(dec, "from_trace", lambda *a: calls.append(1) or real(*a))
    rig = LockstepRig(Scenario.load("e4_arena").with_overrides(duration_s=6.0))
    s = rig.run()
    assert len(calls) == 1                 # run() for the trace records; summary() reused them
    rig._decided = None
    assert rig.summary()["decisions"] == s["decisions"] and len(calls) == 2
    assert s["decisions"]["by_kind"]["maxhits"]["count"] > 10
    rig.run(duration_s=7.0)                # the run goes on: computed again, once
    assert len(calls) == 3


def test_a_link_sending_elsewhere_keeps_the_python_path():
    """HostBeats sends to the robot's address: a link pointed elsewhere (a
    test's foreign robot) has its heartbeats sent by the host's ticks."""
    rig = LockstepRig(Scenario.load("e1_threshold").with_overrides(duration_s=1.5))
    rig.run(duration_s=0.5)
    sent = rig.kernel_sends
    hb = rig.host.link.tx_heartbeats
    rig.host.link.robot = ("192.168.4.99", 8888)
    rig.run()
    assert rig.kernel_sends == sent and rig.host.link.tx_heartbeats >= hb + 9
    assert rig.net.stats[(HOST_ADDR, ("192.168.4.99", 8888))].sent >= 9
