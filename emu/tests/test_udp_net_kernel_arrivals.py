"""UdpNetwork.sent_by_kernel(..., arrived_by=t): a kernel run's datagrams
that arrive by t handed back at once (the rig gives them to the host's
transport, LockstepTransport.deliver_all) instead of going through the
network's queue; the same datagrams, order, counters and what stays in
flight as sent_by_kernel then deliver_until(t), and the queue's path
wherever something else in flight arrives by t."""
from __future__ import annotations

from rtod_emu.models.udp_net import UdpNetwork

ROBOT = ("192.168.4.2", 5005)
HOST = ("192.168.4.1", 5006)


class FakeBeats:
    """What sent_by_kernel reads of a kernel run's HostBeats: its datagrams
    in flight [(arrival, push order, sent_ns, copy, payload)], in the
    kernel's order (send order: not arrival order with reordering)."""

    def __init__(self, flight, order):
        self.flight = flight
        self.sent = len(flight)
        self.delivered = 0
        self.order = order

    def counts(self):
        return (0, 0, 0, 1, 1, 0, 0)

    def in_flight(self):
        return list(self.flight)


FLIGHT = [(5_000_000, 10, 3_000_000, 0, b"a"), (4_000_000, 11, 3_500_000, 0, b"b"),   # b reordered ahead of a
          (5_000_000, 12, 3_600_000, 1, b"c"), (9_000_000, 13, 7_000_000, 0, b"d")]   # c ties a: push order


def _both(pre=()):
    nets = []
    for _ in range(2):
        net = UdpNetwork(latency_ns=1_000_000, jitter_ns=0)
        for t, src, dst, p in pre:
            net.send(t, src, dst, p)
        nets.append(net)
    return nets


def _state(net):
    return ({k: vars(c) for k, c in net.stats.items()}, sorted((a, o, d) for a, o, d in net._queue), net._order)


def test_arrived_by_equals_the_queue_s_path():
    queued, direct = _both()
    queued.sent_by_kernel(ROBOT, HOST, FakeBeats(FLIGHT, 14))
    via_queue = [(d.t_ns, d.payload, tuple(d.src)) for d in queued.deliver_until(6_000_000)]
    got = direct.sent_by_kernel(ROBOT, HOST, FakeBeats(FLIGHT, 14), arrived_by=6_000_000)
    assert got == via_queue == [(4_000_000, b"b", ROBOT), (5_000_000, b"a", ROBOT), (5_000_000, b"c", ROBOT)]
    assert _state(direct) == _state(queued)
    assert direct.stats[(ROBOT, HOST)].delivered == 3
    assert direct.next_arrival_ns() == 9_000_000 and direct._order == 14


def test_arrived_by_inclusive_and_none_arrived():
    net = UdpNetwork()
    assert [p for _, p, _ in net.sent_by_kernel(ROBOT, HOST, FakeBeats(FLIGHT, 14), arrived_by=4_000_000)] == [b"b"]
    net = UdpNetwork()
    assert net.sent_by_kernel(ROBOT, HOST, FakeBeats(FLIGHT, 14), arrived_by=3_999_999) == []
    assert net.in_flight() == 4 and net.stats[(ROBOT, HOST)].delivered == 0


def test_something_else_arriving_first_keeps_the_queue_s_path():
    # a heartbeat to the robot in flight, arriving at 4 ms (sent at 3 ms, 1 ms latency)
    pre = [(3_000_000, HOST, ROBOT, b"hb")]
    queued, direct = _both(pre)
    queued.sent_by_kernel(ROBOT, HOST, FakeBeats(FLIGHT, 14))
    assert direct.sent_by_kernel(ROBOT, HOST, FakeBeats(FLIGHT, 14), arrived_by=6_000_000) == []
    assert _state(direct) == _state(queued)
    # hb ties b at 4 ms and was pushed first: the queue interleaves them
    assert [d.payload for d in direct.deliver_until(6_000_000)] == [b"hb", b"b", b"a", b"c"]


def test_something_else_arriving_later_is_left_in_flight():
    pre = [(8_000_000, HOST, ROBOT, b"hb")]   # arrives at 9 ms, after the robot's stop
    queued, direct = _both(pre)
    queued.sent_by_kernel(ROBOT, HOST, FakeBeats(FLIGHT, 14))
    via_queue = [(d.t_ns, d.payload, tuple(d.src)) for d in queued.deliver_until(6_000_000)]
    assert direct.sent_by_kernel(ROBOT, HOST, FakeBeats(FLIGHT, 14), arrived_by=6_000_000) == via_queue
    assert _state(direct) == _state(queued)
