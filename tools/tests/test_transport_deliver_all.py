"""LockstepTransport.deliver_all: a robot run's arrivals handed to the host's
transport at once (UdpNetwork.sent_by_kernel(..., arrived_by)), as deliver()
of each in turn: the same inbox, the same count of late ones."""
from __future__ import annotations

from rtod_emu.models.udp_net import UdpNetwork
from rtod_emu.robot import ROBOT_ADDR
from rtod_tools.cosim import LockstepTransport

ARRIVALS = [(4_000_000, b"b", ROBOT_ADDR), (5_000_000, b"a", ROBOT_ADDR), (7_000_000, b"c", ROBOT_ADDR)]


def _pair(now_ns):
    one, all_ = LockstepTransport(UdpNetwork()), LockstepTransport(UdpNetwork())
    one.now_ns = all_.now_ns = now_ns
    one.deliver(1_000_000, b"x", ROBOT_ADDR)
    all_.deliver(1_000_000, b"x", ROBOT_ADDR)
    for t, p, src in ARRIVALS:
        one.deliver(t, p, src)
    all_.deliver_all(list(ARRIVALS))
    return one, all_


def test_deliver_all_as_deliver_each():
    for now in (0, 4_000_000, 5_000_001, 9_000_000):
        one, all_ = _pair(now)
        assert list(all_.inbox()) == list(one.inbox())
        assert all_.late == one.late
    assert _pair(5_000_001)[1].late == 3   # x, b and a arrived before the host's clock
    assert _pair(0)[1].late == 0


def test_deliver_all_nothing():
    tr = LockstepTransport(UdpNetwork())
    tr.now_ns = 10
    tr.deliver_all([])
    assert not tr.inbox() and tr.late == 0
