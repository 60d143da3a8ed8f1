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

One-way faults (keyword-only): ``loss_to`` overrides ``loss`` for the
datagrams towards one endpoint (one direction: the scenario's
links.udp.up_loss / down_loss), and ``cuts_to`` lists the [t0, t1) windows
in which every datagram sent towards an endpoint is lost (the events
uplink_down / uplink_up, downlink_down / downlink_up). Neither takes a draw
of its own.

Realistic WiFi effects (keyword-only, all off by default; ``wifi.py``):
a heavy-tailed extra delay (``tail``), Gilbert-Elliott burst loss
(``burst``), scheduled stalls (``stalls``, ``stall_mode``) and a replayed
measured delay (``delay_trace``, replacing latency +- jitter). They draw from
a second stream of their own, so the base draws above stay exactly as they
are, with or without them.
"""
from __future__ import annotations

import bisect
import heapq
import random
from dataclasses import dataclass
from typing import NamedTuple

from ._util import check_nonneg, check_prob
from .wifi import STALL_MODES, BurstLoss, DelayTrace, GilbertElliott, TailDelay, check_stalls, uniform_open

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
    # realistic WiFi effects (wifi.py); burst_lost and stall_lost are in `lost` too
    burst_lost: int = 0
    stall_lost: int = 0
    cut_lost: int = 0         # sent while this direction was cut (cuts_to); in `lost` too
    stalled: int = 0          # held by a stall (hold mode), delivered after it
    tail_delayed: int = 0     # got a tail delay > 0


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


def _arrival(entry: tuple) -> int:
    return entry[0]


class UdpNetwork:
    def __init__(self, latency_ns: int = 2_000_000, jitter_ns: int = 1_000_000,
                 loss: float = 0.0, duplicate: float = 0.0, reorder: float = 0.0,
                 reorder_delay_ns: tuple[int, int] = (2_000_000, 5_000_000),
                 corrupt: float = 0.0, seed: int = 0, *, tail: TailDelay | None = None,
                 burst: BurstLoss | None = None, stalls=(), stall_mode: str = "hold",
                 delay_trace: DelayTrace | None = None, loss_to: dict | None = None,
                 cuts_to: dict | None = None):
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
        self._stream = None   # the kernel's NetStream once attached (attach_stream): the base draws come from it
        self._queue: list[tuple[int, int, Delivery]] = []   # (arrival, order, delivery)
        self._order = 0
        self._counters: dict[tuple[Endpoint, Endpoint], LinkCounters] = {}
        if tail is not None and not isinstance(tail, TailDelay):
            raise ValueError(f"tail must be a TailDelay, got {tail!r}")
        if burst is not None and not isinstance(burst, BurstLoss):
            raise ValueError(f"burst must be a BurstLoss, got {burst!r}")
        if delay_trace is not None and not isinstance(delay_trace, DelayTrace):
            raise ValueError(f"delay_trace must be a DelayTrace, got {delay_trace!r}")
        if stall_mode not in STALL_MODES:
            raise ValueError(f"stall_mode must be one of {STALL_MODES}, got {stall_mode!r}")
        self.tail = tail
        self.burst = burst
        self.stalls = check_stalls(stalls)
        merged: list[list[int]] = []           # overlapping stalls merge into one
        for s0, d in self.stalls:
            if merged and s0 <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], s0 + d)
            else:
                merged.append([s0, s0 + d])
        self._stall_starts = [a for a, _ in merged]
        self._stall_ends = [b for _, b in merged]
        self.stall_mode = stall_mode
        self.delay_trace = delay_trace
        self._chain = GilbertElliott(burst, seed) if burst is not None else None
        # the effects' own stream: never touches self._rng
        self._wifi = any(x is not None for x in (tail, burst, delay_trace)) or bool(self.stalls)
        self._wrng = random.Random(f"wifi:{seed}")
        self._n_sent = 0
        self.loss_to = {_check_endpoint("loss_to", ep): check_prob(f"loss_to[{ep}]", p)
                        for ep, p in (loss_to or {}).items()}
        self.cuts_to: dict[Endpoint, list[tuple[int, int]]] = {}
        for ep, windows in (cuts_to or {}).items():
            ws = []
            for w in windows:
                try:
                    t0, t1 = int(w[0]), int(w[1])
                except (TypeError, ValueError, IndexError):
                    raise ValueError(f"cuts_to[{ep}]: windows must be (t0_ns, t1_ns) pairs, got {w!r}") from None
                if t1 < t0:
                    raise ValueError(f"cuts_to[{ep}]: window ends before it starts: {w!r}")
                ws.append((t0, t1))
            self.cuts_to[_check_endpoint("cuts_to", ep)] = sorted(ws)

    # ------------------------------------------------------------------ API
    @property
    def min_latency_ns(self) -> int:
        """Smallest possible send->arrival time (the scheduler's max quantum)."""
        if self.delay_trace is not None:
            return self.delay_trace.min_ns
        return max(0, self.latency_ns - self.jitter_ns)

    def counters(self, src: Endpoint, dst: Endpoint) -> LinkCounters:
        k = (tuple(src), tuple(dst))
        c = self._counters.get(k)
        if c is None:   # (setdefault would build a LinkCounters on every call)
            c = self._counters[k] = LinkCounters()
        return c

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
        # fixed set of draws per datagram (keeps streams aligned across
        # settings). randint(a, b) is a + _randbelow(b - a + 1) and
        # randrange(n) is _randbelow(n) (CPython's random.py): called
        # directly, the same stream without their argument checks, on the
        # lockstep scheduler's hot path (test_model_udp_net: the draws equal them)
        j = self.jitter_ns
        lo, hi = self.reorder_delay_ns
        if self._stream is not None:
            # the same draws from the kernel's copy of the stream (attach_stream)
            r_loss, jit, r_reo, extra, r_dup, jit2, r_cor, cor_pos, cor_val = self._stream.draws(j, lo, hi,
                                                                                                 len(payload))
        else:
            r = self._rng
            below = r._randbelow
            r_loss = r.random()
            jit = below(2 * j + 1) - j if j else 0
            r_reo = r.random()
            extra = lo + below(hi - lo + 1)
            r_dup = r.random()
            jit2 = below(2 * j + 1) - j if j else 0
            r_cor = r.random()
            cor_pos = below(max(1, len(payload)))
            cor_val = 1 + below(255)
        if self._wifi:
            # the effects' own stream: five draws per datagram whatever the settings
            if self._stream is not None:
                u_burst, u_pick1, u_val1, u_pick2, u_val2 = self._stream.wifi_draws()
            else:
                w = self._wrng
                u_burst = w.random()
                u_pick1, u_val1 = uniform_open(w), uniform_open(w)
                u_pick2, u_val2 = uniform_open(w), uniform_open(w)
            n = self._n_sent
            self._n_sent += 1
        cuts = self.cuts_to.get(dst)
        if cuts and any(t0 <= t_ns < t1 for t0, t1 in cuts):
            c.lost += 1
            c.cut_lost += 1
            return
        if r_loss < self.loss_to.get(dst, self.loss):
            c.lost += 1
            return
        stall_end = None
        if self._wifi:
            if self._chain is not None and self._chain.is_bad(t_ns) and u_burst < self.burst.loss_bad:
                c.lost += 1
                c.burst_lost += 1
                return
            stall_end = self._stall_end(t_ns)
            if stall_end is not None and self.stall_mode == "drop":
                c.lost += 1
                c.stall_lost += 1
                return
        if payload and r_cor < self.corrupt:
            b = bytearray(payload)
            b[cor_pos] ^= cor_val
            payload = bytes(b)
            c.corrupted += 1
        if self.delay_trace is not None:
            d1 = d2 = self.delay_trace.delay_ns(t_ns, n)
        else:
            d1, d2 = self.latency_ns + jit, self.latency_ns + jit2
        if self.tail is not None:
            x1, x2 = self.tail.sample_ns(u_pick1, u_val1), self.tail.sample_ns(u_pick2, u_val2)
            if x1:
                c.tail_delayed += 1
            d1, d2 = d1 + x1, d2 + x2
        # held by a stall: the datagram leaves when the radio is back
        t_out = t_ns
        if stall_end is not None:
            t_out = stall_end
            c.stalled += 1
        arrival = max(t_ns, t_out + d1)
        if r_reo < self.reorder:
            arrival += extra
            c.reordered += 1
        self._push(arrival, Delivery(arrival, src, dst, payload, t_ns, 0))
        if r_dup < self.duplicate:
            c.duplicated += 1
            a2 = max(t_ns, t_out + d2)
            self._push(a2, Delivery(a2, src, dst, payload, t_ns, 1))

    def attach_stream(self, stream) -> None:
        """From now on, draw the base stream from `stream` (the kernel's
        NetStream, emu/kernel/host_beats.h), which continues this network's
        stream where it stands: the same draws, in send order, whether this
        model or the kernel's run (HostBeats: the host's heartbeats) sends."""
        stream.setstate(self._rng.getstate())
        stream.set_wifi_state(self._wrng.getstate())
        self._stream = stream

    @property
    def kernel_model_ok(self) -> bool:
        """The kernel's port of send() (HostBeats) is the whole model: the
        base model and stalls (no tail delay, burst loss or delay trace)."""
        return self.tail is None and self.burst is None and self.delay_trace is None

    @property
    def draws_wifi(self) -> bool:
        """A realistic WiFi effect is on: every datagram draws the effects' stream too."""
        return self._wifi

    def stall_windows(self) -> list[tuple[int, int]]:
        """The stalls as merged [start, end) windows, in time order."""
        return list(zip(self._stall_starts, self._stall_ends))

    def loss_for(self, dst: Endpoint) -> float:
        """The loss probability of the datagrams towards `dst` (loss_to, or loss)."""
        return self.loss_to.get(tuple(dst), self.loss)

    def sent_by_kernel(self, src: Endpoint, dst: Endpoint, beats, arrived_by: int | None = None) -> list:
        """The datagrams a kernel run sent from `src` to `dst` (HostBeats,
        drawing from the attached stream): counted as send() counts them,
        the robot's deliveries counted delivered, the rest in flight with
        their arrival and push order. With `arrived_by` (ns), those arriving
        at or before it are returned instead, delivered (counted so), as
        [(arrival, payload, src)] in arrival order, ties in push order:
        what deliver_until(arrived_by) would hand out, without their trip
        through the queue, where nothing else in flight arrives by then
        (else [] and all of them in flight)."""
        src, dst = tuple(src), tuple(dst)
        c = self.counters(src, dst)
        lost, cut_lost, corrupted, reordered, duplicated, stall_lost, stalled = beats.counts()
        c.sent += beats.sent
        c.stall_lost += stall_lost
        c.stalled += stalled
        if self._wifi:
            self._n_sent += beats.sent
        c.lost += lost
        c.cut_lost += cut_lost
        c.corrupted += corrupted
        c.reordered += reordered
        c.duplicated += duplicated
        c.delivered += beats.delivered
        flight = beats.in_flight()
        self._order = beats.order
        arrived = []
        if arrived_by is not None and flight and not (self._queue and self._queue[0][0] <= arrived_by):
            flight.sort()   # (arrival, push order) first: unique, the payloads never compared
            n = bisect.bisect_right(flight, arrived_by, key=_arrival)
            arrived = [(e[0], e[4], src) for e in flight[:n]]
            c.delivered += n
            flight = flight[n:]
        q = self._queue
        for arrival, order, sent_ns, copy, payload in flight:
            heapq.heappush(q, (arrival, order, Delivery(arrival, src, dst, payload, sent_ns, copy)))
        return arrived

    def next_arrival_ns(self) -> int | None:
        return self._queue[0][0] if self._queue else None

    def next_arrival_to(self, dst: Endpoint) -> int | None:
        """Arrival instant of the next datagram in flight to `dst` (None: none)."""
        dst = tuple(dst)
        times = [a for a, _, d in self._queue if tuple(d.dst) == dst]
        return min(times) if times else None

    def in_flight_to(self, dst: Endpoint) -> list[tuple[int, int, bytes, Endpoint]]:
        """The datagrams in flight to `dst`: [(arrival, push order, payload, src)], in delivery order."""
        dst = tuple(dst)
        return sorted((a, o, d.payload, tuple(d.src)) for a, o, d in self._queue if tuple(d.dst) == dst)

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

    def take_to(self, dst: Endpoint, t_ns: int) -> list[tuple]:
        """The datagrams to `dst` arriving at or before `t_ns`, taken out of
        flight in arrival order (as deliver_until orders them), as opaque
        entries: `Delivery` is entry[2]. What the taker does not deliver goes
        back with put_back(entries)."""
        dst = tuple(dst)
        q = self._queue
        mine = sorted(e for e in q if e[0] <= t_ns and tuple(e[2].dst) == dst)
        if mine:
            keep = set(id(e) for e in mine)
            self._queue = [e for e in q if id(e) not in keep]
            heapq.heapify(self._queue)
            for e in mine:
                self.counters(e[2].src, e[2].dst).delivered += 1
        return mine

    def put_back(self, entries: list[tuple]) -> None:
        """Entries from take_to that were not delivered, in flight again as
        they were (arrival and send order kept)."""
        for e in entries:
            self.counters(e[2].src, e[2].dst).delivered -= 1
            heapq.heappush(self._queue, e)

    # ------------------------------------------------------------ internals
    def _stall_end(self, t_ns: int) -> int | None:
        """End of the stall covering `t_ns`, or None."""
        i = bisect.bisect_right(self._stall_starts, t_ns) - 1
        if i >= 0 and t_ns < self._stall_ends[i]:
            return self._stall_ends[i]
        return None

    def _push(self, arrival: int, d: Delivery) -> None:
        heapq.heappush(self._queue, (arrival, self._order, d))
        self._order += 1
