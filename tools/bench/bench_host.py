#!/usr/bin/env python3
"""Host stack benchmark: real-time tick lateness and UDP ToF-in -> spike-out
latency on loopback. Prints figures; asserts nothing.

    python tools/bench/bench_host.py [--quick] [--backend reference|fake]

Part 1, tick lateness: the RealtimeRunner runs the host stack (UDP on
127.0.0.1, the chosen backend) for --seconds (60; --quick 5) while a robot
peer in a separate process sends one ToF every 240 ms (the robot's rate:
4 pings of 60 ms), cycling 60, 1000, 2294, 5883 us, and swallows the
spikes. Lateness of a tick = the wall clock when the tick starts minus when
it was due (start + T ms).

Part 3, floods: the peer adds a flood of junk datagrams from a foreign port
for 4 s; tick lateness with the receive work per tick bounded by count only
and by count and wall time (rx_budget_us).

Part 2, ToF -> spike latency (definition). Each trial starts from rest: the
peer sends ToF 5883 us and waits 0.6 s (no output, the neuron decays back to
rest, the injector does not fire: its ISI is 1.001 s; plus a random 0..1 ms
so that arrivals are not phase-locked to the host's ticks). Then it sends one
TOF = 60 us datagram, stamped t0 just before sendto(), and waits for the
first SPIKE datagram, stamped t1 right after recvfrom(); latency = t1 - t0.
The host takes that ToF at its next tick T (0..1 ms after arrival), injects
at T, T+2, T+4 ... and the network needs D ticks until its first output
spike (T + D; D is a property of the network, read from the host's own
timelines per trial). So latency = wait for the tick boundary (< 1 ms) +
D ms + host/UDP overhead; the "overhead" column is latency - D ms.
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import loopback_peer, machine, machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse
import collections
import json
import random
import socket
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "host"))

import numpy as np  # noqa: E402

from rtod_link import protocol  # noqa: E402
from rtod_host.link import RobotLink, UdpTransport  # noqa: E402
from rtod_host.peer import BridgePeer  # noqa: E402
from rtod_link.protocol import MsgType  # noqa: E402
from rtod_host.runtime import HostStack, RealtimeRunner  # noqa: E402
from rtod_host.snn.base import Recording  # noqa: E402


class BenchFakeBackend:
    """Stand-in when the reference backend is not available: one output spike
    when 3 input spikes arrived (1-tick delay) within 10 ticks."""

    name = "fake(3 inputs in 10 ticks)"

    def __init__(self):
        self._t = 0
        self._pending = collections.Counter()
        self._arrivals: collections.deque = collections.deque()

    @property
    def t_ms(self):
        return self._t

    def inject(self):
        self._pending[self._t + 1] += 1

    def step(self):
        t = self._t
        for _ in range(self._pending.pop(t, 0)):
            self._arrivals.append(t)
        while self._arrivals and self._arrivals[0] <= t - 10:
            self._arrivals.popleft()
        out = []
        if len(self._arrivals) >= 3:
            out = [0]
            self._arrivals.clear()
        self._t += 1
        return out

    def recording(self):
        z = np.zeros(0)
        return Recording(z, z, z, z, z)

    def close(self):
        pass


def make_backend(kind: str):
    if kind in ("auto", "reference"):
        try:
            from rtod_host import snn
            return snn.make_backend("reference", snn.load_network()), "reference"
        except (ImportError, AttributeError) as e:
            if kind == "reference":
                raise SystemExit(f"bench_host: reference backend not available: {e}")
            print(f"note: reference backend not available ({e}); using the fake backend", flush=True)
    return BenchFakeBackend(), "fake"


def _tof(peer, us):
    return peer.encode(MsgType.TOF, protocol.pack_payload(MsgType.TOF, us, 0))


def _serve(s, peer, host_addr, data):
    """One datagram from the host through the bridge's session rules
    (BridgePeer): answers sent; returns the accepted datagram or None."""
    m, replies = peer.receive(data)
    for r in replies:
        s.sendto(r, host_addr)
    return m


def _open_session(s, peer, host_addr, timeout_s=10.0):
    """Wait for the host's session (it opens one at its tick 0)."""
    end = time.monotonic() + timeout_s
    while peer.session is None and time.monotonic() < end:
        s.settimeout(0.05)
        try:
            data, _ = s.recvfrom(64)
        except (socket.timeout, BlockingIOError):
            continue
        _serve(s, peer, host_addr, data)


# ------------------------------------------------------------------ peer processes

def peer_stream(bind_ip, host_addr, seconds, ready, results):
    """Robot-like traffic for part 1."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((bind_ip, 0))
    s.settimeout(0.01)
    ready.put(s.getsockname())
    values = [60, 1000, 2294, 5883]
    peer = BridgePeer()
    _open_session(s, peer, host_addr)
    s.settimeout(0.01)
    seq, spikes, nxt = 0, 0, time.monotonic()
    end = time.monotonic() + seconds + 1.0
    while time.monotonic() < end:
        if time.monotonic() >= nxt:
            s.sendto(_tof(peer, values[(seq // 4) % len(values)]), host_addr)
            seq += 1
            nxt += 0.24
        try:
            data, _ = s.recvfrom(64)
            m = _serve(s, peer, host_addr, data)
            spikes += m is not None and m.type == MsgType.SPIKE
        except (socket.timeout, BlockingIOError):
            pass
    results.put({"tof_sent": seq, "spikes_received": spikes})


def peer_latency(bind_ip, host_addr, trials, ready, results):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((bind_ip, 0))
    ready.put(s.getsockname())
    peer = BridgePeer()
    lat_ns, spike_t = [], []
    rng = random.Random(12345)

    def drain(until):
        while True:
            left = until - time.monotonic()
            if left <= 0:
                return
            s.settimeout(left)
            try:
                data, _ = s.recvfrom(64)
            except (socket.timeout, BlockingIOError):
                return
            _serve(s, peer, host_addr, data)   # heartbeats, session

    _open_session(s, peer, host_addr)
    for _ in range(trials):
        s.sendto(_tof(peer, 5883), host_addr)
        # rest 0.6 s plus a random 0..1 ms, so the ToF's arrival is not
        # phase-locked to the host's tick boundaries
        # (socket timeouts have 1 ms granularity: the jitter is a spin-wait)
        drain(time.monotonic() + 0.6)
        until = time.perf_counter() + rng.uniform(0.0, 0.001)
        while time.perf_counter() < until:
            pass
        t0 = time.perf_counter_ns()
        s.sendto(_tof(peer, 60), host_addr)
        deadline = time.monotonic() + 0.5
        got = None
        while time.monotonic() < deadline:
            s.settimeout(max(1e-4, deadline - time.monotonic()))
            try:
                data, _ = s.recvfrom(64)
            except (socket.timeout, BlockingIOError):
                break
            t1 = time.perf_counter_ns()
            m = _serve(s, peer, host_addr, data)
            if m is not None and m.type == MsgType.SPIKE:
                got = (t1 - t0, m.fields()[0], t0, t1)
                break
        lat_ns.append(got[0] if got else None)
        spike_t.append(got[1:] if got else None)
    s.sendto(_tof(peer, 5883), host_addr)
    results.put({"lat_ns": lat_ns, "spike_t": spike_t})


def peer_flood(bind_ip, host_addr, seconds, ready, results):
    """Part 3: the robot's traffic (session, a ToF every 240 ms) plus a
    flood of 16-byte junk datagrams from a foreign port, as fast as this
    process can send them, for `seconds`."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((bind_ip, 0))
    ready.put(s.getsockname())
    peer = BridgePeer()
    _open_session(s, peer, host_addr)
    f = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    f.bind((bind_ip, 0))
    f.setblocking(False)
    s.setblocking(False)
    junk = bytes(range(16))
    flood = 0
    nxt = time.monotonic()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for _ in range(64):
            try:
                f.sendto(junk, host_addr)
                flood += 1
            except (BlockingIOError, OSError):
                break
        if time.monotonic() >= nxt:
            s.sendto(_tof(peer, 2294), host_addr)
            nxt += 0.24
        try:
            data, _ = s.recvfrom(64)
            _serve(s, peer, host_addr, data)
        except (BlockingIOError, OSError):
            pass
    results.put({"flood_sent": flood})


def _pct(a, q):
    return float(np.percentile(np.asarray(a, dtype=float), q))


def run_part(kind, target, args_extra, duration_s, spin_ns, rx_budget_us=None):
    host_tr = UdpTransport(("127.0.0.1", 0))
    proc, peer_addr, results = loopback_peer(target, host_tr.local_addr, *args_extra)
    backend, used = make_backend(kind)
    stack = HostStack(RobotLink(host_tr, peer_addr), backend, rx_budget_us=rx_budget_us)
    runner = RealtimeRunner(stack, spin_ns=spin_ns)
    stats = runner.run(duration_s=duration_s)
    try:
        peer = results.get(timeout=30)
    finally:
        proc.join(10)
        stack.close()
    return stack, runner, stats, peer, used


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short runs (5 s, 8 trials)")
    ap.add_argument("--backend", default="auto", choices=["auto", "reference", "fake"])
    ap.add_argument("--seconds", type=float, help="part 1 duration [60; quick 5]")
    ap.add_argument("--trials", type=int, help="part 2 trials [60; quick 8]")
    ap.add_argument("--spin-us", type=int, default=0, help="RealtimeRunner busy-wait margin [0]")
    ap.add_argument("--only", choices=["lateness", "latency", "flood"], help="run one part only")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    a = ap.parse_args(argv)
    seconds = a.seconds or (5.0 if a.quick else 60.0)
    trials = a.trials or (8 if a.quick else 60)
    m = machine()
    print(f"machine: {machine_line()}")
    out = {"machine": m}

    if a.only in (None, "lateness"):
        part1(a, seconds, out)
    if a.only in (None, "latency"):
        part2(a, trials, out)
    if a.only in (None, "flood"):
        part3(a, min(seconds, 4.0), out)
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2, default=str) + "\n")
    return 0


def part1(a, seconds, out):
    stack, runner, st, peer, used = run_part(a.backend, peer_stream, (seconds,), seconds, a.spin_us * 1000)
    print(f"\n[1] tick lateness, RealtimeRunner, backend {used}, {st.ticks} ticks in {st.wall_s:.1f} s "
          f"(spin {a.spin_us} us)")
    print(f"    p50 {st.lateness_p50_us} us   p99 {st.lateness_p99_us} us   max {st.lateness_max_us} us   "
          f"late ticks (>= 1 ms) {st.late_ticks}")
    print(f"    traffic: {len(stack.tof_t)} ToF in, {len(stack.inj_t)} injected, {len(stack.out_t)} spikes out, "
          f"{peer['spikes_received']} received by the peer")
    out["lateness"] = dict(st.as_dict(), backend=used, seconds=seconds)


def part3(a, seconds, out):
    """Tick lateness under a loopback flood, receive work bounded by count
    only (max_datagrams_per_tick 1000) and by count and time (rx_budget_us,
    rtod host's default 300)."""
    out["flood"] = {}
    for budget in (None, 300):
        stack, runner, st, peer, used = run_part(a.backend, peer_flood, (seconds,), seconds, a.spin_us * 1000,
                                                 rx_budget_us=budget)
        c = stack.link.counters()
        what = "count only" if budget is None else f"count + {budget} us per tick"
        print(f"\n[3] flood: {peer['flood_sent']} junk datagrams in {seconds:.0f} s from a foreign port, "
              f"receive bounded by {what}, backend {used}")
        print(f"    tick lateness p50 {st.lateness_p50_us} us   p99 {st.lateness_p99_us} us   "
              f"max {st.lateness_max_us} us   late ticks {st.late_ticks} of {st.ticks}")
        print(f"    host: {c['rx_datagrams']} received ({c['foreign']} foreign), {len(stack.tof_t)} ToF, "
              f"polls cut by the time budget {c['poll_cut']}")
        out["flood"][what] = dict(st.as_dict(), flood_sent=peer["flood_sent"], rx=c["rx_datagrams"],
                                  foreign=c["foreign"], poll_cut=c["poll_cut"])


def part2(a, trials, out):
    dur = trials * 0.75 + 1.0
    stack, runner, st, peer, used = run_part(a.backend, peer_latency, (trials,), dur, a.spin_us * 1000)
    lat = [x for x in peer["lat_ns"] if x is not None]
    missed = sum(1 for x in peer["lat_ns"] if x is None)
    tof_t = np.asarray(stack.tof_t)
    tof_us = np.asarray(stack.tof_us)
    t60 = tof_t[tof_us == 60]
    d_ticks, over, wait_ms, net_ms, out_ms = [], [], [], [], []
    for ln, info in zip(peer["lat_ns"], peer["spike_t"]):
        if ln is None:
            continue
        sp, t0, t1 = info
        before = t60[t60 <= sp]
        if before.size:
            T = int(before[-1])
            d = int(sp - T)
            d_ticks.append(d)
            over.append(ln / 1e6 - d)
            # perf_counter_ns is CLOCK_MONOTONIC on Linux: comparable across processes
            a_ns, b_ns = runner.tick_started_ns(T), runner.tick_started_ns(sp)
            if a_ns is not None and b_ns is not None:
                wait_ms.append((a_ns - t0) / 1e6)
                net_ms.append((b_ns - a_ns) / 1e6)
                out_ms.append((t1 - b_ns) / 1e6)
    print(f"\n[2] ToF(60 us) -> first SPIKE latency on loopback, backend {used}, {len(lat)} trials "
          f"({missed} without a spike)")
    if lat:
        lms = np.asarray(lat) / 1e6
        print(f"    latency  p50 {_pct(lms, 50):.3f} ms   p99 {_pct(lms, 99):.3f} ms   max {lms.max():.3f} ms")
        dc = collections.Counter(d_ticks)
        print("    network delay D (ToF tick -> output tick): " + ", ".join(f"{k} ticks x{v}" for k, v in sorted(dc.items())))
        if over:
            print(f"    overhead = latency - D ms: p50 {_pct(over, 50):.3f} ms   p99 {_pct(over, 99):.3f} ms   "
                  f"(includes the 0..1 ms wait for the next tick)")
        if wait_ms and sys.platform.startswith("linux"):
            def f(x):
                return f"p50 {_pct(x, 50):.3f} / p99 {_pct(x, 99):.3f} ms"
            print(f"    breakdown: ToF sent -> its tick starts {f(wait_ms)}; that tick -> the output tick starts "
                  f"{f(net_ms)}; output tick start -> SPIKE received by the peer {f(out_ms)}")
        out["latency_breakdown_ms"] = {
            "tof_to_tick_p50": round(_pct(wait_ms, 50), 3), "tof_to_tick_p99": round(_pct(wait_ms, 99), 3),
            "tick_to_output_tick_p50": round(_pct(net_ms, 50), 3),
            "output_tick_to_rx_p50": round(_pct(out_ms, 50), 3), "output_tick_to_rx_p99": round(_pct(out_ms, 99), 3),
        } if wait_ms else None
        out["latency"] = {"backend": used, "trials": len(lat), "missed": missed,
                          "p50_ms": round(_pct(lms, 50), 3), "p99_ms": round(_pct(lms, 99), 3),
                          "max_ms": round(float(lms.max()), 3), "network_delay_ticks": dict(dc),
                          "overhead_p50_ms": round(_pct(over, 50), 3) if over else None,
                          "overhead_p99_ms": round(_pct(over, 99), 3) if over else None}
    print(f"    tick lateness during part 2: p50 {st.lateness_p50_us} us  p99 {st.lateness_p99_us} us  "
          f"max {st.lateness_max_us} us  late ticks {st.late_ticks}")


if __name__ == "__main__":
    sys.exit(main())
