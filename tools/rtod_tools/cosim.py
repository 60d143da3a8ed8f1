"""Co-simulation: the robot (both boards, their links, the sensor, the world:
emu/rtod_emu/robot.py, run by the C++ kernel) and the host stack, advanced
by one scheduler on one virtual clock.

The semantics are those of a quantum scheduler (docs/emulator.md): time is
cut in quanta [t, t+Q), Q a whole number of host ticks no longer than the
fastest datagram (and at most MAX_QUANTUM_NS), and in each quantum

1. the host runs its ticks in [t, t+Q) (every datagram it can see was sent
   before t, because nothing crosses the network faster than Q);
2. datagrams arriving before t+Q are handed to the HUZZAH32 at their instants;
3. the boards run to t+Q in turn (robot.py: the HUZZAH32 first, so that its
   spike line and UART reach the Romeo at their exact instants; the Romeo's
   UART bytes reach the HUZZAH32 at its next quantum: at most Q late, the one
   approximation of the scheme); the world advances;
4. the HUZZAH32's datagrams enter the network.

Run to the next event: most quanta carry nothing (both firmwares idle in
their loop()s, nothing in flight, no host tick that sends). The scheduler
asks the robot for its next activity (the boards' verified idle windows,
queued inputs, the parts' timers) and the network for its next arrival,
runs the host's ticks up to there in bulk (stopping at the first tick that
sends), moves the robot there in one call, and steps only the quanta in
which something happens. The result is the quantum-by-quantum one, byte
for byte (emu/tests/test_trace_reference.py); `fast_forward=False` steps
every quantum and runs every loop() pass.
"""
from __future__ import annotations

import bisect
import contextlib
import gc
import collections
import operator
import os
import random
import time
from pathlib import Path
from typing import Callable

from rtod_emu import decisions as _decisions  # noqa: F401  (loaded with the rig, not at its first run's end)
from rtod_emu import robot as _robot
from rtod_emu.models import UdpNetwork
from rtod_host.encoder import Injector, SonarInjectors
from rtod_host import link as _link
from rtod_host.link import SESSION_SEQ_LIMIT
from rtod_emu.robot import HOST_ADDR, NS_PER_MS, ROBOT_ADDR, EmulatedRobot, _built, _seeds
from rtod_emu.scenario import SYNTH_MODES, Scenario, ScenarioError
from rtod_link.trace import HostCursor, Kind, Trace

_NEVER = 2 ** 63 - 1   # a cut with no end


# Where the kernel's robot run cannot run the host's ticks itself
# (HostBeats.follow: a keyed link, a backend of another kind), it sends the
# host's sends planned ahead in Python, and crosses at most this many of
# its heartbeats and of its output spikes (predicted that far ahead: a
# longer horizon costs neuron ticks and encoded heartbeats at every run, and
# the robot's own datagrams end most such runs sooner; rig choice)
BEATS_PER_RUN = 4
SPIKES_PER_RUN = 4


def _ip_int(ip: str) -> int:
    """An IPv4 address as the kernel keeps it (first octet in the low byte)."""
    return int.from_bytes(bytes(int(p) for p in ip.split(".")), "little")


_ROBOT_IP = _ip_int(ROBOT_ADDR[0])
_HOST_IP = _ip_int(HOST_ADDR[0])


def _reference_neurons(backend, sonars: int) -> tuple | None:
    """The host's reference neurons as the native tick loop takes them
    (mode, consts, [(t, V, I, rt, Vq)], [ring]): a ReferenceBackend's one,
    or a ReferenceBank's one per sonar (a PyNN script's network reduced to
    one: hosted.py's `_bank`); None for another backend, or without the
    native loop. Read as ReferenceBank reads its neurons' (reference.py
    `_native`, `_ring`): the kernel's run continues them (HostBeats.follow)."""
    from rtod_host.snn.bank import ReferenceBank
    from rtod_host.snn.reference import ReferenceBackend

    if type(backend) is ReferenceBackend:
        if sonars != 1 or backend._accel is None:
            return None
        consts, state, _ = backend._native
        return backend.mode, consts, [state()], [backend._ring]
    bank = backend if type(backend) is ReferenceBank else getattr(backend, "_bank", None)
    if type(bank) is not ReferenceBank or bank._accel is None or bank.n != sonars or \
            (sonars == 1 and list(bank.inject_default) != [0]):
        return None   # one neuron per sonar, sonar j's injector feeding neuron j
    return bank.mode, bank._consts, [get() for get in bank._get], bank._rings


def _neurons_of(backend):
    """The ReferenceBackend or ReferenceBank whose neurons the kernel's
    followed run continues (_reference_neurons: the backend itself, or a
    PyNN script's reduced bank): what adopts their state after it."""
    from rtod_host.snn.reference import ReferenceBackend

    return backend if type(backend) is ReferenceBackend or not hasattr(backend, "_bank") else backend._bank


# what the kernel's followed run checks a host receipt's payload against
# (HostBeats.track): rtod_link.protocol's payload sizes per type code, and
# the types the host's link accepts from the robot
_PAYLOAD_SIZES = [_link.protocol.PAYLOAD_STRUCTS[t].size if t in _link.protocol.PAYLOAD_STRUCTS else -1
                  for t in range(256)]
_FROM_ROBOT = [int(t in _link.FROM_ROBOT) for t in range(256)]

# the environment variable that turns LockstepRig's check_follow on (the tests' runs)
CHECK_FOLLOW_ENV = "RTOD_CHECK_FOLLOW"


class FollowMismatch(RuntimeError):
    """The host state adopted from a followed robot run differs from the
    Python host's replay of the same ticks (LockstepRig check_follow)."""


def _ns(t_s: float) -> int:
    return _NEVER if t_s == float("inf") else int(round(t_s * 1e9))

# The quantum bounds the scheme's one approximation (the Romeo's UART bytes
# reach the HUZZAH32 up to a quantum late); running to the next event, a
# short quantum costs nothing (rig choice: 2 ms, the default network's).
MAX_QUANTUM_NS = 2 * NS_PER_MS

__all__ = ["LockstepRig", "LockstepTransport", "MAX_QUANTUM_NS", "RIG_OBSERVERS", "check_network_consent"]


ALLOW_SCRIPTS_ENV = "RTOD_ALLOW_NETWORK_SCRIPTS"


def check_network_consent(scn: Scenario, allow: bool | None = None) -> None:
    """A scenario is data, but host.network = "*.py" is a PyNN script that
    the host executes: arbitrary code. It runs only with consent (allow,
    default: RTOD_ALLOW_NETWORK_SCRIPTS=1; the command lines pass
    --allow-network-scripts, or --network FILE.py, which names the script
    itself); otherwise a ScenarioError naming the file and the flag, before
    anything of the script runs (docs/host.md, "Security")."""
    import os

    net = scn.host.get("network")
    if not (isinstance(net, str) and net.lower().endswith(".py")):
        return
    from rtod_host.snn.registry import RIG_NETWORKS, rig_network

    if Path(rig_network(net)).resolve().parent == RIG_NETWORKS:
        return   # one of the rig's own networks (a robot file's, e.g. tri_sonar's): not a user's code
    if allow is None:
        allow = os.environ.get(ALLOW_SCRIPTS_ENV, "") == "1"
    if not allow:
        raise ScenarioError(f"scenario {scn.name!r} ({scn.source}): host.network = {net!r} is a Python script "
                            f"and would run as code; run it with --allow-network-scripts (or "
                            f"{ALLOW_SCRIPTS_ENV}=1), or name it yourself: --network {net}")


class LockstepTransport:
    """rtod_host.link.Transport backed by the in-process UdpNetwork: the host
    sees a datagram once its tick time has reached the arrival instant."""

    def __init__(self, net: UdpNetwork, local: tuple = HOST_ADDR):
        self.net = net
        self.local = local
        self.now_ns = 0
        # (a robot run's arrivals at once: popped from the front)
        self._inbox: collections.deque[tuple[int, bytes, tuple]] = collections.deque()
        self.late = 0
        self._sent_ahead: collections.deque[tuple[int, bytes]] = collections.deque()
        # the host sends nothing but the kernel's before this (a robot run's
        # bound: what it sent after the run's robot datagrams would be drawn
        # out of order)
        self.planned_until_ns = 0

    def deliver(self, t_ns: int, payload: bytes, src: tuple) -> None:
        if t_ns < self.now_ns:
            self.late += 1
        self._inbox.append((t_ns, payload, src))

    def deliver_all(self, arrivals: list[tuple[int, bytes, tuple]]) -> None:
        """deliver() of each of [(t_ns, payload, src)], in their order."""
        if arrivals:
            now = self.now_ns
            if arrivals[0][0] < now:
                self.late += sum(1 for t, _, _ in arrivals if t < now)
            self._inbox.extend(arrivals)

    def send(self, data: bytes, addr) -> None:
        if self._sent_ahead:
            # the kernel's robot run sent this one already (HostBeats): the
            # host's tick sends the same bytes at the same instant, or the
            # prediction was wrong (a bug: the run would not be the quantum one)
            t, d = self._sent_ahead[0]
            if t != self.now_ns or d != bytes(data) or tuple(addr) != ROBOT_ADDR:
                raise RuntimeError(f"the host sent a datagram at {self.now_ns} ns that the kernel did not send "
                                   f"for it (it sent one at {t} ns): please report this")
            self._sent_ahead.popleft()
            return
        if self.now_ns < self.planned_until_ns:
            raise RuntimeError(f"the host sent a datagram at {self.now_ns} ns, before its robot run's bound "
                               f"{self.planned_until_ns} ns: please report this")
        self.net.send(self.now_ns, self.local, tuple(addr), bytes(data))

    def sent_ahead(self, sends: list[tuple[int, bytes]]) -> None:
        """The host's next sends [(t_ns, datagram)], in the network already (the kernel sent them)."""
        self._sent_ahead.extend(sends)

    def sent_ahead_left(self) -> int:
        return len(self._sent_ahead)

    def recv_nowait(self):
        if self._inbox and self._inbox[0][0] <= self.now_ns:
            _, payload, src = self._inbox.popleft()
            return payload, src
        return None

    def next_arrival_ns(self) -> int | None:
        return self._inbox[0][0] if self._inbox else None

    def inbox(self) -> "collections.deque[tuple[int, bytes, tuple]]":
        """What waits to be received: [(arrival, payload, src)], in arrival order."""
        return self._inbox

    def wait(self, timeout: float) -> bool:
        return bool(self._inbox)

    def close(self) -> None:
        self._inbox.clear()


# Kind.DECISION as a plain int: the run's trace records are filtered by it
# (thousands a run), and the enum member, looked up and compared per record,
# costs 4x the int (e2_ramp's 9 224 records: 1.96 ms vs 0.48 ms a pass)
_DECISION = int(Kind.DECISION)
# a robot record (t, kind, data, quantum end) from the kernel's take_trace: the trace's 3-tuple, its quantum end
_ROBOT_REC, _ROBOT_Q_END = operator.itemgetter(0, 1, 2), operator.itemgetter(3)


def _collect_after_move() -> None:
    """The young generations' collection that the move's allocations were
    due (the collector's own rule: generation 0 past its threshold, and
    generation 1 with it after that many of generation 0's), at the end of a
    scheduler move run with the collector off (LockstepRig.run). A move
    allocates its datagrams, receipts and trace records by the thousand, most
    of them kept (the trace, the timelines): a pass every 700 allocations
    traverses them again and again, and now and then a full pass over the
    heap (earlier rigs' objects too) lands inside the run (wifi_stall: 13 ms
    in a 14 ms run). One pass a move instead, so what a move leaves for the
    collector waits for one move at most; the full passes, with their
    own condition on the heap's size, are left to the collector outside."""
    c0, c1, _ = gc.get_count()
    t0, t1, _ = gc.get_threshold()
    if t0 and c0 > t0:
        gc.collect(1 if c1 > t1 else 0)


@contextlib.contextmanager
def _collector_paused():
    """Python's cyclic collector off for a block that allocates many objects
    and makes no cycles (the decisions' derivation over a run's trace): its
    passes over the whole heap, the trace's records included, cost as much
    as the work (e5_corridor, 300 s: 120 -> 55 ms)."""
    collecting = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if collecting:
            gc.enable()


# called with every new LockstepRig (e.g. `pytest --romeo-core both` collects
# the decisions of the rigs a test made: rtod_tools.tier_pair)
RIG_OBSERVERS: list[Callable[["LockstepRig"], None]] = []


class LockstepRig:
    """Robot + network + host stack, all on the scheduler's virtual clock."""

    def __init__(self, scn: Scenario, trace: bool = True, backend=None, sample_path: bool = False,
                 console_sink: Callable[[bytes], None] | None = None, fast_forward: bool | None = None,
                 declaration: "_robot.Declaration | None" = None, commands: list | None = None,
                 allow_network_scripts: bool | None = None, random_seed: int | None = None,
                 check_follow: bool | None = None):
        from rtod_host.link import RobotLink
        from rtod_host.runtime import HostStack, LockstepRunner

        self.scn = scn
        # after a followed robot run the host adopts the kernel's end state
        # (_adopt_host); check_follow (default: RTOD_CHECK_FOLLOW=1) also
        # replays the ticks in Python and raises FollowMismatch at the first
        # field of the host's that differs
        self.check_follow = (os.environ.get(CHECK_FOLLOW_ENV, "") == "1" if check_follow is None
                             else bool(check_follow))
        self.fast_forward = bool(scn.fast_forward if fast_forward is None else fast_forward)
        self.trace = Trace(enabled=trace)
        u = scn.links["udp"]
        (s_net,) = _seeds(scn.seed + 7919, 1)
        # one-way faults: a direction's own loss, and the windows in which it is cut
        loss_to = {ep: u[k] for ep, k in ((HOST_ADDR, "up_loss"), (ROBOT_ADDR, "down_loss")) if u[k] is not None}
        cuts_to, link_recs = {}, []
        for ep, link, lid in ((HOST_ADDR, "uplink", _robot.LINK_ID_UPLINK),
                              (ROBOT_ADDR, "downlink", _robot.LINK_ID_DOWNLINK)):
            ws = scn.link_windows(link)
            if ws:
                cuts_to[ep] = [(_ns(t0), _ns(t1)) for t0, t1 in ws]
                for t0, t1 in cuts_to[ep]:
                    link_recs.append((t0, lid, 0))
                    if t1 < _NEVER:
                        link_recs.append((t1, lid, 1))
        self.net = _built(scn, "links.udp", UdpNetwork, latency_ns=int(u["latency_ms"] * NS_PER_MS),
                          jitter_ns=int(u["jitter_ms"] * NS_PER_MS), loss=u["loss"], duplicate=u["duplicate"],
                          reorder=u["reorder"], corrupt=u["corrupt"], seed=s_net, loss_to=loss_to,
                          cuts_to=cuts_to, **scn.wifi_kwargs())
        min_lat = self.net.min_latency_ns
        # quantum: whole host ticks, no longer than the fastest datagram
        self.quantum_ns = max(NS_PER_MS, min(MAX_QUANTUM_NS, (min_lat // NS_PER_MS) * NS_PER_MS))
        self.robot = EmulatedRobot(scn, self.trace, console_sink=console_sink, quantum_ns=self.quantum_ns,
                                   fast_forward=self.fast_forward, sample_path=sample_path,
                                   declaration=declaration, random_seed=random_seed)
        for t0, lid, up in sorted(link_recs):
            self.trace.add(t0, Kind.LINK, bytes([lid, up]))
        self.transport = LockstepTransport(self.net)
        # session nonces from the scenario's seed: a run is reproducible
        nonces = random.Random(scn.seed + 104729)
        link = RobotLink(self.transport, robot=ROBOT_ADDR, key=self.robot.huzzah.link_key,
                         session_nonce=lambda: nonces.getrandbits(64))
        h = scn.host
        if backend is None:
            from rtod_host.snn import load_network, make_backend

            check_network_consent(scn, allow_network_scripts)

            try:
                spec = load_network(h["network"], overrides=h["params"] or None)
                backend = make_backend(h["backend"], spec, mode=h["mode"])
            except (ValueError, TypeError, KeyError, ImportError, OSError) as e:
                raise ScenarioError(f"scenario {scn.name!r} ({scn.source}): host: {e}") from e
        self.host = HostStack(link, backend)
        self.host.clock = self._clock
        if self.fast_forward and hasattr(backend, "set_accelerator"):
            # the reference neuron's idle ticks in C++ (emu/kernel/neuron.cpp, exact)
            from rtod_link.native import load_rig_module

            K = load_rig_module("kernel")
            backend.set_accelerator(K.fixed_neuron_run if getattr(backend, "mode", "") == "fixed"
                                    else K.float_neuron_run)
        self._quiet = getattr(backend, "quiet", None)   # the reference backend's; others: None
        # the reference backend runs the host across its injector's spikes in
        # one call and predicts its next output spike (HostStack.run_scheduled)
        self._scheduled = self.fast_forward and self.host.runs_injections
        self.runner = LockstepRunner(self.host)
        # the host's heartbeats sent by the kernel's robot run (HostBeats):
        # the run crosses the heartbeat grid instead of a scheduler move per
        # heartbeat. Needs a network model the kernel has ported (the base
        # model and stalls) and datagrams no faster than a quantum; else the Python path
        self._beats = None
        # the robot's leg toward the host, sent by the kernel's robot run too
        # (a HostBeats as the up leg): the run goes on past the robot's
        # datagrams the host only counts and records (telemetry, status)
        # instead of a scheduler move per datagram; the host's Python stack
        # receives them after the run, at their ticks (_host_bulk)
        self._up = None
        self.kernel_carried = 0   # the robot's datagrams to the host the kernel's runs sent into the network
        if self.fast_forward and self.net.kernel_model_ok and self.net.min_latency_ns >= self.quantum_ns:
            from rtod_link.native import load_rig_module

            K = load_rig_module("kernel")
            stream = K.NetStream()
            self.net.attach_stream(stream)
            lo, hi = self.net.reorder_delay_ns
            self._beats = K.HostBeats(stream, self.net.latency_ns, self.net.jitter_ns, self.net.loss_for(ROBOT_ADDR),
                                      self.net.duplicate, self.net.reorder, lo, hi, self.net.corrupt,
                                      self.net.cuts_to.get(ROBOT_ADDR, []), _ip_int(HOST_ADDR[0]), HOST_ADDR[1],
                                      self.net.draws_wifi, self.net.stall_windows(),
                                      self.net.stall_mode == "hold")
            self._up = K.HostBeats(stream, self.net.latency_ns, self.net.jitter_ns, self.net.loss_for(HOST_ADDR),
                                   self.net.duplicate, self.net.reorder, lo, hi, self.net.corrupt,
                                   self.net.cuts_to.get(HOST_ADDR, []), _ip_int(ROBOT_ADDR[0]), ROBOT_ADDR[1],
                                   self.net.draws_wifi, self.net.stall_windows(), self.net.stall_mode == "hold")
        self._quiet_ms = 0   # the last robot run bound's first host tick that may send besides the kernel's sends
        self.kernel_sends = 0   # the host's datagrams the kernel's robot runs sent (heartbeats, spikes)
        self.kernel_spikes = 0   # ... of them the SPIKEs of the host's ticks run in the kernel (HostBeats.follow)
        self.followed_runs = 0   # robot runs that ran the host's ticks (HostBeats.follow)
        self.adopted_runs = 0    # ... of them after which the host adopted the kernel's end state (_adopt_host)
        self.checked_runs = 0    # ... and whose adopted state check_follow compared with the replay
        self._spikes_ahead: list[int] = []   # the host's output spikes before _quiet_ms (the kernel sends them)
        # the next robot run runs the host's ticks in the kernel (HostBeats.follow;
        # _host_quiet_until_ms decides): its neurons and injectors as they stand
        self._follow: tuple | None = None
        self._followable_at: tuple = (-1, None)
        self.t_ns = 0
        # (host tick, RobotLink method, args): what the host sends besides its
        # spikes (default: the scenario's start commands; a closed-loop replay
        # gives the recorded run's)
        self._commands = sorted(scn.start_commands() if commands is None else list(commands), key=lambda c: c[0])
        self._host_cursor = HostCursor()
        self._romeo_obs: list = []   # the Romeo firmware's decision inputs (Board.take_observations)
        self._decided = None   # (what they came from, the decisions): decisions()
        self.wall_s = 0.0
        for observe in RIG_OBSERVERS:
            observe(self)
        self.sample_path = sample_path
        self.path_xy: list[tuple[float, float]] = []
        self.timing = {"host": 0.0, "robot": 0.0, "network": 0.0}
        # optional hook([(t_ns, (ip, port), payload), ...]): every datagram
        # handed to the robot, at its arrival instant (a replay recording,
        # tools/rtod_tools/replay)
        self.on_robot_datagrams: Callable[[list], None] | None = None

    @property
    def quanta_stepped(self) -> int:
        """Quanta the robot stepped (the others it moved over as idle)."""
        return self.robot.quanta_stepped

    def schedule_synth(self, at_ms: int, mode: str, a: int, b: int = 0, step: int = 0) -> None:
        self._commands.append((at_ms, "send_synth", (SYNTH_MODES[mode], a, b, step)))
        self._commands.sort(key=lambda c: c[0])

    # ------------------------------------------------------------------ host
    def _clock(self, T: int) -> None:
        self.transport.now_ns = T * NS_PER_MS

    def _tx_count(self) -> int:
        return self.host.link.tx_datagrams

    def _host_tick(self) -> None:
        """One host tick (the next one), with the commands due then."""
        host = self.host
        T = host.t_ms
        self._clock(T)
        while self._commands and self._commands[0][0] <= T:
            _, method, args = self._commands.pop(0)
            getattr(host.link, method)(*args)
        host.tick()

    def _deliver(self, until_ns: int, robot_ok: bool) -> list:
        to_robot = []
        for d in self.net.deliver_until(until_ns):
            if tuple(d.dst) == HOST_ADDR:
                self.transport.deliver(d.t_ns, d.payload, tuple(d.src))
            elif tuple(d.dst) == ROBOT_ADDR:
                if not robot_ok:
                    raise RuntimeError(f"datagram for the robot at {d.t_ns} ns inside a window taken for idle")
                to_robot.append((d.t_ns, tuple(d.src), d.payload))
        if to_robot and self.on_robot_datagrams is not None:
            self.on_robot_datagrams(to_robot)
        return to_robot

    def _host_bulk(self, t_end_ns: int, stop_on_send: bool = True) -> int | None:
        """The host's ticks up to t_end_ns in as few calls as possible (idle
        stretches in one backend call); with stop_on_send, stops after the
        first tick that sends and returns it (else None)."""
        host = self.host
        T_end = t_end_ns // NS_PER_MS
        tx0 = self._tx_count()
        inj = host.injector
        link = host.link
        # not stopping at a send, the reference backend's bulk runs cross the link's heartbeats
        through = self._scheduled and not stop_on_send
        while host.t_ms < T_end:
            T = host.t_ms
            k = T_end
            if self._commands:
                k = min(k, self._commands[0][0])
            a = self.transport.next_arrival_ns()
            if a is not None:
                k = min(k, -(-a // NS_PER_MS))   # the first tick that sees it
            if not through:
                k = min(k, link.next_due_ms())
            if not self._scheduled:
                k = min(k, inj.next_spike_ms())
            if k > T:
                if self._scheduled:
                    host.run_scheduled(k - T, through)   # the injector's spikes included
                else:
                    host.run_idle(k - T)
            elif (self._scheduled and T == link.next_due_ms() and (a is None or a > T * NS_PER_MS)
                  and not (self._commands and self._commands[0][0] <= T)):
                # the link's send is the tick's only work of its own (a heartbeat,
                # a SESSION_OPEN retry): that, then the tick in the bulk call
                self._clock(T)
                link.service(T)
                if stop_on_send and self._tx_count() != tx0:
                    return T
                continue
            else:
                self._host_tick()
            if stop_on_send and self._tx_count() != tx0:
                return host.t_ms - 1
        return None

    # ------------------------------------------------------------------ robot
    def _merge_trace(self, host_recs: list, robot_recs: list) -> None:
        """Host and robot records of a span in the order quantum stepping
        produces them: per quantum, the host's first."""
        if not self.trace.enabled:
            return
        Q = self.quantum_ns
        if not robot_recs:
            self.trace.records.extend(host_recs)
            return
        out = self.trace.records
        qs = list(map(_ROBOT_Q_END, robot_recs))
        if qs == sorted(qs):
            # the robot records in quantum order (production order): merged
            # with the host's (a pull sorts by time), the host's first within
            # a quantum, without a key per robot record and a sort. A robot
            # record's quantum (q - 1) // Q is before a host record's h
            # exactly when q <= h * Q.
            hk = [t // Q for t, _, _ in host_recs]
            if hk == sorted(hk):
                robot = list(map(_ROBOT_REC, robot_recs))
                i, n = 0, len(qs)
                for h, rec in zip(hk, host_recs):
                    hq = h * Q
                    if i < n and qs[i] <= hq:
                        j = bisect.bisect_right(qs, hq, i)
                        out.extend(robot[i:j])
                        i = j
                    out.append(rec)
                out.extend(robot[i:])
                return
        keyed = [((t // Q, 0), (t, k, d)) for t, k, d in host_recs]
        keyed += [(((q - 1) // Q, 1), (t, k, d)) for t, k, d, q in robot_recs]
        keyed.sort(key=lambda e: e[0])   # stable: production order within a quantum and side
        out.extend(r for _, r in keyed)

    def _quantum(self, t1: int) -> None:
        """Step the quantum that ends at t1 (or the run's end)."""
        pc = time.perf_counter
        a = pc()
        to_robot = self._deliver(t1 - 1, robot_ok=True)
        if self.fast_forward:
            self._host_bulk(t1, stop_on_send=False)
        else:
            while self.host.t_ms < t1 // NS_PER_MS:
                self._host_tick()
        host_recs = self._host_cursor.pull(self.host) if self.trace.enabled else []
        b = pc()
        sent = self.robot.step(t1, to_robot)
        c = pc()
        self.timing["host"] += b - a
        self.timing["robot"] += c - b
        self._finish_move(sent, host_recs, t1, c)

    def step(self) -> None:
        """One quantum (to the next quantum boundary)."""
        Q = self.quantum_ns
        self._quantum((self.t_ns // Q + 1) * Q)

    def _advance(self, end: int) -> None:
        """One move of the event-driven scheduler: to the next quantum in
        which anything happens (in bulk), then that quantum."""
        Q = self.quantum_ns
        t = self.t_ns
        q_end = (t // Q + 1) * Q
        if not self.fast_forward or t % Q:
            self._quantum(min(q_end, end))
            return
        act = self.robot.next_activity()
        arr = self.net.next_arrival_to(ROBOT_ADDR)
        if arr is not None:
            act = min(act, arr)
        J = max(t, min((act // Q) * Q, (end // Q) * Q))
        if self._beats_usable():
            # the heartbeat's tick is left to the robot run that follows (the kernel sends it);
            # a run that runs the host's ticks itself moves over the idle stretch too
            J = t if self._followable() else max(t, min(J, (self.host.link.next_due_ms() * NS_PER_MS // Q) * Q))
        if J > t:
            pc = time.perf_counter
            a = pc()
            self._deliver(J - 1, robot_ok=False)
            sent_tick = self._host_bulk(J)
            if sent_tick is not None:
                J = min(J, max(t, (sent_tick * NS_PER_MS // Q) * Q))
            host_recs = self._host_cursor.pull(self.host) if self.trace.enabled else []
            b = pc()
            if J > t:
                self.robot.advance_idle(J)
                self.t_ns = J
            self._merge_trace(host_recs, self.robot.take_trace())
            if self.sample_path:
                self.path_xy.extend(self.robot.take_path())
            self.timing["host"] += b - a
            self.timing["robot"] += pc() - b
        if self.t_ns < end:
            R = self._robot_run_bound(end)
            if R - self.t_ns >= 2 * Q:
                self._robot_run(R)
            else:
                self._quantum(min((self.t_ns // Q + 1) * Q, end))

    def _host_quiet_until_ms(self) -> int | None:
        """The first host tick that can send anything, given no new arrival
        from the robot (None: not known, e.g. a backend without quiet() or a
        neuron that may still spike). Before it the host only runs idle ticks
        (and, with the reference backend, its injector's spikes). Where the
        next robot run runs the host's ticks itself (HostBeats.follow), the
        first tick that sends besides them: its next command."""
        host = self.host
        self._spikes_ahead = []
        self._follow = self._followable()
        if self._follow is not None:
            # its heartbeats, its receipts and its neurons' spikes are the kernel's
            return max(self._commands[0][0] if self._commands else _NEVER // NS_PER_MS - 1, host.t_ms)
        k = host.link.next_due_ms()   # its heartbeats
        kernel = self._beats_usable()
        if kernel:
            # the kernel's robot run sends the heartbeats before the host's next other send
            k += (BEATS_PER_RUN - 1) * host.link.heartbeat_ms + 1
        if self._commands:
            k = min(k, self._commands[0][0])
        firsts = (self.transport.next_arrival_ns(), self.net.next_arrival_to(HOST_ADDR))
        a = min((a for a in firsts if a is not None), default=None)
        if a is not None:
            k = min(k, -(-a // NS_PER_MS))   # an arrival may make it send
        k = max(k, host.t_ms)
        if self._scheduled:
            if kernel and host.send_spikes:
                # the neuron's spikes up to there, its injector firing on
                # schedule: the kernel's run sends their SPIKEs too
                spikes = host.outputs_ahead(k, SPIKES_PER_RUN + 1)
                if spikes is not None:
                    if len(spikes) > SPIKES_PER_RUN:
                        k = spikes[SPIKES_PER_RUN]
                    self._spikes_ahead = spikes[:SPIKES_PER_RUN]
                    return k
            # the neuron's next spike, its injector firing on schedule (exact:
            # the ToF that sets the schedule changes only with an arrival)
            s = host.next_output_ms(k)
            return k if s is None else s
        quiet = self._quiet
        if quiet is None or not quiet():
            return None
        return max(min(k, host.injector.next_spike_ms()), host.t_ms)

    def _robot_run_bound(self, end: int) -> int:
        """How far the robot may run on its own from t: before anything the
        host can send once it stops being quiet could arrive (what the host
        sent already is in flight: the robot run takes it along)."""
        t, Q = self.t_ns, self.quantum_ns
        if not self.fast_forward or t % Q:
            return t
        quiet = self._host_quiet_until_ms()
        if quiet is None:
            return t
        self._quiet_ms = quiet
        bound = min(quiet * NS_PER_MS + self.net.min_latency_ns, end)
        return max(t, (bound // Q) * Q)

    def _robot_run(self, R: int) -> None:
        """The robot over the quanta up to R in one kernel call, with the
        datagrams in flight to it delivered in their quanta (it stops after
        the first quantum that sends), then the host's ticks to the same
        instant: exactly the quantum-by-quantum result, because the host
        sends nothing the robot could see before R and nothing the robot
        sent can reach the host before the robot's stop."""
        pc = time.perf_counter
        a = pc()
        t0 = self.t_ns
        inbound = self.net.take_to(ROBOT_ADDR, R - 1)
        to_robot = [(e[2].t_ns, tuple(e[2].src), e[2].payload) for e in inbound]
        up = self._up_leg(self._quiet_ms * NS_PER_MS)
        if self._follow is not None and up is not None:
            beats = self._follow_host(up)
            self.followed_runs += 1
        else:
            beats = self._beats if self._plan_sends(R) else None
        sent, used = self.robot.run_quanta(R, to_robot, beats, up)
        if used < len(inbound):
            self.net.put_back(inbound[used:])   # they arrive after the robot's stop
        t1 = self.robot.t_ns
        report = None
        if self._follow is not None and up is not None and beats.tracking:
            # the host's ticks to the run's end that are still quiet (no
            # send, no receipt: the run moved over them), then its end state
            sent0 = beats.sent
            beats.send_before(t1, up)
            if beats.sent != sent0:
                raise RuntimeError(f"the kernel's host ticks sent a datagram after its robot run's end ({t1} ns): "
                                   f"please report this")
            report = beats.host_report()
            if report["unclean"] or report["diverge_tick"] < self._quiet_ms:
                report = None   # a receipt the kernel does not keep exactly: the replay below
        if beats is not None and beats.sent:
            # in the network now; the host's ticks below send the same bytes
            # at the same instants, or the transport raises (a replay)
            if report is None or self.check_follow:
                self.transport.sent_ahead(beats.sent_datagrams())
            self.kernel_sends += beats.sent
            self.kernel_spikes += beats.spikes_sent
            self.net.sent_by_kernel(HOST_ADDR, ROBOT_ADDR, beats)
        if up is not None and up.sent:
            # the first up.sent of the robot's datagrams are in the network:
            # those arrived by the robot's stop straight to the host's
            # transport where _deliver below would hand them over in the same
            # order, the rest in flight to the host
            self.kernel_carried += up.sent
            self.transport.deliver_all(self.net.sent_by_kernel(ROBOT_ADDR, HOST_ADDR, up, arrived_by=t1 - 1))
            sent = sent[up.sent:]
        if used and self.on_robot_datagrams is not None:
            self.on_robot_datagrams(to_robot[:used])   # as _deliver reports its own
        # the sinks hear the last quantum's bytes at its start, as when stepped one by one
        self.t_ns = max(t0, t1 - self.quantum_ns)
        self.robot.flush_sinks()
        b = pc()
        self._deliver(t1 - 1, robot_ok=False)
        planned = self._quiet_ms
        if up is not None and up.receipts:
            planned = min(planned, up.diverge_tick)   # the kernel followed the host's ticks up to there
        self.transport.planned_until_ns = planned * NS_PER_MS
        try:
            if report is not None:
                self._adopt_host(report, t1)
            self._host_bulk(t1, stop_on_send=False)   # the ticks the kernel did not run (from its next command)
        finally:
            self.transport.planned_until_ns = 0
        if self.transport.sent_ahead_left():
            raise RuntimeError(f"the kernel sent {self.transport.sent_ahead_left()} datagram(s) for the host that "
                               f"its ticks to {t1} ns did not send: please report this")
        host_recs = self._host_cursor.pull(self.host) if self.trace.enabled else []
        c = pc()
        self.timing["robot"] += b - a
        self.timing["host"] += c - b
        self._finish_move(sent, host_recs, t1, c)

    def _beats_usable(self) -> bool:
        """The kernel's robot run can send the host's heartbeats (HostBeats):
        set up for this network, nobody hooked on the robot's datagrams, the
        link sending to the robot's address (HostBeats' destination), its
        next sends known (its heartbeats, its predicted spikes)."""
        link = self.host.link
        return (self._beats is not None and self.on_robot_datagrams is None and tuple(link.robot) == ROBOT_ADDR
                and link.sends_known(BEATS_PER_RUN + SPIKES_PER_RUN))

    def _up_leg(self, until_ns: int):
        """The kernel's leg toward the host (HostBeats), set up for the next
        robot run, or None where the run needs the Python path: the
        heartbeats' conditions (_beats_usable: no replay hook, no link tap,
        the session open), no message hook on the host (a user's callback
        must see each datagram when it arrives), something accepted already
        (RobotLink.record_only_rule). It carries the quanta that end by
        until_ns (the host's sends before it are all planned)."""
        if self._up is None or self.host.on_message is not None or not self._beats_usable():
            return None
        rule = self.host.link.record_only_rule()
        if rule is None:
            return None
        self._up.plan([], [], self.net._order)
        self._up.expect(_ROBOT_IP, ROBOT_ADDR[1], _HOST_IP, HOST_ADDR[1], *rule, until_ns)
        return self._up

    def _followable(self) -> tuple | None:
        """_host_followable at this instant (asked twice a move: whether to
        move over the idle stretch, then by the run's bound)."""
        if self._followable_at[0] != self.t_ns:
            self._followable_at = (self.t_ns, self._host_followable())
        return self._followable_at[1]

    def _host_followable(self) -> tuple | None:
        """The host as the kernel's robot run can run its ticks itself
        (HostBeats.follow: its heartbeats, its receipts of the robot's
        datagrams, its injectors and reference neurons, their SPIKEs), or
        None where the run needs the Python path: the up leg's conditions
        (_up_leg: the heartbeats' ones, no message hook, something accepted
        already), an untagged link, receipts not cut by a wall-clock budget,
        the reference backend's neurons on the native tick loop, fed one per
        sonar by the rig's injectors, at the scheduler's instant.
        (mode, consts, states, rings, [(last firing, ISI)])."""
        host = self.host
        if (not self._scheduled or self._up is None or host.link.key is not None or host.rx_budget_ns is not None
                or host.t_ms * NS_PER_MS != self.t_ns or self._up_leg(_NEVER) is None):
            return None
        neurons = _reference_neurons(host.backend, host.sonars)
        if neurons is None:
            return None
        injectors = [host.injector] if host.sonars == 1 else getattr(host.injector, "sonars", None)
        if (type(host.injector) is not (Injector if host.sonars == 1 else SonarInjectors)
                or any(type(j) is not Injector for j in injectors)):
            return None
        T = host.t_ms
        if any(j.next_spike_ms() != max(j.last_ms + j.isi_ticks, T) for j in injectors) or \
                any(st[0] != T for st in neurons[2]):
            return None   # not where a run from T starts them (Injector.next_spike_ms)
        if any(a <= (T - 1) * NS_PER_MS for a, _, _ in self.transport.inbox()):
            return None   # one left waiting by an earlier tick (its poll's limit): taken late, not at its tick
        return (*neurons, [(j.last_ms, j.isi_ticks) for j in injectors])

    def _follow_host(self, up):
        """The kernel's HostBeats set up to run the host's ticks during the
        next robot run (_follow: the host as _host_followable found it), up
        to its next command, and the up leg to take its receipts."""
        host = self.host
        link = host.link
        mode, consts, states, rings, injectors = self._follow
        self._beats.follow(mode, consts, states, rings, injectors, link.session, link.tx_seq, SESSION_SEQ_LIMIT,
                           link.next_due_ms(), link.heartbeat_ms, link.tof_ack, host.send_spikes, self._quiet_ms,
                           self.net._order)
        before = [(t, -1, d) for t, d, src in self.transport.inbox() if tuple(src) == ROBOT_ADDR]
        before += [(t, o, d) for t, o, d, src in self.net.in_flight_to(HOST_ADDR) if src == ROBOT_ADDR]
        tr = link.tracker
        up.expect_receipts(link.session, before, tr.first, tr.last, tr.window, host.max_datagrams_per_tick,
                           self.net.min_latency_ns, self.quantum_ns)
        if link.followable():
            # the host's end state kept as its ticks run there (_adopt_host)
            self._beats.track(_PAYLOAD_SIZES, _FROM_ROBOT, -1 if link._heard_ms is None else link._heard_ms,
                              _link.PEER_SILENCE_MS, bool(getattr(_neurons_of(host.backend), "record", False)))
        return self._beats

    def _adopt_host(self, r: dict, t1: int) -> None:
        """The host after a followed robot run: its ticks up to r["tick"]
        (the run's end, or its next command's tick) adopted from the
        kernel's end state (HostBeats.host_report: the host classes'
        adopt_followed entry points) instead of replayed in Python, and the
        datagrams its ticks received taken off its transport. With
        check_follow the Python host replays them (the oracle) and a copy
        adopts: FollowMismatch names the first field that differs."""
        host, tr = self.host, self.transport
        T1 = r["tick"]
        if self.check_follow:
            adopted = self._host_copy()
            adopted.adopt_followed(r, _neurons_of(adopted.backend))
            now = tr.now_ns if r["last_clock"] < 0 else r["last_clock"] * NS_PER_MS
            inbox = [e for e in tr.inbox() if e[0] > (T1 - 1) * NS_PER_MS]
            want = _host_fields(adopted, now, inbox)
            self._host_bulk(T1 * NS_PER_MS, stop_on_send=False)
            got = _host_fields(host, tr.now_ns, list(tr.inbox()))
            _compare_fields(want, got, f"the robot run to {t1} ns (host ticks to {T1})")
            self.checked_runs += 1
            self.adopted_runs += 1
            return
        inbox = tr.inbox()
        taken = 0
        while inbox and inbox[0][0] <= (T1 - 1) * NS_PER_MS:   # received at a tick before T1
            inbox.popleft()
            taken += 1
        if taken != r["rx"]:
            raise RuntimeError(f"the kernel's host ticks to {T1} received {r['rx']} datagram(s), its transport "
                               f"held {taken}: please report this")
        host.adopt_followed(r, _neurons_of(host.backend))
        if r["last_clock"] >= 0:
            tr.now_ns = r["last_clock"] * NS_PER_MS
        self.adopted_runs += 1

    def _host_copy(self):
        """A copy of the host stack for check_follow to adopt a run's end
        state on: its link, injectors, neurons and timelines its own (the
        transport and the rig's clock shared, never used by adopt_followed)."""
        import copy

        host = self.host
        neurons = _neurons_of(host.backend)
        memo = {id(self.transport): self.transport, id(self): self}
        if neurons is not host.backend:   # a PyNN script's backend: only its reduced bank runs (copied alone)
            shim = copy.copy(host.backend)
            shim._bank = copy.deepcopy(neurons, memo)
            memo[id(host.backend)] = shim
        new = copy.deepcopy(host, memo)
        return new

    def _plan_sends(self, R: int) -> list[tuple[int, bytes]]:
        """What the host sends before its robot run bound's first other
        send (its heartbeats and predicted output spikes), planned into the
        kernel's HostBeats for a robot run up to R; [(t_ns, datagram)]."""
        if not self._beats_usable():
            return []
        plan = self.host.link.sends_ahead(min(self._quiet_ms, -(-R // NS_PER_MS)), self._spikes_ahead,
                                          BEATS_PER_RUN + SPIKES_PER_RUN)
        if plan:
            plan = [(T * NS_PER_MS, d) for T, d in plan]
            self._beats.plan([t for t, _ in plan], [d for _, d in plan], self.net._order)
        return plan

    def _finish_move(self, sent: list, host_recs: list, t1: int, since: float) -> None:
        """After a move to t1: the robot's datagrams into the network, the
        trace records merged, the path sampled."""
        for t, src, dst, payload in sent:
            self.net.send(t, src, dst, payload)
        self._merge_trace(host_recs, self.robot.take_trace())
        if self.sample_path:
            self.path_xy.extend(self.robot.take_path())
        self.timing["network"] += time.perf_counter() - since
        self.t_ns = t1

    def run(self, duration_s: float | None = None, progress: Callable[[float, float], None] | None = None) -> dict:
        """Run to `duration_s` of virtual time (default: the scenario's); never past it."""
        end = int(round((duration_s if duration_s is not None else self.scn.duration_s) * 1e9))
        w0 = time.perf_counter()
        self._followable_at = (-1, None)   # a caller may have hooked or re-pointed the host since
        if self.fast_forward:
            self.robot.set_peek(end)
        next_report = 0.0
        # Python's cyclic collector waits for the end of each move (_collect_after_move)
        collecting = gc.isenabled()
        try:
            while self.t_ns < end:
                if collecting:
                    gc.disable()
                self._advance(end)
                if collecting:
                    gc.enable()
                    _collect_after_move()
                if progress is not None:
                    now = time.perf_counter()
                    if now >= next_report:
                        progress(self.t_ns / 1e9, end / 1e9)
                        next_report = now + 0.1
        finally:
            if collecting:
                gc.enable()
        if progress is not None:
            progress(self.t_ns / 1e9, end / 1e9)
        self.wall_s += time.perf_counter() - w0
        self._trace_decisions()
        return self.summary()

    # ------------------------------------------------------------ decisions
    def decisions(self) -> list:
        """The Romeo's decisions so far with their margins (rtod_emu.decisions):
        maxHits from the firmware's own readings, the time decisions from
        the trace (none when it is off)."""
        return self._decision_columns().list()

    def _decision_columns(self):
        """decisions() as columns (rtod_emu.decisions.Decisions): what run()'s
        DECISION records and the summary read, without a Decision each."""
        from rtod_emu import decisions as dec

        romeo = self.robot.boards.get("romeo")   # a declaration may have none
        if romeo is not None:
            self._romeo_obs += romeo.take_observations()
        # what they are derived from: the run's time, the observations, the
        # records (DECISION records are not an input: run() adds them, then
        # summary() asks again, and gets the same ones without a second pass)
        key = (self.t_ns, len(self._romeo_obs), len(self.trace.records))
        if self._decided is not None and self._decided[0] == key:
            return self._decided[1]
        with _collector_paused():
            # (from_trace reads SENSOR, SPIKE_PULSE and UART_DOWN records only: the DECISION ones pass by)
            ds = dec.from_trace_columns(self.trace.records, self._romeo_obs,
                                        int(self.scn.sensor["echo_delay_us"] * 1000))
        self._decided = (key, ds)
        return ds

    def _trace_decisions(self) -> None:
        """DECISION records of the decisions within TRACE_MARGIN_US of their
        threshold, at their instants (recomputed over the whole run, so a run
        in pieces gives the records of one run)."""
        from rtod_emu import decisions as dec

        if not self.trace.enabled:
            return
        ds = self._decision_columns()
        with _collector_paused():
            self.trace.records = [r for r in self.trace.records if r[1] != _DECISION]
            for d in ds.within(dec.TRACE_MARGIN_US):
                self.trace.add(d.t_ns, Kind.DECISION, d.trace_data())
        self._decided = ((self.t_ns, len(self._romeo_obs), len(self.trace.records)), ds)

    # ------------------------------------------------------------ reporting
    def summary(self) -> dict:
        h = self.host.summary()
        net = {f"{s[0]}:{s[1]}->{d[0]}:{d[1]}": vars(c) for (s, d), c in self.net.stats.items()}
        rc = self.robot.counters()
        drops = {
            "uart_romeo_to_huzzah32": {k: v for k, v in rc["uart_romeo_to_huzzah32"].items() if k != "bytes"},
            "uart_huzzah32_to_romeo": {k: v for k, v in rc["uart_huzzah32_to_romeo"].items() if k != "bytes"},
            "spike_line_lost_short": rc["spike_line"]["lost_short"],
            "udp": {k: {kk: v for kk, v in c.items() if kk in ("lost", "duplicated", "reordered", "corrupted")}
                    for k, c in net.items()},
            "host_link": {k: v for k, v in h["link"].items() if k not in ("accepted", "sent")},
            "host_late_datagrams": self.transport.late,
        }
        bs = h.get("bridge_status")
        if bs:  # the HUZZAH32's own counters, from its last BRIDGE_STATUS datagram
            drops["bridge"] = {k: v for k, v in bs.items() if k != "spikes_out"}
        rs = h.get("romeo_status")
        if rs:  # the Romeo's own counters, from its last ROMEO_STATUS frame
            drops["romeo"] = {k: v for k, v in rs.items() if k != "failsafe_stops"}
        world = self.robot.world   # None for a robot without an arena (a replay)
        losses, bookkeeping = self._losses(rc, net, h["link"], rs)
        return {
            "scenario": self.scn.name,
            "seed": self.scn.seed,
            "firmware": self.scn.firmware,
            "romeo_core": self.scn.romeo_core,
            "sim_time_s": self.t_ns / 1e9,
            "wall_time_s": round(self.wall_s, 3),
            "speed_x_realtime": round(self.t_ns / 1e9 / self.wall_s, 1) if self.wall_s > 0 else None,
            "quantum_ms": self.quantum_ns / NS_PER_MS,
            "fast_forward": self.fast_forward,
            "passes_skipped": rc["romeo_core"]["passes_skipped"] + rc["huzzah32_core"]["passes_skipped"],
            "quanta_stepped": self.quanta_stepped,
            "tof_messages": h["tof_received"],
            "injected_spikes": h["injected"],
            "output_spikes": h["output_spikes"],
            "spike_pulses": rc["spike_line"]["pulses"],
            "turns": self.robot.motors.turns,
            # turns by direction (the three-sonar robot turns both ways; `turns` counts right turns)
            "turns_left": sum(1 for c in self.robot.motors.changes if c[1] == "turn_left"),
            "turns_right": self.robot.motors.turns,
            "collisions": len(world.collisions) if world is not None else 0,
            # the Romeo's count (ROMEO_STATUS, as the host last heard it) and
            # the motor stops the emulator saw (ground truth)
            "failsafe_stops": (rs or {}).get("failsafe_stops", 0),
            "motor_stops": sum(1 for c in self.robot.motors.changes if c[1] == "stopped"),
            "pings": rc["sensor"]["pings"],
            "final_pose": [round(v, 4) for v in tuple(world.pose)[:3]] if world is not None else None,
            # data that should have arrived and did not, per link (the link
            # models' ground truth; docs/emulator.md "Losses and bookkeeping")
            "losses_total": sum(losses.values()),
            "losses": losses,
            # counted, but nothing was lost: sessions, frames before a receiver existed
            "bookkeeping": bookkeeping,
            "drops": drops,
            "time_breakdown_s": {k: round(v, 3) for k, v in self.timing.items()},
            **self._decision_summary(),
        }

    def _decision_summary(self) -> dict:
        from rtod_emu import decisions as dec

        d = dec.summary(self._decision_columns())
        return {"min_decision_margin_us": d.pop("min_decision_margin_us"), "min_decision": d.pop("min_decision"),
                "decisions": d}


    def _losses(self, rc: dict, net: dict, link: dict, romeo_status: dict | None) -> tuple[dict, dict]:
        """Losses per link (units: bytes on the UARTs, pulses on the spike
        line, datagrams on UDP, frames in the Romeo's send queue) and the
        bookkeeping counters that are not losses. Each loss is counted once,
        where it happens: a datagram the network model drops or corrupts,
        one the HUZZAH32 could not send or receive while its WiFi was down
        or its receive queue full, a UART byte dropped, flipped, cut by a
        framing error or overflowing the receive buffer, a spike-line pulse
        too short for the Romeo. The receivers' own detections (sequence
        gaps, CRC failures) are the same losses seen again and stay in
        `drops`."""
        def uart(c: dict) -> int:
            return sum(int(c.get(k) or 0) for k in ("dropped", "flipped", "framing_errors", "baud_mismatch",
                                                     "rx_overflows"))

        up = f"{ROBOT_ADDR[0]}:{ROBOT_ADDR[1]}->{HOST_ADDR[0]}:{HOST_ADDR[1]}"
        down = f"{HOST_ADDR[0]}:{HOST_ADDR[1]}->{ROBOT_ADDR[0]}:{ROBOT_ADDR[1]}"

        def udp(key: str) -> int:
            c = net.get(key, {})
            return int(c.get("lost", 0)) + int(c.get("corrupted", 0))

        wifi = self.robot.huzzah.wifi_info()
        losses = {
            "uart_romeo_to_huzzah32": uart(rc["uart_romeo_to_huzzah32"]),
            "uart_huzzah32_to_romeo": uart(rc["uart_huzzah32_to_romeo"]),
            "spike_line": int(rc["spike_line"].get("lost_short") or 0),
            "udp_robot_to_host": udp(up) + int(wifi.get("udp_tx_dropped", 0)),
            "udp_host_to_robot": udp(down) + int(wifi.get("udp_rx_link_down", 0))
                                 + int(wifi.get("udp_rx_overflows", 0)),
            "romeo_tx_queue": int((romeo_status or {}).get("tx_dropped", 0)),
        }
        bookkeeping = {
            # bytes sent before the other side had opened its UART (the boot hello)
            "uart_lost_no_receiver": int(rc["uart_romeo_to_huzzah32"].get("lost_no_receiver", 0))
                                     + int(rc["uart_huzzah32_to_romeo"].get("lost_no_receiver", 0)),
            # datagrams that reached the HUZZAH32 before its firmware had bound the port
            "udp_rx_no_socket": int(wifi.get("udp_rx_no_socket", 0)),
            "udp_duplicated": sum(int(c.get("duplicated", 0)) for c in net.values()),
            "udp_reordered": sum(int(c.get("reordered", 0)) for c in net.values()),
            "sessions_opened": int(link.get("sessions_opened", 0)),
            "challenges": int(link.get("challenges", 0)),
            # spikes and commands the host held back: no session open yet
            "host_spikes_no_session": int(link.get("spikes_no_session", 0)),
        }
        return losses, bookkeeping


def _host_fields(host, now_ns: int, inbox: list) -> dict:
    """Everything the host's ticks write, as plain values by a dotted name
    (check_follow's comparison): every attribute of the stack, its link and
    the link's trackers, its injectors, its reference neurons (their
    closures' state, rings and recordings), the transport's clock and what
    waits in its inbox. Walked generically, so that an attribute the tick
    path gains is compared too."""
    out: dict = {"transport.now_ns": now_ns, "transport.inbox": [(t, bytes(d)) for t, d, _ in inbox]}

    def plain(v):
        if isinstance(v, dict):
            return [(k, plain(x)) for k, x in v.items()]   # key order too (summary.json keeps it)
        if isinstance(v, (set, frozenset)):
            return sorted(v)
        if isinstance(v, (list, tuple, collections.deque)) or type(v).__name__ == "array":
            return [plain(x) for x in v]
        return v

    def walk(prefix: str, obj, skip=()):
        for k, v in vars(obj).items():
            if k in skip or callable(v):
                continue
            if hasattr(v, "__dict__") and not isinstance(v, type):
                continue   # an object of its own: walked explicitly below, or not the host's state
            out[f"{prefix}.{k}"] = plain(v)

    walk("host", host)
    link = host.link
    walk("link", link, skip=("_sends_encoded",))   # (sends_ahead's cache: which bytes are encoded, not state)
    walk("link.tracker", link.tracker)
    walk("link._done", link._done)
    injs = [host.injector] if host.sonars == 1 else host.injector.sonars
    if host.sonars > 1:
        walk("injector", host.injector, skip=("sonars",))
    for j, inj in enumerate(injs):
        walk(f"injector[{j}]", inj)
    neurons = _neurons_of(host.backend)
    each = [neurons] if not hasattr(neurons, "neurons") else neurons.neurons
    if hasattr(neurons, "neurons"):
        walk("neurons", neurons, skip=("_get", "_put", "_rings", "neurons", "_consts", "inject_default"))
    for j, b in enumerate(each):
        out[f"neuron[{j}].state"] = plain(b._native[1]())
        out[f"neuron[{j}].ring"] = plain(b._ring)
        for name in ("_times", "_v", "_g", "_spikes", "_inputs"):
            out[f"neuron[{j}].{name}"] = plain(getattr(b, name))
    return out


def _compare_fields(want: dict, got: dict, where: str) -> None:
    """FollowMismatch at the first field (in _host_fields' order) whose
    adopted value (want) is not the replayed one (got)."""
    for k in list(got) + [k for k in want if k not in got]:
        a, b = want.get(k, "<missing>"), got.get(k, "<missing>")
        if a != b:
            def short(v):
                t = repr(v)
                return t if len(t) <= 300 else t[:300] + "..."
            raise FollowMismatch(f"after {where} the host adopted from the kernel differs from its replay at "
                                 f"{k}: adopted {short(a)}, replayed {short(b)}")


_ = _robot   # robot.py is the declaration; importing it here keeps one place for the constants
