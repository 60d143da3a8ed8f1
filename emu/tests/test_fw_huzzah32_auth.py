"""The HUZZAH32 bridge with a link key (image huzzah32_auth, built as a
secrets.h with RTOD_LINK_KEY would build it): forged, replayed (of any age)
and old-session datagrams never make a pulse or reach the Romeo, and each
one is counted under its reason (docs/protocol.md, "Authentication").
"""
from __future__ import annotations

import random

MS = 1_000_000


def _setup(fw):
    b = fw.huzzah(image="huzzah32_auth", session=False)
    boot = fw.Console(b).poll()
    assert boot[0][0] == "BOOT" and boot[0][1]["auth"] == "1"
    key = b.link_key
    assert key and len(key) >= 16
    fw.open_session(b, b.now_ns, key=key)
    con = fw.Console(b)
    b.take_pin_events()
    return b, key, con


def _spike(fw, seq, key, session=None):
    P = fw.P
    return fw.host_dgram(P.MsgType.SPIKE, seq, seq, 0, key=key,
                         **({} if session is None else {"session": session}))


def test_forged_replayed_and_old_session_datagrams_are_all_rejected_and_counted(fw):
    P = fw.P
    b, key, con = _setup(fw)
    t = 20 * MS
    legit = []
    for k in range(100):                                   # 100 real spikes of the open session
        legit.append(_spike(fw, k, key))
        fw.from_host(b, t, legit[-1])
        t += 2 * MS
    rng = random.Random(7)
    forged = []
    for k in range(100, 150):
        d = bytearray(_spike(fw, k, key))
        d[P.DGRAM_HEADER + 5 + rng.randrange(P.TAG_LEN)] ^= 1 << rng.randrange(8)   # a tag bit; the CRC made to match
        body = bytes(d[:-2])
        forged.append(body + P.crc16(body).to_bytes(2, "little"))
    forged += [_spike(fw, k, b"not-the-right-key-at-all") for k in range(150, 200)]   # another key
    forged += [_spike(fw, k, None) for k in range(200, 250)]                          # no tag at all
    for d in forged:
        fw.from_host(b, t, d)
        t += 2 * MS
    # replays of every legit datagram: right away (duplicate) and much later (stale), any age
    for d in legit + legit[::-1]:
        fw.from_host(b, t, d)
        t += 2 * MS
    # a new session (the host restarted), then the old session's datagrams and its SESSION_OPEN again
    new = fw.SESSION + 1
    fw.open_session(b, t, session=new, key=key)
    t += 5 * MS
    for d in legit[:20]:
        fw.from_host(b, t, d)
        t += 2 * MS
    old_open = P.encode_datagram(P.MsgType.SESSION_OPEN, 1, P.pack_payload(P.MsgType.SESSION_OPEN, 12345),
                                 fw.SESSION, key)
    fw.from_host(b, t, old_open)
    t += 2 * MS
    fw.from_host(b, t, fw.host_dgram(P.MsgType.SPIKE, 0, 1, 0, key=key, session=new))   # the new session works
    t += 2 * MS
    b.run_until(t + 20 * MS)
    pulses = fw.pulses(b.take_pin_events(), fw.Huzzah.SPIKE)
    assert len(pulses) == 100 + 1                          # only the legit spikes made pulses
    b.run_until(5_000 * MS + 100 * MS)
    st = con.status()[-1]
    n = {k: int(v) for k, v in st.items() if v.isdigit()}
    assert n["udp_bad_tag"] == 100                         # flipped tag bits + the wrong key
    assert n["udp_unauth"] == 50                           # untagged
    assert n["udp_duplicate"] + n["udp_stale"] == 200      # every replay, whatever its age
    assert n["udp_stale"] > 0 and n["udp_duplicate"] > 0
    assert n["udp_old_session"] == 20 and n["session_rejected"] == 1
    assert n["spikes_in"] == 101 and n["sessions"] == 2
    assert n["cmd_forwarded"] == 0                         # nothing forged reached the Romeo


def test_everything_the_bridge_sends_is_tagged(fw):
    P = fw.P
    b, key, con = _setup(fw)
    fw.inject_bytes(b, 2, 20 * MS, P.encode_frame(P.MsgType.TOF, 1, P.pack_payload(P.MsgType.TOF, 1000, 0)))
    b.run_until(40 * MS)
    out = b.udp_take_tx()
    assert out
    for d in out:
        m = P.decode_datagram(d.payload, key)              # raises unless the tag verifies
        assert m.tagged and m.session == fw.SESSION
