#!/usr/bin/env python3
"""Host under a flood spoofed from the robot's own address: tick lateness
and the heartbeat grid, side by side in one run. Prints figures; asserts
nothing.

    python tools/bench/bench_flood.py [--quick] [--seconds S] [--json FILE]

Four runs of the real-time host stack (RealtimeRunner, UDP on loopback, a
link key configured, the fixed-point reference backend when available)
against a robot peer in a separate process that opens the session, sends a
ToF every 240 ms and records when each heartbeat arrives; in three of the
runs the same socket (the robot's address AND port: the host's address
check passes) also sends, as fast as it can, one kind of junk:

- none: the robot's traffic only;
- unknown session: well-formed datagrams of another session (valid CRC);
- bad CRC: datagrams of the open session whose CRC fails;
- forged tags: datagrams of the open session, FLAG_AUTH, a valid CRC and
  a tag that does not verify (the HMAC has to be computed to know).

Per run: the datagrams the flood sent, what the host received and dropped by
reason, the ToFs it accepted, tick lateness p50 / p99 / max over the flood,
and the heartbeats as the peer received them: the largest deviation of an
interval from the 100 ms grid (the Romeo stops after 1 s without one).
"""
from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parent))
from benchinfo import loopback_peer, machine, machine_line  # noqa: E402  (tools/bench/benchinfo.py)

import argparse  # noqa: E402
import json  # noqa: E402
import random  # noqa: E402
import socket  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

ROOT = _Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "host"))

from rtod_link import protocol  # noqa: E402
from rtod_host.link import RobotLink, UdpTransport  # noqa: E402
from rtod_host.peer import BridgePeer  # noqa: E402
from rtod_link.protocol import MsgType  # noqa: E402
from rtod_host.runtime import HostStack, RealtimeRunner  # noqa: E402

KEY = b"bench-flood-key-0123456789"
KINDS = ("none", "unknown session", "bad CRC", "forged tags")


def _junk(kind: str, session: int, n: int = 256) -> list[bytes]:
    """n distinct datagrams of one kind of junk for the open `session`."""
    rng = random.Random(7)
    out = []
    for i in range(n):
        seq = rng.getrandbits(32)
        payload = protocol.pack_payload(MsgType.TOF, rng.randrange(6000), i)
        if kind == "unknown session":
            out.append(protocol.encode_datagram(MsgType.TOF, seq, payload, session ^ (1 + rng.getrandbits(63))))
        elif kind == "bad CRC":
            d = bytearray(protocol.encode_datagram(MsgType.TOF, seq, payload, session, KEY))
            d[-1] ^= 1 + rng.randrange(255)
            out.append(bytes(d))
        else:   # forged tags: everything right but the tag
            d = bytearray(protocol.encode_datagram(MsgType.TOF, seq, payload, session, KEY))
            body = len(d) - 2 - protocol.TAG_LEN
            d[body] ^= 1 + rng.randrange(255)
            d[-2:] = protocol.crc16(bytes(d[:-2])).to_bytes(2, "little")
            out.append(bytes(d))
    return out


def peer(bind_ip, host_addr, kind, seconds, ready, results):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((bind_ip, 0))
    ready.put(s.getsockname())
    p = BridgePeer(key=KEY)
    end = time.monotonic() + 10
    while p.session is None and time.monotonic() < end:
        s.settimeout(0.05)
        try:
            data, _ = s.recvfrom(64)
        except (socket.timeout, BlockingIOError):
            continue
        _m, replies = p.receive(data)
        for r in replies:
            s.sendto(r, host_addr)
    s.setblocking(False)
    junk = _junk(kind, p.session) if kind != "none" else []
    flood, hb, tofs, i = 0, [], 0, 0
    nxt = time.monotonic()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for _ in range(32 if junk else 0):
            try:
                s.sendto(junk[i & 255], host_addr)
                flood += 1
                i += 1
            except (BlockingIOError, OSError):
                break
        now = time.monotonic()
        if now >= nxt:
            tofs += 1
            s.sendto(p.encode(MsgType.TOF, protocol.pack_payload(MsgType.TOF, 2294, tofs & 0xFFFF)), host_addr)
            nxt += 0.24
        while True:
            try:
                data, _ = s.recvfrom(64)
            except (BlockingIOError, OSError):
                break
            m, replies = p.receive(data)
            for r in replies:
                s.sendto(r, host_addr)
            if m is not None and m.type == MsgType.CMD_HEARTBEAT:
                hb.append(time.monotonic())
        if not junk:
            time.sleep(0.0005)
    results.put({"flood_sent": flood, "heartbeats": hb, "tof_sent": tofs})


def run(kind: str, seconds: float, backend_kind: str) -> dict:
    tr = UdpTransport(("127.0.0.1", 0))
    proc, addr, results = loopback_peer(peer, tr.local_addr, kind, seconds)
    backend = make_backend(backend_kind)
    stack = HostStack(RobotLink(tr, addr, key=KEY), backend, rx_budget_us=300)   # rtod host's defaults
    runner = RealtimeRunner(stack)
    st = runner.run(duration_s=seconds + 1.0)
    try:
        res = results.get(timeout=30)
    finally:
        proc.join(10)
        stack.close()
    lat = list(runner.lateness_ns)[1000:]   # from the flood's start (the session opens in the first second)
    from rtod_host.runtime import lateness_stats
    ls = lateness_stats(lat)
    hb = res["heartbeats"]
    dev = max((abs((b - a) - 0.1) for a, b in zip(hb, hb[1:])), default=None)
    c = stack.link.counters()
    return {"kind": kind, "flood_sent": res["flood_sent"], "rx": c["rx_datagrams"], "old_session": c["old_session"],
            "crc": c["malformed"]["crc"], "bad_tag": c["auth"]["bad_tag"], "tof_sent": res["tof_sent"],
            "tof_accepted": len(stack.tof_t), "heartbeats_received": len(hb),
            "heartbeat_max_deviation_ms": None if dev is None else round(dev * 1000, 1),
            "poll_cut": c["poll_cut"], "ticks": st.ticks, **ls}


def make_backend(kind: str):
    if kind == "reference":
        from rtod_host import snn
        return snn.make_backend("reference", snn.load_network())
    from bench_host import BenchFakeBackend
    return BenchFakeBackend()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 s per run instead of 5")
    ap.add_argument("--seconds", type=float, help="flood duration per run [5; quick 3]")
    ap.add_argument("--backend", default="reference", choices=("reference", "fake"))
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    a = ap.parse_args(argv)
    seconds = a.seconds or (3.0 if a.quick else 5.0)
    print(f"machine: {machine_line()}")
    print(f"flood spoofed from the robot's address and port, {seconds:g} s per run, host rx budget 300 us/tick, "
          f"key configured, backend {a.backend}")
    print(f"{'flood':<16} {'sent':>9} {'host rx':>9} {'ToF in':>7} {'late p50':>9} {'p99':>8} {'max':>8} "
          f"{'late ticks':>10} {'heartbeat dev':>14}")
    rows = []
    for kind in KINDS:
        r = run(kind, seconds, a.backend)
        rows.append(r)
        print(f"{kind:<16} {r['flood_sent']:>9} {r['rx']:>9} {r['tof_accepted']:>3}/{r['tof_sent']:<3} "
              f"{r['lateness_p50_us'] / 1000:>7.2f}ms {r['lateness_p99_us'] / 1000:>6.2f}ms "
              f"{r['lateness_max_us'] / 1000:>6.2f}ms {r['late_ticks']:>10} "
              f"{r['heartbeat_max_deviation_ms']:>12}ms", flush=True)
    if a.json:
        _Path(a.json).write_text(json.dumps({"machine": machine(), "seconds": seconds, "runs": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
