"""Every loss counted, end to end, under the fault matrix (issue 10, D9/D10).

One closed-loop run per fault setting (the e1 bench scenario: the test-build
Romeo sends a ToF every 240 ms, the host heartbeats every 100 ms), stopped
just after the bridge's 10 s STATUS console line. For each link the
counts must add up exactly:

- network (each UDP direction): sent + duplicated = delivered + lost + in flight;
- receiver: everything delivered is accepted or dropped under one named
  reason (host: RobotLink.counters(); bridge: its STATUS line);
- sequence: the sender's datagrams up to the receiver's last = accepted +
  lost, where `lost` is exactly the number of those that never arrived
  intact (ground truth: the emulator's trace of what arrived at the bridge,
  the host's tap of what arrived at the host), and the receiver's duplicate /
  reordered counts are those of the arrival order replayed through the
  protocol's sequence rules;
- UART Romeo -> HUZZAH32: the Romeo's frames up to the last one the bridge
  forwarded = the bridge's good frames + its sequence-gap count (uart_lost,
  which the host gets in BRIDGE_STATUS).

The Romeo is told a far ToF (5883 us), so the host sends no spikes: the
downlink carries heartbeats only, 100 ms apart, none in flight at the 10 s
STATUS instant (the sampling instant is unambiguous).
"""
from __future__ import annotations

import pytest

from rtod_emu.robot import HOST_ADDR, ROBOT_ADDR
from rtod_tools.cosim import LockstepRig
from rtod_emu.scenario import Scenario
from rtod_link import protocol as P
from rtod_link.trace import Kind

STATUS_S = 10.0
MATRIX = {
    "nominal": {"udp": {"loss": 0.0}},
    "udp_loss_1": {"udp": {"loss": 0.01}},
    "udp_loss_10": {"udp": {"loss": 0.10}},
    "udp_loss_30": {"udp": {"loss": 0.30}},
    "jitter": {"udp": {"latency_ms": 4.0, "jitter_ms": 3.0}},
    "dup_reorder": {"udp": {"duplicate": 0.2, "reorder": 0.2}},
    "corrupt": {"udp": {"corrupt": 0.1}},
    "uart_flips": {"uart": {"flip": 0.01}},
    "uart_drops": {"uart": {"drop": 0.01}},
}


def _run(links: dict):
    scn = Scenario.load("e1_threshold").with_overrides(
        duration_s=STATUS_S + 0.05, links=links, synth={"mode": "fixed", "a": 5883, "at_s": 0.0})
    console = bytearray()
    rig = LockstepRig(scn, trace=True, console_sink=console.extend)
    host_rx = []   # (datagram, verdict) of everything that reached the host
    rig.host.link.tap = lambda d, data, peer, verdict: host_rx.append((bytes(data), verdict)) if d == "rx" else None
    rig.run()
    status = [dict(kv.split("=", 1) for kv in line.split()[1:])
              for line in console.decode(errors="replace").split("\r\n") if line.startswith("STATUS ")]
    st = {k: int(v) if v.isdigit() else v for k, v in status[-1].items()}
    assert st["t"] == int(STATUS_S * 1000)
    return rig, st, host_rx, rig.trace.records


def _replay(seqs):
    t = P.SeqTracker()
    for s in seqs:
        t.check(s)
    return t


@pytest.mark.parametrize("name", list(MATRIX))
def test_every_loss_is_counted_exactly(name):
    rig, st, host_rx, recs = _run(MATRIX[name])
    t_status = STATUS_S * 1e9
    net = rig.net
    link = rig.host.link
    c = link.counters()

    # ---- network, both directions
    for src, dst in ((HOST_ADDR, ROBOT_ADDR), (ROBOT_ADDR, HOST_ADDR)):
        n = net.counters(src, dst)
        flying = sum(1 for _, _, d in net._queue if (tuple(d.src), tuple(d.dst)) == (src, dst))
        assert n.sent + n.duplicated == n.delivered + n.lost + flying, (src, dst)

    # ---- downlink host -> bridge (heartbeats, the session handshake)
    arrivals = [(t, d) for t, k, d in recs if k == Kind.UDP_DOWN and t < t_status]
    assert not [t for t, _ in arrivals if t_status - 5e6 < t]   # quiet around the STATUS instant
    corrupted = [d for _, d in arrivals if d[0] == 0xFF]
    intact = [d for _, d in arrivals if d[0] != 0xFF]
    assert st["udp_rx"] == len(arrivals) and st["udp_foreign"] == 0
    assert st["udp_malformed"] == len(corrupted)
    # the session opens at the first SESSION_OPEN carrying a challenge
    k_open = next(i for i, d in enumerate(intact) if d[0] == P.MsgType.SESSION_OPEN and any(d[3:8]))
    seqs = [d[1] | d[2] << 8 for d in intact[k_open:]]
    pre = intact[:k_open]
    assert all(d[0] == P.MsgType.SESSION_OPEN for d in pre)     # before it: only asking for a challenge
    want = _replay(seqs)
    assert st["sessions"] == 1 and st["udp_old_session"] == 0 and st["session_rejected"] == 0
    assert (st["udp_duplicate"], st["udp_stale"], st["udp_reordered"], st["udp_lost"]) == (
        want.duplicates, want.stale, want.reordered, want.lost)
    # lost = the host's datagrams between the first and the last accepted that never arrived intact
    never = set(range(want.first, want.last + 1)) - set(seqs)
    assert want.lost == len(never)
    # every datagram it received under exactly one outcome (its own counters)
    assert st["udp_rx"] == sum(st[k] for k in (
        "udp_foreign", "udp_malformed", "udp_unauth", "udp_bad_tag", "udp_tagged", "udp_old_session",
        "session_rejected", "udp_unopened", "udp_duplicate", "udp_stale", "udp_accepted"))
    # accepted: the opening SESSION_OPEN, the heartbeats, SESSION_OPEN retries, the start commands
    assert st["udp_accepted"] == want.accepted == len(set(seqs))
    assert st["udp_unopened"] == len(pre)

    # ---- uplink bridge -> host
    sent_up = [(t, d) for t, k, d in recs if k == Kind.UDP_UP]
    in_session = [d for _, d in sent_up if not (d[0] == P.MsgType.SESSION_STATE and d[3] == P.SessionState.CHALLENGE)]
    up_seqs = [d[1] | d[2] << 8 for d in in_session]
    assert up_seqs == list(range(len(up_seqs)))                 # the bridge's own counter, none skipped
    n_up = net.counters(ROBOT_ADDR, HOST_ADDR)
    assert c["rx_datagrams"] == n_up.delivered == len(host_rx)
    assert c["rx_datagrams"] == (c["foreign"] + sum(c["malformed"].values()) + sum(c["auth"].values())
                                 + c["old_session"] + c["challenges"] + c["stale_challenge"] + c["accepted"]
                                 + c["duplicate"] + c["stale"] + c["far"])
    got = []
    for data, verdict in host_rx:
        try:
            dg = P.decode_datagram(data)
        except P.ProtocolError as e:
            assert verdict == e.reason            # a corrupted datagram: counted under its reason
            continue
        if dg.type == P.MsgType.SESSION_STATE and dg.payload[0] == P.SessionState.CHALLENGE:
            continue
        got.append(dg.seq)
    host_want = _replay(got)
    # a datagram that arrived with a bad CRC counts once, as `crc`: the gap it
    # leaves is not `lost` too (issue 22); its SEQ read from the raw header
    gaps = set(range(host_want.first, host_want.last + 1)) - set(got)
    corrupt = {int.from_bytes(data[13:17], "little") for data, verdict in host_rx if verdict == "crc"}
    assert c["corrupt_in_gaps"] == len(gaps & corrupt)
    assert (c["duplicate"], c["stale"], c["reordered"], c["lost"]) == (
        host_want.duplicates, host_want.stale, host_want.reordered, host_want.lost - len(gaps & corrupt))
    assert c["lost"] == len(gaps - corrupt)
    if MATRIX[name].get("udp", {}).get("corrupt"):
        assert sum(c["malformed"].values()) > 0 and st["udp_malformed"] > 0   # the point really corrupted
    if MATRIX[name].get("udp", {}).get("duplicate"):
        assert c["duplicate"] > 0 and st["udp_duplicate"] > 0                  # ... really duplicated
    if MATRIX[name].get("udp", {}).get("loss", 0) >= 0.1:
        assert c["lost"] > 0 and st["udp_lost"] > 0                            # ... really lost

    # ---- UART Romeo -> HUZZAH32
    frames = [(t, d) for t, k, d in recs if k == Kind.UART_UP and t < t_status]
    romeo_types = {P.MsgType.TOF, P.MsgType.ROMEO_STATUS, P.MsgType.TLM_HELLO, P.MsgType.TLM_IDENT,
                   P.MsgType.TLM_SPIKE, P.MsgType.TLM_MOTOR, P.MsgType.TLM_SENT}
    fwd = [t for t, d in sent_up if d[0] in romeo_types and t < t_status]
    last_fwd = max(fwd)
    upto = [f for f in frames if f[0] < last_fwd]                # the frame forwarded last is the latest before it
    assert st["uart_frames"] == len(fwd) + st["no_session"]     # every good frame forwarded (or no session yet)
    assert st["uart_frames"] + st["uart_seq_lost"] == len(upto)
    if MATRIX[name].get("uart"):
        assert st["uart_seq_lost"] > 0                            # the matrix point really lost frames
