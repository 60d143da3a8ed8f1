"""The host's heartbeats sent by the kernel's robot run (emu/kernel/host_beats.h,
tools/rtod_tools/cosim.py): the network's draws from the kernel's stream
equal the Python model's, HostBeats' port of UdpNetwork.send gives the same
arrivals, payloads and counters, the link's heartbeats and spikes known
ahead are the bytes it sends, and a rig whose robot runs send the heartbeats gives
the run of the Python path, record for record."""
from __future__ import annotations

import hashlib
import random
import struct

import pytest

from rtod_emu.models import UdpNetwork
from rtod_link.native import load_rig_module
from rtod_emu.robot import HOST_ADDR, ROBOT_ADDR
from rtod_emu.scenario import Scenario
from rtod_host.link import MemoryTransport, RobotLink
from rtod_host.peer import BridgePeer
from rtod_link import protocol
from rtod_link.protocol import MsgType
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
    """A RobotLink on a MemoryTransport, its session opened by a BridgePeer:
    (transport, link, peer)."""
    tr = MemoryTransport()
    link = RobotLink(tr, ROBOT_ADDR, key=key, session_nonce=iter(range(1, 1000)).__next__)
    peer = BridgePeer(key=key)
    link.service(0)
    peer.serve(tr, link)
    assert link.session_open
    return tr, link, peer


@pytest.mark.parametrize("key", [None, b"k" * 16])
def test_the_sends_known_ahead_are_the_bytes_the_link_sends(key):
    tr_a, a, _ = open_link(key)
    tr_b, b, _ = open_link(key)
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
    real = dec.from_trace_columns   # the rig derives them as columns
    monkeypatch.setattr(dec, "from_trace_columns", lambda *a: calls.append(1) or real(*a))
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


# ------------------------------------------------------------------ the host's ticks in the kernel (follow)

def zeros(t: MsgType) -> bytes:
    return bytes(struct.calcsize(protocol.PAYLOAD_FORMATS[t]))


def followed_host(mode: str = "fixed", key=None):
    """A host stack on the reference backend (the native tick loop), its
    session open with a BridgePeer, 10 ticks run, one telemetry datagram
    accepted; the peer to encode the robot's datagrams with."""
    from rtod_host.runtime import HostStack
    from rtod_host.snn.reference import ReferenceBackend

    tr, link, peer = open_link(key)
    be = ReferenceBackend(mode=mode)
    be.set_accelerator(K.fixed_neuron_run if mode == "fixed" else K.float_neuron_run)
    host = HostStack(link, be)
    tr.deliver(peer.encode(MsgType.BRIDGE_STATUS, zeros(MsgType.BRIDGE_STATUS)), ROBOT_ADDR)
    for _ in range(10):
        host.tick()
    tr.take_sent()
    assert link.tracker.last is not None
    return tr, host, peer


def tof(peer, tof_us: int, tof_seq: int) -> bytes:
    return peer.encode(MsgType.TOF, protocol.pack_payload(MsgType.TOF, tof_us, tof_seq))


def python_sends(tr, host, arrivals, end_ms: int) -> list[tuple[int, bytes]]:
    """The host's own ticks up to end_ms, each arrival handed to it at the
    first tick that sees it: what it sends, [(t_ns, datagram)]."""
    out = []
    pending = sorted(arrivals, key=lambda a: a[0])
    while host.t_ms < end_ms:
        T = host.t_ms
        while pending and pending[0][0] <= T * MS:
            tr.deliver(pending.pop(0)[1], ROBOT_ADDR)
        host.tick()
        out += [(T * MS, d) for d, _ in tr.take_sent()]
    return out


def kernel_legs(host, arrivals, until_ms: int = 2 ** 40, max_per_tick: int = 1000):
    """HostBeats following the host as it stands (cosim's _reference_neurons
    and the link's state, as the rig hands them over), the up leg taking
    `arrivals` [(arrival_ns, datagram)] as already in flight."""
    from rtod_host.link import RECORD_ONLY, SESSION_SEQ_LIMIT
    from rtod_tools.cosim import _reference_neurons

    net = UdpNetwork(seed=1, latency_ns=2 * MS, jitter_ns=0)
    net.attach_stream(K.NetStream())
    down = host_beats(net)
    up = K.HostBeats(net._stream, 2 * MS, 0, 0.0, 0.0, 0.0, 0, 0, 0.0, [], _ip_int(ROBOT_ADDR[0]), ROBOT_ADDR[1])
    link, inj = host.link, host.injector
    down.follow(*_reference_neurons(host.backend, 1), [(inj.last_ms, inj.isi_ticks)], link.session, link.tx_seq,
                SESSION_SEQ_LIMIT, link.next_due_ms(), link.heartbeat_ms, link.tof_ack, host.send_spikes, until_ms,
                0)
    up.plan([], [], 0)
    up.expect(_ip_int(ROBOT_ADDR[0]), ROBOT_ADDR[1], _ip_int(HOST_ADDR[0]), HOST_ADDR[1],
              sorted(int(t) for t in RECORD_ONLY), link.tracker.last, protocol.SEQ_JUMP_MAX, until_ms * MS)
    tr = link.tracker
    up.expect_receipts(link.session, [(t, i, d) for i, (t, d) in enumerate(arrivals)], tr.first, tr.last, tr.window,
                       max_per_tick, 2 * MS, 2 * MS)
    return down, up


def kernel_sends(down, up, start_ms: int, end_ms: int, python: list | None = None) -> list[tuple[int, bytes]]:
    """The kernel's run of the host's ticks from start_ms to end_ms, moved
    as run_quanta moves it (to its next send or receipt, then that tick);
    with `python` (the host's own sends), every predicted next send checked
    against them: none skipped, none early."""
    t = start_ms * MS
    while t < end_ms * MS:
        nxt = down.next_send()
        act = max(t, min(nxt, up.next_receipt_ns(), end_ms * MS))
        if python is not None:
            assert not [s for s, _ in python if t <= s < act], "a send before the kernel's predicted next one"
            if nxt == act < end_ms * MS:
                assert nxt in [s for s, _ in python], f"a send predicted at {nxt} ns the host does not make"
        t = min(act + MS, end_ms * MS)
        down.send_before(t, up)
    return [(s, bytes(d)) for s, d in down.sent_datagrams()]


@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_the_kernels_host_ticks_send_the_python_hosts_spikes_and_heartbeats(mode):
    """A run of the host's ticks in the kernel (HostBeats.follow), ToFs
    arriving mid-run that change the injector's rate (a closer obstacle: the
    next injection comes sooner, the neuron spikes; then far again, a
    duplicate, one reordered behind the newest, telemetry between): the
    SPIKEs and heartbeats the host's own Python ticks send, byte for byte at
    the same instants, each predicted as the next send before it."""
    tr, host, peer = followed_host(mode)
    dgrams = [tof(peer, 5000, 1), tof(peer, 250, 2), tof(peer, 400, 3)]
    tlm = peer.encode(MsgType.TLM_MOTOR, zeros(MsgType.TLM_MOTOR))
    late = tof(peer, 300, 4)
    newer = tof(peer, 5883, 5)
    arrivals = [(37_400_000, dgrams[0]), (120 * MS, dgrams[1]), (120 * MS + 1, dgrams[1]),   # a duplicate
                (260_500_000, tlm), (400 * MS, newer), (401 * MS, late),                       # reordered
                (700 * MS, dgrams[2])]
    down, up = kernel_legs(host, arrivals)
    ref = python_sends(tr, host, arrivals, 1000)
    got = kernel_sends(down, up, 10, 1000, ref)
    assert got == ref
    kinds = [d[3] for _, d in got]
    assert kinds.count(MsgType.SPIKE) == down.spikes_sent >= 5
    assert kinds.count(MsgType.CMD_HEARTBEAT) == down.beats_sent == 9   # ticks 100 .. 900
    # (the ToF sent third arrives last: reordered too, and sets the rate)
    assert host.link.counters()["reordered"] == 2 and host.link.counters()["duplicate"] == 1
    assert up.diverge_tick >= 2 ** 62   # everything followed
    # the rate changes moved the injections: a kernel that did not take the ToFs sends otherwise
    tr2, host2, peer2 = followed_host(mode)
    down2, up2 = kernel_legs(host2, [])
    assert kernel_sends(down2, up2, 10, 1000) != got


def test_a_rate_change_that_moves_the_next_injection_moves_the_spikes_with_it():
    """A ToF received one tick before the injection its old rate planned:
    the new ISI fires at once (its tick is past last + ISI) or later; the
    kernel's injector is Injector's (next_spike_ms after set_tof), tick
    for tick, and so are the neuron's spikes."""
    for tick, tof_us in [(40, 200), (40, 3000), (41, 500), (60, 5883)]:
        tr, host, peer = followed_host()
        host.injector.set_tof(300)   # ISI 4 ticks: spikes every few ticks
        for _ in range(20):
            host.tick()
        tr.take_sent()
        d = tof(peer, tof_us, 9)
        down, up = kernel_legs(host, [(tick * MS - 500_000, d)])
        ref = python_sends(tr, host, [(tick * MS - 500_000, d)], 300)
        assert kernel_sends(down, up, 30, 300, ref) == ref
        assert any(s >= tick * MS for s, p in ref if p[3] == MsgType.SPIKE) or tof_us > 3000


def test_what_the_kernel_does_not_follow_ends_its_sends_at_that_tick():
    """A session message, a SEQ far ahead (a resync may send), more
    datagrams in one tick than the host's poll takes, the SEQ at the
    session's limit: the kernel's sends stop at that tick (diverge_tick),
    the host's own ticks send the rest; what it sent is the host's prefix."""
    def run(arrivals_of, max_per_tick=1000, seq_limit=None):
        tr, host, peer = followed_host()
        host.injector.set_tof(300)
        arrivals = arrivals_of(peer)
        down, up = kernel_legs(host, arrivals, max_per_tick=max_per_tick)
        if seq_limit is not None:
            from rtod_tools.cosim import _reference_neurons

            link, inj = host.link, host.injector
            down.follow(*_reference_neurons(host.backend, 1), [(inj.last_ms, inj.isi_ticks)], link.session,
                        link.tx_seq, link.tx_seq + seq_limit, link.next_due_ms(), link.heartbeat_ms, link.tof_ack,
                        True, 2 ** 40, 0)
        ref = python_sends(tr, host, arrivals, 400)
        got = kernel_sends(down, up, 10, 400)
        return got, ref, up.diverge_tick

    state = lambda p: p.encode(MsgType.SESSION_STATE, protocol.pack_payload(MsgType.SESSION_STATE, 1, 0, 0))
    cases = [
        (lambda p: [(150 * MS, state(p))], {}, 150),
        (lambda p: [(150 * MS, protocol.encode_datagram(MsgType.TOF, p.tx_seq + 500,
                                                         protocol.pack_payload(MsgType.TOF, 300, 1), p.session,
                                                         None))], {}, 150),
        (lambda p: [(150 * MS - 10, tof(p, 200, 1)), (150 * MS - 5, tof(p, 300, 2)), (150 * MS, tof(p, 400, 3))],
         {"max_per_tick": 2}, 150),
    ]
    for arrivals_of, kw, tick in cases:
        got, ref, diverge = run(arrivals_of, **kw)
        assert diverge == tick
        assert got == [s for s in ref if s[0] < tick * MS][:len(got)] and got and got[-1][0] < (tick + 1) * MS
        assert len([s for s in ref if s[0] < tick * MS]) <= len(got) + 1   # at most the diverging tick's own
    got, ref, diverge = run(lambda p: [], seq_limit=5)   # the 5th send would renew the session
    assert len(got) == 4 and got == ref[:4] and diverge * MS == ref[4][0]
