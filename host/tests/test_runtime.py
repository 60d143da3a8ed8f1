"""HostStack with the lockstep and the real-time runners."""
import os
import signal
import socket
import threading
import time

import numpy as np
import pytest

from rtod_link import protocol
from rtod_host.link import MemoryTransport, RobotLink, UdpTransport
from rtod_host.peer import BridgePeer
from rtod_link.protocol import MsgType, encode_datagram, pack_payload
from rtod_host.runtime import HostStack, LockstepRunner, RealtimeRunner
from rtod_host.snn.base import Recording

ROBOT = ("192.168.4.1", 8888)


class FakeBackend:
    """Every `fire_every`-th input spike (after a `delay`-tick synapse) makes
    output neuron 0 spike in the tick it arrives."""

    name = "fake"

    def __init__(self, fire_every=3, delay=1):
        self.fire_every, self.delay = fire_every, delay
        self._t = 0
        self._pending = {}
        self.n_in = 0
        self.inputs, self.outputs = [], []
        self.closed = False

    @property
    def t_ms(self):
        return self._t

    def inject(self):
        self._pending[self._t + self.delay] = self._pending.get(self._t + self.delay, 0) + 1
        self.inputs.append(self._t)

    def step(self):
        out = []
        for _ in range(self._pending.pop(self._t, 0)):
            self.n_in += 1
            if self.n_in % self.fire_every == 0:
                out = [0]
        if out:
            self.outputs.append(self._t)
        self._t += 1
        return out

    def recording(self):
        n = self._t
        return Recording(np.arange(n), np.full(n, -65.0), np.zeros(n), np.array(self.outputs, dtype=np.int64),
                         np.array(self.inputs, dtype=np.int64))

    def close(self):
        self.closed = True


def reference_backend():
    try:
        from rtod_host import snn
        return snn.make_backend("reference", snn.load_network())
    except (ImportError, AttributeError) as e:
        pytest.skip(f"reference backend not available yet: {e}")


def tof(tr, seq, us):
    """A TOF datagram of the session open on `tr` (open_link): its bridge
    SEQ is seq + 1 (the bridge's SESSION_STATE ACCEPTED was 0)."""
    return dgram(tr, MsgType.TOF, seq, pack_payload(MsgType.TOF, us, 0))


def dgram(tr, msg_type, seq, payload):
    return encode_datagram(msg_type, seq + 1, payload, tr.peer.session)


def sent_spikes(tr):
    """The SPIKE datagrams the host sent (heartbeats left out)."""
    msgs = [protocol.decode_datagram(d) for d, _ in tr.take_sent()]
    return [m.fields() for m in msgs if m.type == MsgType.SPIKE]


def open_link(**kw):
    """A link on a MemoryTransport with its session open (BridgePeer as
    the bridge; `tr.peer`): what the host has before a run's tick 0."""
    tr = MemoryTransport()
    link = RobotLink(tr, ROBOT, session_nonce=iter(range(1, 100)).__next__, **kw)
    tr.peer = BridgePeer()
    link.service(0)
    tr.peer.serve(tr, link)
    assert link.session_open
    return tr, link


def lockstep(fire_every=3):
    tr, link = open_link()
    be = FakeBackend(fire_every)
    stack = HostStack(link, be)
    return tr, be, stack, LockstepRunner(stack)


# ------------------------------------------------------------------ lockstep

def test_lockstep_tof_in_spikes_out():
    tr, be, stack, run = lockstep()
    tr.deliver(tof(tr, 0, 0), ROBOT)  # ISI 1 ms, processed by tick 0
    out = run.advance_to(10)
    # injections at 1..9 (last = start tick 0); they arrive at 2..9 within
    # ticks < 10; every 3rd arrival fires: ticks 4 and 7
    assert list(stack.inj_t) == list(range(1, 10))
    assert out == [(4, 0), (7, 0)]
    assert sent_spikes(tr) == [(4, 0), (7, 0)]
    assert list(stack.tof_t) == [0] and list(stack.tof_us) == [0]
    assert stack.t_ms == 10 and be.t_ms == 10


def test_lockstep_spike_datagrams_seq_and_address():
    tr, be, stack, run = lockstep(fire_every=1)
    tr.deliver(tof(tr, 0, 0), ROBOT)
    run.advance_to(6)
    msgs = [(protocol.decode_datagram(d), a) for d, a in tr.take_sent()]
    s0 = msgs[0][0].seq
    assert [(m.seq, m.fields()) for m, _ in msgs] == [(s0, (2, 0)), (s0 + 1, (3, 0)), (s0 + 2, (4, 0)),
                                                       (s0 + 3, (5, 0))]
    assert all(a == ROBOT for _, a in msgs)


def test_lockstep_no_measurement_means_isi_1001():
    tr, be, stack, run = lockstep()
    run.advance_to(3500)
    assert list(stack.inj_t) == [1001, 2002, 3003]
    assert stack.summary()["tof_received"] == 0 and stack.summary()["last_tof_us"] is None


def test_lockstep_tof_takes_effect_at_the_tick_it_is_processed():
    tr, be, stack, run = lockstep()
    run.advance_to(100)
    tr.deliver(tof(tr, 0, 2294), ROBOT)  # arrives between tick 99 and tick 100
    run.advance_to(101)
    assert list(stack.tof_t) == [100]
    run.advance_to(400)
    assert list(stack.inj_t) == [154, 308]  # last = start 0; ISI 154 ticks
    tr.deliver(tof(tr, 1, 0), ROBOT)
    run.advance_to(403)
    assert list(stack.inj_t) == [154, 308, 400, 401, 402]
    assert list(stack.tof_t) == [100, 400] and list(stack.tof_us) == [2294, 0]


def test_lockstep_drops_are_counted_and_ignored():
    tr, be, stack, run = lockstep()
    tr.deliver(tof(tr, 5, 0), ("10.0.0.9", 8888))  # foreign
    tr.deliver(b"junk", ROBOT)
    tr.deliver(tof(tr, 5, 2294), ROBOT)
    tr.deliver(tof(tr, 5, 0), ROBOT)  # duplicate seq: must not change the ToF
    run.advance_to(1)
    assert stack.injector.tof_us == 2294
    c = stack.summary()["link"]
    assert (c["foreign"], c["duplicate"], c["malformed"]["short"], c["dropped"]) == (1, 1, 1, 3)


def test_lockstep_records_telemetry_and_status():
    tr, be, stack, run = lockstep()
    tr.deliver(dgram(tr, MsgType.TLM_MOTOR, 0, pack_payload(MsgType.TLM_MOTOR, 1, 1234)), ROBOT)
    run.advance_to(5)
    st = tuple(range(8))
    tr.deliver(dgram(tr, MsgType.BRIDGE_STATUS, 1, pack_payload(MsgType.BRIDGE_STATUS, *st)), ROBOT)
    run.advance_to(6)
    assert stack.tlm == [(0, "TLM_MOTOR", (1, 1234)), (5, "BRIDGE_STATUS", st)]
    assert stack.summary()["bridge_status"] == dict(zip(protocol.BRIDGE_STATUS_FIELDS, st))


def test_lockstep_advance_is_idempotent_and_run_ticks():
    tr, be, stack, run = lockstep()
    run.advance_to(10)
    assert run.advance_to(5) == [] and stack.t_ms == 10
    run.run_ticks(7)
    assert stack.t_ms == 17 == be.t_ms


def test_lockstep_flood_is_bounded_per_tick():
    tr, link = open_link()
    stack = HostStack(link, FakeBackend(), max_datagrams_per_tick=100)
    for i in range(250):
        tr.deliver(b"x" * 10, ROBOT)
    tr.deliver(tof(tr, 0, 0), ROBOT)
    run = LockstepRunner(stack)
    run.advance_to(2)
    assert list(stack.tof_t) == []
    run.advance_to(3)
    assert list(stack.tof_t) == [2]


def test_save(tmp_path):
    tr, be, stack, run = lockstep()
    tr.deliver(tof(tr, 0, 0), ROBOT)
    run.advance_to(20)
    paths = stack.save(tmp_path / "rec", extra={"note": "x"})
    import json
    s = json.loads(open(paths["summary"]).read())
    assert s["output_spikes"] == len(stack.out_t) and s["note"] == "x" and s["ticks"] == 20
    z = np.load(paths["timelines"])
    assert list(z["tof_rx_t_ms"]) == [0] and list(z["tof_rx_us"]) == [0]
    assert list(z["injected_t_ms"]) == list(range(1, 20))
    assert list(z["output_t_ms"]) == list(stack.out_t)
    assert list(z["rec_input_spikes_ms"]) == list(range(1, 20)) and len(z["rec_v"]) == 20
    stack.close()
    assert be.closed and tr.closed


def test_lockstep_reference_backend():
    be = reference_backend()
    tr, link = open_link()
    stack = HostStack(link, be)
    run = LockstepRunner(stack)
    run.advance_to(2000)
    assert len(stack.out_t) == 0  # ToF 5883 (no measurement) never makes the output fire
    tr.deliver(tof(tr, 0, 60), ROBOT)
    run.advance_to(2300)
    assert len(stack.out_t) > 0 and all(t >= 2000 for t in stack.out_t)
    assert [f[0] for f in sent_spikes(tr)] == list(stack.out_t)


# ------------------------------------------------------------------ real time

def test_realtime_duration_counts_ticks():
    tr = MemoryTransport()
    stack = HostStack(RobotLink(tr, ROBOT), FakeBackend())
    stats = RealtimeRunner(stack).run(duration_s=0.05)
    assert stats.ticks == 50 and stack.t_ms == 50 and stats.stopped_by == "duration"
    assert stats.lateness_p50_us is not None and stats.lateness_max_us >= stats.lateness_p99_us >= 0


def test_realtime_catches_up_without_drift():
    # a fake clock: 100 us per reading, one 20 ms stall; no real waiting
    state = {"t": 0, "n": 0}

    def clock():
        state["n"] += 1
        state["t"] += 100_000 + (20_000_000 if state["n"] == 30 else 0)
        return state["t"]

    stack = HostStack(RobotLink(MemoryTransport(), ROBOT), FakeBackend())
    r = RealtimeRunner(stack, clock=clock)
    stats = r.run(duration_s=0.1, handle_sigint=False)
    assert stats.ticks == 100
    assert stats.late_ticks > 10  # the ticks behind the stall ran back to back
    lat = np.asarray(r.lateness_ns)
    assert lat.max() >= 19_000_000 and lat[-1] < 1_000_000  # caught up: schedule did not move


def test_realtime_stop_event_and_stop():
    stack = HostStack(RobotLink(MemoryTransport(), ROBOT), FakeBackend())
    ev = threading.Event()
    threading.Timer(0.05, ev.set).start()
    stats = RealtimeRunner(stack).run(duration_s=10, stop_event=ev)
    assert stats.stopped_by == "stop_event" and 0 < stats.ticks < 10000
    r = RealtimeRunner(stack)
    threading.Timer(0.05, r.stop).start()
    t0 = stack.t_ms
    stats = r.run()
    assert stats.stopped_by == "stop_event" and stack.t_ms > t0


def test_realtime_sigint_stops_cleanly():
    stack = HostStack(RobotLink(MemoryTransport(), ROBOT), FakeBackend())
    before = signal.getsignal(signal.SIGINT)
    threading.Timer(0.05, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    stats = RealtimeRunner(stack).run(duration_s=10)
    assert stats.stopped_by == "interrupt" and stats.ticks > 0
    assert signal.getsignal(signal.SIGINT) is before
    assert stack.backend.t_ms == stack.t_ms  # no half tick


class RobotPeer:
    """Plays the robot on loopback: binds 127.0.0.2 (or 127.0.0.1), opens
    the host's session as the bridge would (BridgePeer), then sends TOF
    datagrams to the host and collects the SPIKE datagrams that come back."""

    def __init__(self, tof_us=0, every_s=0.01, want_spikes=5, timeout_s=5.0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(("127.0.0.2", 0))
        except OSError:
            self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.005)
        self.addr = self.sock.getsockname()
        self.tof_us, self.every_s, self.want, self.timeout_s = tof_us, every_s, want_spikes, timeout_s
        self.spikes = []  # (seq, t_ms, neuron)
        self.sent = 0
        self.done = threading.Event()
        self.bridge = BridgePeer()

    def run(self, host_addr, stop_event):
        deadline = time.monotonic() + self.timeout_s
        next_send = 0.0
        try:
            while time.monotonic() < deadline and len(self.spikes) < self.want:
                if self.bridge.session is not None and time.monotonic() >= next_send:
                    self.sock.sendto(self.bridge.encode(MsgType.TOF, pack_payload(MsgType.TOF, self.tof_us, 0)),
                                     host_addr)
                    self.sent += 1
                    next_send = time.monotonic() + self.every_s
                try:
                    data, _ = self.sock.recvfrom(64)
                except (socket.timeout, BlockingIOError):
                    continue
                m, replies = self.bridge.receive(data)
                for r in replies:
                    self.sock.sendto(r, host_addr)
                if m is not None and m.type == MsgType.SPIKE:
                    self.spikes.append((m.seq,) + m.fields())
        finally:
            stop_event.set()
            self.done.set()

    def close(self):
        self.sock.close()


@pytest.mark.parametrize("kind", ["fake", "reference"])
def test_realtime_udp_loopback_tof_in_spikes_out(kind):
    be = FakeBackend() if kind == "fake" else reference_backend()
    peer = RobotPeer(tof_us=0 if kind == "fake" else 60)
    host_tr = UdpTransport(("127.0.0.1", 0))
    stack = HostStack(RobotLink(host_tr, peer.addr), be)
    stop = threading.Event()
    th = threading.Thread(target=peer.run, args=(host_tr.local_addr, stop), daemon=True)
    th.start()
    try:
        stats = RealtimeRunner(stack).run(duration_s=10, stop_event=stop)
    finally:
        stop.set()
        th.join(5)
        stack.close()
        peer.close()
    assert len(peer.spikes) >= 5, (peer.spikes, stack.summary())
    seqs = [s[0] for s in peer.spikes]
    assert seqs == sorted(seqs) and peer.bridge.tracker.lost == 0  # loopback: in order, none lost
    ts = [s[1] for s in peer.spikes]
    assert ts == sorted(ts) and ts == list(stack.out_t)[:len(ts)]
    assert all(s[2] == 0 for s in peer.spikes)
    s = stack.summary()
    assert s["tof_received"] >= 1 and s["injected"] > 0 and s["link"]["dropped"] == 0
    assert stats.stopped_by == "stop_event" and stats.ticks > 0


# ------------------------------------------------------------------ bulk ticks with the injector's spikes

def _scheduled_pair(tof_us, accelerated):
    """Two stacks on the reference backend with the same ToF: one to tick,
    one to run in bulk (run_scheduled), optionally with the kernel's native
    tick loop (emu/kernel/neuron.cpp)."""
    out = []
    for _ in range(2):
        be = reference_backend()
        if accelerated:
            native = pytest.importorskip("rtod_link.native")
            be.set_accelerator(native.load_rig_module("kernel").fixed_neuron_run)
        tr, link = open_link()
        stack = HostStack(link, be)
        for _ in range(37):   # off the heartbeat grid: the robot is heard last at tick 37
            stack.tick()
        tr.deliver(tof(tr, 0, tof_us), ROBOT)
        stack.tick()   # the ToF sets the injector's schedule
        out.append((tr, stack))
    return out


@pytest.mark.parametrize("accelerated", [False, True], ids=["python", "native"])
@pytest.mark.parametrize("tof_us", [60, 900, 2294])
def test_run_scheduled_equals_tick_by_tick(tof_us, accelerated):
    """Bulk runs across the injector's spikes, stopping before each
    heartbeat and after each output spike, give the ticks' timelines,
    datagrams and neuron state exactly; next_output_ms predicts every
    output spike before it happens and changes nothing."""
    (tr_a, a), (tr_b, b) = _scheduled_pair(tof_us, accelerated)
    assert b.runs_injections
    end = 1500
    while a.t_ms < end:
        a.tick()
    predicted, in_ticks = [], 0
    while b.t_ms < end:
        state = (b.backend.raw_state(), len(b.inj_t), b.injector.last_ms)
        p = b.next_output_ms(end)
        assert (b.backend.raw_state(), len(b.inj_t), b.injector.last_ms) == state
        if b.t_ms < b.link.next_due_ms():
            ran = b.run_scheduled(end - b.t_ms)
            assert ran >= 1
            if p is not None and p < b.t_ms - 1:
                pytest.fail(f"predicted spike at {p} was run over (now {b.t_ms})")
            if b.out_t and b.out_t[-1] == b.t_ms - 1:
                predicted.append((p, b.t_ms - 1))
        else:
            in_ticks += len(b.tick())   # the heartbeat's tick
    assert list(a.inj_t) == list(b.inj_t) and len(a.inj_t) > 5
    assert list(a.out_t) == list(b.out_t) and (len(a.out_t) > 100 or tof_us > 60)
    assert all(p == s for p, s in predicted) and len(predicted) + in_ticks == len(b.out_t)
    assert a.backend.raw_state() == b.backend.raw_state()
    assert a.injector.last_ms == b.injector.last_ms and a.injector.spikes == b.injector.spikes
    assert [d for d, _ in tr_a.take_sent()] == [d for d, _ in tr_b.take_sent()]
    assert a.link.counters() == b.link.counters()   # spikes sent more than 1 s after the robot was heard
    assert tof_us > 60 or a.link.counters()["tx_no_peer"] > 0
    ra, rb = a.backend.recording(), b.backend.recording()
    for f in ("times_ms", "v", "gsyn_exc", "spikes_ms", "input_spikes_ms"):
        assert np.array_equal(getattr(ra, f), getattr(rb, f)), f


@pytest.mark.parametrize("accelerated", [False, True], ids=["python", "native"])
@pytest.mark.parametrize("tof_us", [60, 900])
def test_run_scheduled_through_sends_runs_across_heartbeats_and_spikes_in_one_call(tof_us, accelerated):
    """through_sends: one call runs every tick asked for, the heartbeats and
    the output spikes sent at their ticks (a tick's heartbeat before its
    spike), one backend run per spike: the ticks' datagrams, timelines and
    neuron state exactly."""
    (tr_a, a), (tr_b, b) = _scheduled_pair(tof_us, accelerated)
    end = 1500
    while a.t_ms < end:
        a.tick()
    calls = 0
    while b.t_ms < end:
        b.run_scheduled(min(end, b.t_ms + 400) - b.t_ms, through_sends=True)
        calls += 1
    assert b.t_ms == end and calls == -(-(end - 38) // 400)   # each call ran all its ticks
    assert len(b.out_t) > calls and b.link.tx_heartbeats > calls   # ... across spikes and heartbeats
    assert list(a.inj_t) == list(b.inj_t) and list(a.out_t) == list(b.out_t)
    assert a.backend.raw_state() == b.backend.raw_state() and a.injector.last_ms == b.injector.last_ms
    assert [d for d, _ in tr_a.take_sent()] == [d for d, _ in tr_b.take_sent()]
    assert a.link.counters() == b.link.counters()
    ra, rb = a.backend.recording(), b.backend.recording()
    for f in ("times_ms", "v", "gsyn_exc", "spikes_ms", "input_spikes_ms"):
        assert np.array_equal(getattr(ra, f), getattr(rb, f)), f


def test_run_scheduled_needs_a_backend_that_injects():
    tr, be, stack, run = lockstep()
    assert not stack.runs_injections   # FakeBackend: the scheduler keeps to run_idle
