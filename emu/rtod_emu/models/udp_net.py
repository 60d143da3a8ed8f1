"""In-process UDP network for lockstep runs (the WiFi between HUZZAH32 and host).

Pure unit: ``send`` a datagram at a virtual instant, ``deliver_until`` collects
the ones that have arrived.  Every datagram gets, from this network's private
``random.Random(seed)``, a fixed set of draws (loss, jitter, reorder, reorder
delay, duplicate, duplicate jitter, corruption), so the outcome of datagram *n*
depends only on the seed and *n*, and two runs with one seed are identical.

Arrival = send + latency + U{-jitter..+jitter} (integer ns, never before the
send instant); a "reordered" datagram gets an extra delay drawn uniformly in
``reorder_delay_ns`` (default 2..5 ms) so that later datagrams overtake it; a
duplicate is a second copy with its own jitter draw.  Payloads are untouched
unless ``corrupt`` > 0 (one byte XORed with a random non-zero value).
"""
from __future__ import annotations

import heapq
import random
from dataclasses import dataclass
from typing import NamedTuple

from ._util import check_nonneg, check_prob

__all__ = ["UdpNetwork", "Delivery", "LinkCounters"]

Endpoint = tuple[str, int]


class Delivery(NamedTuple):
    t_ns: int            # arrival instant
    src: Endpoint
    dst: Endpoint
    payload: bytes
    sent_ns: int = 0     # send instant (for traces / latency checks)
    copy: int = 0        # 0 original, 1 duplicate


@dataclass
class LinkCounters:
    sent: int = 0
    delivered: int = 0
    lost: int = 0
    duplicated: int = 0
    reordered: int = 0
    corrupted: int = 0


def _check_endpoint(name: str, ep) -> Endpoint:
    try:
        ip, port = ep
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (ip, port) tuple, got {ep!r}") from None
    if not isinstance(ip, str) or not ip:
        raise ValueError(f"{name}: ip must be a non-empty string, got {ip!r}")
    if isinstance(port, bool) or not isinstance(port, int) or not (0 <= port <= 65535):
        raise ValueError(f"{name}: port must be an int in 0..65535, got {port!r}")
    return (ip, port)


class UdpNetwork:
    def __init__(self, latency_ns: int = 2_000_000, jitter_ns: int = 1_000_000,
                 loss: float = 0.0, duplicate: float = 0.0, reorder: float = 0.0,
                 reorder_delay_ns: tuple[int, int] = (2_000_000, 5_000_000),
                 corrupt: float = 0.0, seed: int = 0):
        self.latency_ns = check_nonneg("latency_ns", latency_ns, integer=True)
        self.jitter_ns = check_nonneg("jitter_ns", jitter_ns, integer=True)
        self.loss = check_prob("loss", loss)
        self.duplicate = check_prob("duplicate", duplicate)
        self.reorder = check_prob("reorder", reorder)
        self.corrupt = check_prob("corrupt", corrupt)
        try:
            lo, hi = reorder_delay_ns
        except (TypeError, ValueError):
            raise ValueError(f"reorder_delay_ns must be a (min, max) pair, got {reorder_delay_ns!r}") from None
        lo = check_nonneg("reorder_delay_ns[0]", lo, integer=True)
        hi = check_nonneg("reorder_delay_ns[1]", hi, integer=True)
        if hi < lo:
            raise ValueError(f"reorder_delay_ns: max {hi} < min {lo}")
        self.reorder_delay_ns = (lo, hi)
        self.seed = seed
        self._rng = random.Random(seed)
        self._queue: list[tuple[int, int, Delivery]] = []   # (arrival, order, delivery)
        self._order = 0
        self._counters: dict[tuple[Endpoint, Endpoint], LinkCounters] = {}

    # ------------------------------------------------------------------ API
    @property
    def min_latency_ns(self) -> int:
        """Smallest possible send->arrival time (the scheduler's max quantum)."""
        return max(0, self.latency_ns - self.jitter_ns)

    def counters(self, src: Endpoint, dst: Endpoint) -> LinkCounters:
        return self._counters.setdefault((tuple(src), tuple(dst)), LinkCounters())

    @property
    def stats(self) -> dict[tuple[Endpoint, Endpoint], LinkCounters]:
        return dict(self._counters)

    def in_flight(self) -> int:
        return len(self._queue)

    def send(self, t_ns: int, src: Endpoint, dst: Endpoint, payload: bytes) -> None:
        t_ns = int(t_ns)
        src = _check_endpoint("src", src)
        dst = _check_endpoint("dst", dst)
        payload = bytes(payload)
        c = self.counters(src, dst)
        c.sent += 1
        r = self._rng
        # fixed set of draws per datagram (keeps streams aligned across settings)
        r_loss = r.random()
        jit = r.randint(-self.jitter_ns, self.jitter_ns) if self.jitter_ns else 0
        r_reo = r.random()
        extra = r.randint(*self.reorder_delay_ns)
        r_dup = r.random()
        jit2 = r.randint(-self.jitter_ns, self.jitter_ns) if self.jitter_ns else 0
        r_cor = r.random()
        cor_pos = r.randrange(max(1, len(payload)))
        cor_val = r.randint(1, 255)
        if r_loss < self.loss:
            c.lost += 1
            return
        if payload and r_cor < self.corrupt:
            b = bytearray(payload)
            b[cor_pos] ^= cor_val
            payload = bytes(b)
            c.corrupted += 1
        arrival = max(t_ns, t_ns + self.latency_ns + jit)
        if r_reo < self.reorder:
            arrival += extra
            c.reordered += 1
        self._push(arrival, Delivery(arrival, src, dst, payload, t_ns, 0))
        if r_dup < self.duplicate:
            c.duplicated += 1
            a2 = max(t_ns, t_ns + self.latency_ns + jit2)
            self._push(a2, Delivery(a2, src, dst, payload, t_ns, 1))

    def next_arrival_ns(self) -> int | None:
        return self._queue[0][0] if self._queue else None

    def deliver_until(self, t_ns: int) -> list[Delivery]:
        """Datagrams arriving at or before ``t_ns`` (inclusive: for a quantum
        [t, t+Q) call ``deliver_until(t + Q - 1)``), in arrival order; ties in
        the order of the ``send`` calls (sends need not be in time order: two
        sources may each send a quantum's worth, one after the other)."""
        out = []
        q = self._queue
        while q and q[0][0] <= t_ns:
            _, _, d = heapq.heappop(q)
            self.counters(d.src, d.dst).delivered += 1
            out.append(d)
        return out

    # ------------------------------------------------------------ internals
    def _push(self, arrival: int, d: Delivery) -> None:
        heapq.heappush(self._queue, (arrival, self._order, d))
        self._order += 1
