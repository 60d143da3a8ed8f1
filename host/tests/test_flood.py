"""A flood from the robot's own address cannot stall the host (issue 22):
the receive work of every tick, catch-up included, is bounded by the time
left before the next tick is due, so heartbeats leave on their 100 ms grid.

Bounded and deterministic: the RealtimeRunner runs on a simulated clock
that advances with the work (each datagram the link handles costs a fixed
amount of clock time, as measured on a slow machine, and so does each tick's
own work); the transport always has another flood datagram waiting."""
from __future__ import annotations

import pytest

from rtod_link import protocol
from rtod_host.link import RobotLink
from rtod_host.peer import BridgePeer
from rtod_link.protocol import MsgType
from rtod_host.runtime import HostStack, RealtimeRunner

ROBOT = ("192.168.4.1", 8888)
KEY = b"flood-test-key-0123456789"


class Clock:
    def __init__(self):
        self.ns = 0

    def __call__(self) -> int:
        return self.ns

    def sleep(self, s: float) -> None:
        self.ns += round(s * 1e9)


class FloodTransport:
    """Every recv_nowait returns a datagram: the peer's genuine traffic when
    due, else the next flood datagram; each costs `cost_ns` of the clock."""

    def __init__(self, clock: Clock, flood: list[bytes], cost_ns: int):
        self.clock, self.flood, self.cost_ns = clock, flood, cost_ns
        self.genuine: list[bytes] = []
        self.sent: list[tuple[int, bytes]] = []
        self.i = 0

    def send(self, data, addr):
        self.sent.append((self.clock.ns, bytes(data)))

    def recv_nowait(self):
        self.clock.ns += self.cost_ns
        if self.genuine:
            return self.genuine.pop(0), ROBOT
        self.i += 1
        return self.flood[self.i % len(self.flood)], ROBOT

    def wait(self, timeout):
        return True

    def close(self):
        pass


class SlowBackend:
    """Each step costs clock time (the backend's work and the tick's rest)."""

    name = "slow"

    def __init__(self, clock: Clock, step_ns: int):
        self.clock, self.step_ns = clock, step_ns

    def inject(self):
        pass

    def step(self):
        self.clock.ns += self.step_ns
        return []

    def recording(self):
        return None

    def close(self):
        pass


def _flood(kind: str, session: int) -> list[bytes]:
    out = []
    for i in range(64):
        p = protocol.pack_payload(MsgType.TOF, 1000, i)
        if kind == "unknown session":
            out.append(protocol.encode_datagram(MsgType.TOF, 1000 + i, p, session ^ (i + 1), KEY))
        elif kind == "bad CRC":
            d = bytearray(protocol.encode_datagram(MsgType.TOF, 1000 + i, p, session, KEY))
            d[-1] ^= 0x5A
            out.append(bytes(d))
        else:   # forged tag, valid CRC
            d = bytearray(protocol.encode_datagram(MsgType.TOF, 1000 + i, p, session, KEY))
            d[-3] ^= 0x01
            d[-2:] = protocol.crc16(bytes(d[:-2])).to_bytes(2, "little")
            out.append(bytes(d))
    return out


@pytest.mark.parametrize("kind,cost_us", [("unknown session", 2), ("bad CRC", 6), ("forged tags", 12)])
def test_heartbeats_keep_their_grid_during_a_flood(kind, cost_us):
    clock = Clock()
    tr = FloodTransport(clock, [], cost_us * 1000)
    link = RobotLink(tr, ROBOT, key=KEY)
    peer = BridgePeer(key=KEY)
    # open the session through the peer (no flood yet)
    link.service(0)
    for _ in range(3):
        for _, data in tr.sent[-2:]:
            _, replies = peer.receive(data)
            for r in replies:
                link.handle(r, ROBOT)
    assert link.session_open
    tr.flood = _flood(kind, link.session)
    tr.sent.clear()
    # 700 us of a tick's own work (backend, spikes out, Python on a loaded
    # machine): with a fixed 300 us receive budget a late tick (1.05 ms of
    # work) never catches up, heartbeats drift by tens of ms (measured: 68 ms
    # under forged tags); the budget cut to the time left keeps them on time
    stack = HostStack(link, SlowBackend(clock, 700_000), rx_budget_us=300)
    stack.rx_clock = clock
    runner = RealtimeRunner(stack, clock=clock, sleep=clock.sleep)
    start = clock.ns
    st = runner.run(duration_s=2.0)
    assert st.ticks == 2000
    hb = [t - start for t, d in tr.sent if d[3] == MsgType.CMD_HEARTBEAT]
    assert len(hb) == 19   # ticks 100, 200 ... 1900 (tick 0 sent the SESSION_OPEN)
    # the k-th heartbeat leaves within 20 ms of its grid instant (tick 100 k)
    late = [t - (k + 1) * 100_000_000 for k, t in enumerate(hb)]
    assert max(late) <= 20_000_000 and min(late) >= 0
    assert st.lateness_p99_us <= 5000
    c = link.counters()
    assert c["rx_datagrams"] > 40_000 and c["poll_cut"] > 1000   # the flood was real, and cut


def test_without_the_catch_up_bound_a_late_tick_would_take_a_full_budget():
    """The runner's budget is the time left (minus the tick's reserve): a
    tick that starts late gets 0, i.e. a few datagrams, not rx_budget_us."""
    clock = Clock()
    tr = FloodTransport(clock, [b"x" * 20], 10_000)
    link = RobotLink(tr, ROBOT)
    stack = HostStack(link, SlowBackend(clock, 0), rx_budget_us=300)
    stack.rx_clock = clock
    budgets = []
    real_tick = stack.tick
    stack.tick = lambda b=None: (budgets.append(b), real_tick(b))[1]
    clock.ns = 0
    runner = RealtimeRunner(stack, clock=clock, sleep=clock.sleep)
    runner.run(duration_s=0.01)
    assert budgets[0] == 300_000                      # on time: the whole budget
    assert all(b <= 750_000 for b in budgets)
