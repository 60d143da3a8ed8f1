"""RobotLink: source filter, codec errors, sessions, sequence drops,
counters, sending, heartbeats."""
import json
import random
from pathlib import Path

from rtod_link import protocol
from rtod_host.link import MALFORMED_REASONS, MemoryTransport, Received, RobotLink, UdpTransport
from rtod_host.peer import BridgePeer
from rtod_link.protocol import MsgType, encode_datagram, pack_payload

ROBOT = ("192.168.4.1", 8888)
VECTORS = json.loads((Path(__file__).resolve().parents[2] / "firmware/rtod_link/test_vectors.json").read_text())


def make(key=None, **kw):
    """A link with its session open against a BridgePeer (the handshake of
    docs/protocol.md "Sessions"): (transport, link, peer)."""
    tr = MemoryTransport()
    link = RobotLink(tr, ROBOT, key=key, session_nonce=iter(range(1, 1000)).__next__, **kw)
    peer = BridgePeer(key=key)
    link.service(0)
    peer.serve(tr, link)
    assert link.session_open and peer.session == link.session
    return tr, link, peer


def tof(peer, us, seq=None):
    """A TOF datagram of the peer's session (its next SEQ, or `seq`)."""
    if seq is None:
        return peer.encode(MsgType.TOF, pack_payload(MsgType.TOF, us, 0))
    return encode_datagram(MsgType.TOF, seq, pack_payload(MsgType.TOF, us, 0), peer.session, peer.key)


# after make(): the challenge and the ACCEPTED were received, the ACCEPTED accepted
OPEN_RX, OPEN_ACCEPTED = 2, 1


def zero_malformed(**nonzero):
    d = {r: 0 for r in MALFORMED_REASONS}
    d.update(nonzero)
    return d


def test_accepts_tof_from_robot():
    tr, link, peer = make()
    tr.deliver(tof(peer, 2294), ROBOT)
    tr.deliver(tof(peer, 60), ROBOT)
    got = link.poll()
    assert got == [Received(MsgType.TOF, 1, (2294, 0), ROBOT), Received(MsgType.TOF, 2, (60, 0), ROBOT)]
    assert got[0].tof_us == 2294
    c = link.counters()
    assert (c["rx_datagrams"], c["accepted"], c["dropped"], c["lost"]) == (OPEN_RX + 2, OPEN_ACCEPTED + 2, 0, 0)
    assert c["by_type"] == {"TOF": 2, "SESSION_STATE": 1}


def test_session_handshake():
    tr = MemoryTransport()
    link = RobotLink(tr, ROBOT, session_nonce=lambda: 0x1122334455667788)
    assert not link.session_open
    link.send_spike(5)                     # no session yet: not sent, counted
    link.send_telemetry(1)                 # queued until the session opens
    assert tr.sent == []
    link.service(0)
    (open0, _), = tr.take_sent()
    d = protocol.decode_datagram(open0)
    assert (d.type, d.session, d.seq, d.fields()) == (MsgType.SESSION_OPEN, 0x1122334455667788, 0, (0,))
    peer = BridgePeer()
    _, (challenge,) = peer.receive(open0)
    tr.deliver(challenge, ROBOT)
    assert link.poll() == []
    (open1, _), = tr.take_sent()
    d1 = protocol.decode_datagram(open1)
    assert d1.type == MsgType.SESSION_OPEN and d1.fields()[0] != 0 and d1.seq == 1
    _, (accepted,) = peer.receive(open1)
    tr.deliver(accepted, ROBOT)
    link.poll()
    assert link.session_open
    (cmd, _), = tr.take_sent()              # the queued command goes out now
    assert protocol.decode_datagram(cmd).type == MsgType.CMD_TELEMETRY
    c = link.counters()
    assert c["spikes_no_session"] == 1 and c["tx_commands"] == 1 and c["sessions_opened"] == 1
    # a replay of the challenge (it echoes a datagram of ours older than the last one acted on)
    tr.deliver(challenge, ROBOT)
    link.poll()
    assert link.counters()["stale_challenge"] == 1 and link.session_open


def test_heartbeats_on_a_grid():
    tr, link, peer = make()
    tr.take_sent()
    for t in range(1, 350):
        link.service(t)
    sent = [protocol.decode_datagram(d) for d, _ in tr.take_sent()]
    assert [m.type for m in sent] == [MsgType.CMD_HEARTBEAT] * 3
    assert link.counters()["tx_heartbeats"] == 3 and link.next_due_ms() == 400


def test_other_session_dropped():
    tr, link, peer = make()
    old = BridgePeer()
    old.session = link.session ^ 1
    tr.deliver(old.encode(MsgType.TOF, pack_payload(MsgType.TOF, 100, 0)), ROBOT)
    tr.deliver(tof(peer, 200), ROBOT)
    assert [m.tof_us for m in link.poll()] == [200]
    assert link.counters()["old_session"] == 1


def test_foreign_sources_dropped():
    tr, link, peer = make()
    tr.deliver(tof(peer, 100), ("192.168.4.3", 8888))  # other ip
    tr.deliver(tof(peer, 100), ("192.168.4.1", 9999))  # right ip, other port
    tr.deliver(tof(peer, 100), ROBOT)
    assert [m.seq for m in link.poll()] == [3]
    c = link.counters()
    assert c["foreign"] == 2 and c["accepted"] == OPEN_ACCEPTED + 1 and c["dropped"] == 2


def test_accept_any_port():
    tr, link, peer = make(accept_any_port=True)
    tr.deliver(tof(peer, 100), ("192.168.4.1", 9999))
    tr.deliver(tof(peer, 100), ("192.168.4.1", 8888))
    tr.deliver(tof(peer, 100), ("10.0.0.1", 8888))
    assert len(link.poll()) == 2
    assert link.counters()["foreign"] == 1


def test_malformed_by_reason_from_vectors():
    tr, link, peer = make()
    for v in VECTORS["bad_datagrams"]:
        tr.deliver(bytes.fromhex(v["datagram"]), ROBOT)
    assert link.poll() == []
    want = {}
    for v in VECTORS["bad_datagrams"]:
        want[v["reason"]] = want.get(v["reason"], 0) + 1
    c = link.counters()
    # the header checks first; a datagram that passes them is of another
    # session (the vectors' 0xABCDEF): dropped before its CRC is computed
    crc = want.pop("crc")
    assert c["malformed"] == zero_malformed(**want) and c["old_session"] == crc
    assert c["dropped"] == len(VECTORS["bad_datagrams"]) and c["accepted"] == OPEN_ACCEPTED


def test_unknown_type_and_bad_length():
    tr, link, peer = make()
    tr.deliver(peer.encode(0x7F, b""), ROBOT)  # valid datagram, unknown type
    tr.deliver(peer.encode(MsgType.TOF, b"\x01\x02\x03"), ROBOT)  # TOF with 3 bytes
    tr.deliver(tof(peer, 500), ROBOT)
    assert [m.tof_us for m in link.poll()] == [500]
    c = link.counters()
    assert c["malformed"] == zero_malformed(unknown_type=1, bad_length=1)
    assert c["lost"] == 0  # their sequence numbers were consumed


def test_duplicate_reordered_stale_lost():
    tr, link, peer = make()   # the peer's ACCEPTED was seq 0
    for s in (60, 60, 61, 65, 63, 65 - 63, 65 - 64, 62, 66, 63, 66 + 65):
        tr.deliver(tof(peer, s, seq=s), ROBOT)
    got = [m.seq for m in link.poll()]
    # 60 new (59 lost); 60 dup; 61 new; 65 new (3 lost); 63 reordered (one fewer lost);
    # 2 reordered (63 behind, in the window); 1 stale (64 behind); 62 reordered;
    # 106 new; 63 again: duplicate; 131: 65 ahead, beyond SEQ_JUMP_MAX: far
    assert got == [60, 61, 65, 63, 2, 62, 66]
    c = link.counters()
    assert (c["duplicate"], c["stale"], c["reordered"], c["far"], c["lost"]) == (2, 1, 3, 1, 59 + 3 - 3)
    assert c["accepted"] == OPEN_ACCEPTED + 7 and c["dropped"] == 4


def test_replayed_datagrams_of_any_age_dropped():
    tr, link, peer = make()
    dgs = [tof(peer, 1000 + s) for s in range(200)]
    for d in dgs:
        tr.deliver(d, ROBOT)
    assert len(link.poll()) == 200
    for d in dgs:  # an attacker / a looping network replays them all
        tr.deliver(d, ROBOT)
    assert link.poll() == []
    c = link.counters()
    assert c["duplicate"] + c["stale"] == 200 and c["accepted"] == OPEN_ACCEPTED + 200 and c["lost"] == 0


def test_garbage_burst_then_valid_traffic():
    rng = random.Random(1)
    tr, link, peer = make()
    n_foreign = 0
    for i in range(10000):
        kind = i % 4
        if kind == 0:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 40)))
        elif kind == 1:  # right header, bad crc
            data = bytearray(tof(peer, 100, seq=i))
            data[-1] ^= 0xFF
            data = bytes(data)
        elif kind == 2:  # wrong version
            data = b"RT\x07" + bytes(rng.randrange(256) for _ in range(20))
        else:  # valid datagram from a foreign host
            data = tof(peer, 100, seq=i)
            n_foreign += 1
        tr.deliver(data, ROBOT if kind != 3 else ("192.168.4.66", 8888))
    for s in range(5):
        tr.deliver(tof(peer, 3000 + s), ROBOT)
    got = link.poll()
    assert [m.tof_us for m in got] == [3000, 3001, 3002, 3003, 3004]
    c = link.counters()
    assert c["rx_datagrams"] == OPEN_RX + 10005 and c["accepted"] == OPEN_ACCEPTED + 5
    assert c["foreign"] == n_foreign == 2500
    assert c["malformed"]["crc"] >= 2500 and c["malformed"]["version"] >= 2500
    assert sum(c["malformed"].values()) == 7500
    assert c["dropped"] == 10000 and c["lost"] == 0


def test_poll_limit_keeps_the_rest():
    tr, link, peer = make()
    for s in range(5):
        tr.deliver(tof(peer, s), ROBOT)
    assert len(link.poll(max_datagrams=2)) == 2
    assert len(link.poll()) == 3


def test_poll_time_budget_keeps_the_rest():
    tr, link, peer = make()
    for s in range(100):
        tr.deliver(tof(peer, s), ROBOT)
    clock = iter(range(0, 10**9, 10)).__next__   # 10 ns per reading
    got = link.poll(budget_ns=15, clock=clock)
    assert len(got) == 8 and link.poll_cut == 1   # clock read at the start and every 4 datagrams
    assert len(link.poll()) == 92


def test_junk_inputs_never_raise():
    tr, link, peer = make()
    for data, src in [(None, ROBOT), ("text", ROBOT), (b"RT", None), (b"", ("x",)), (12, ROBOT)]:
        assert link.handle(data, src) is None
    assert link.counters()["rx_datagrams"] == OPEN_RX + 5


def test_bridge_status_and_hello_kept():
    tr, link, peer = make()
    tr.deliver(peer.encode(MsgType.TLM_HELLO, pack_payload(MsgType.TLM_HELLO, 1, 2)), ROBOT)
    st = tuple(range(1, 9))
    tr.deliver(peer.encode(MsgType.BRIDGE_STATUS, pack_payload(MsgType.BRIDGE_STATUS, *st)), ROBOT)
    got = link.poll()
    assert [m.type for m in got] == [MsgType.TLM_HELLO, MsgType.BRIDGE_STATUS]
    assert link.last_hello == (1, 2) and link.last_bridge_status == st


def test_send_spike_and_commands():
    tr, link, peer = make()
    seq0 = link.tx_seq
    link.send_spike(123456, 0)
    link.send_synth_fixed(1495)
    link.send_synth_triangle(60, 3000, 30)
    link.send_telemetry(0x07)
    sent = tr.take_sent()
    assert all(addr == ROBOT for _, addr in sent)
    msgs = [protocol.decode_datagram(d) for d, _ in sent]
    assert [m.seq for m in msgs] == [seq0, seq0 + 1, seq0 + 2, seq0 + 3]
    assert {m.session for m in msgs} == {link.session}
    assert [(m.type, m.fields()) for m in msgs] == [
        (MsgType.SPIKE, (123456, 0)),
        (MsgType.CMD_SYNTH, (1, 1495, 0, 0)),
        (MsgType.CMD_SYNTH, (2, 60, 3000, 30)),
        (MsgType.CMD_TELEMETRY, (7,)),
    ]
    assert [peer.receive(d)[0] is not None for d, _ in sent] == [True] * 4
    c = link.counters()
    assert c["tx_spikes"] == 1 and c["tx_commands"] == 3


def test_vector_datagram_is_what_the_link_sends():
    v = next(v for v in VECTORS["datagrams"] if v["type"] == MsgType.SPIKE and not v["key"])
    tr = MemoryTransport()
    link = RobotLink(tr, ROBOT, session_nonce=lambda: int(v["session"], 16))
    link._opened()
    link.tx_seq = v["seq"]
    link.send_spike(*protocol.unpack_payload(MsgType.SPIKE, bytes.fromhex(v["payload"])))
    assert tr.take_sent()[0][0].hex() == v["datagram"]


def test_a_session_is_renewed_before_its_seq_wraps():
    from rtod_host import link as link_mod
    tr, link, peer = make()
    s0 = link.session
    link.tx_seq = link_mod.SESSION_SEQ_LIMIT - 1
    link.send_spike(1)
    assert link.session != s0 and not link.session_open and link.tx_seq == 1   # SESSION_OPEN went out
    d = protocol.decode_datagram(tr.take_sent()[-1][0])
    assert d.type == MsgType.SESSION_OPEN and d.session == link.session


def test_udp_transport_loopback():
    a = UdpTransport(("127.0.0.1", 0))
    b = UdpTransport(("127.0.0.1", 0))
    try:
        assert a.recv_nowait() is None
        a.send(b"hello", b.local_addr)
        assert b.wait(2.0)
        data, src = b.recv_nowait()
        assert data == b"hello" and src == a.local_addr
        a.send(b"x", ("127.0.0.1", 1))  # nobody there: must not raise
        a.send(b"x" * 70000, b.local_addr)  # too big: counted, not raised
        assert a.send_errors >= 1
    finally:
        a.close()
        b.close()


def test_host_to_robot_types_coming_from_the_robot_are_dropped():
    """SPIKE and CMD_* only ever go host -> robot: one arriving from the
    robot (a loop, a replay, a confused peer) is dropped and counted."""
    tr, link, peer = make()
    tr.deliver(peer.encode(MsgType.SPIKE, pack_payload(MsgType.SPIKE, 5, 0)), ROBOT)
    tr.deliver(peer.encode(MsgType.CMD_TELEMETRY, b"\x01"), ROBOT)
    tr.deliver(tof(peer, 1000), ROBOT)
    got = link.poll()
    assert [m.type for m in got] == [MsgType.TOF]
    c = link.counters()
    assert c["malformed"] == zero_malformed(wrong_direction=2)
    assert c["accepted"] == OPEN_ACCEPTED + 1 and c["dropped"] == 2


KEY = b"rtod-rig-test-key-not-secret"


def test_with_a_key_forged_replayed_and_old_session_datagrams_are_all_rejected_and_counted():
    tr, link, peer = make(key=KEY)
    legit = [tof(peer, 1000 + k) for k in range(50)]
    for d in legit:
        tr.deliver(d, ROBOT)
    assert len(link.poll()) == 50
    forged = []
    rng = random.Random(3)
    for k in range(50):
        d = bytearray(tof(peer, 9, seq=1000 + k))
        d[protocol.DGRAM_HEADER + 2 + rng.randrange(protocol.TAG_LEN)] ^= 1 << rng.randrange(8)
        body = bytes(d[:-2])
        forged.append(body + protocol.crc16(body).to_bytes(2, "little"))      # a bad tag, a good CRC
    forged += [encode_datagram(MsgType.TOF, 2000 + k, pack_payload(MsgType.TOF, 9, 0), peer.session, b"x" * 20)
               for k in range(50)]                                             # another key
    forged += [encode_datagram(MsgType.TOF, 3000 + k, pack_payload(MsgType.TOF, 9, 0), peer.session)
               for k in range(50)]                                             # untagged
    old = BridgePeer(key=KEY)
    old.session = link.session ^ 0xFF                                          # an old session, a valid tag
    forged += [old.encode(MsgType.TOF, pack_payload(MsgType.TOF, 9, 0)) for _ in range(50)]
    for d in forged + legit + legit[::-1]:                                     # replays: recent and old
        tr.deliver(d, ROBOT)
    assert link.poll() == []
    c = link.counters()
    assert c["auth"] == {"unauthenticated": 50, "bad_tag": 100, "tagged": 0}
    assert c["old_session"] == 50 and c["duplicate"] + c["stale"] == 100
    assert c["accepted"] == OPEN_ACCEPTED + 50 and c["dropped"] == 300
    # and everything the host sends is tagged with the key
    link.send_spike(5)
    (d, _), = tr.take_sent()
    assert protocol.decode_datagram(d, KEY).tagged


def test_without_a_key_a_tagged_datagram_is_refused_and_counted():
    tr, link, peer = make()
    tr.deliver(encode_datagram(MsgType.TOF, 5, pack_payload(MsgType.TOF, 9, 0), peer.session, KEY), ROBOT)
    assert link.poll() == [] and link.counters()["auth"]["tagged"] == 1


def test_a_rebooted_bridge_gets_a_new_session_from_the_next_heartbeat():
    """The bridge lost our session (it rebooted): our next datagram is of a
    session it does not know, it answers with a challenge, and the link
    opens a new session at once (its sequence starts again)."""
    tr, link, peer = make()
    s0 = link.session
    rebooted = BridgePeer(seed=99)
    link.service(100)                       # a heartbeat the rebooted bridge cannot place
    rebooted.serve(tr, link)
    assert link.session_open and link.session != s0 and rebooted.session == link.session
    assert rebooted.counters["old_session"] == 1 and link.counters()["sessions_opened"] == 2
    link.send_spike(7)
    rebooted.serve(tr, link)
    assert [d.type for d in rebooted.received] == [MsgType.SPIKE]


def test_spikes_into_a_session_the_robot_left_are_counted_apart():
    """Heard at tick 0, then silent: a spike sent PEER_SILENCE_MS later goes
    out but counts tx_no_peer, not tx_spikes; hearing the robot again
    makes the next one an ordinary tx_spike."""
    from rtod_host.link import PEER_SILENCE_MS

    tr, link, peer = make()
    link.handle(tof(peer, 1000), ROBOT)
    link.service(10)
    link.send_spike(10)
    link.service(PEER_SILENCE_MS)
    link.send_spike(PEER_SILENCE_MS)
    assert (link.counters()["tx_spikes"], link.counters()["tx_no_peer"]) == (1, 1)
    assert link.peer_silent_ms() == PEER_SILENCE_MS
    link.handle(tof(peer, 1000), ROBOT)
    link.service(PEER_SILENCE_MS + 1)
    link.send_spike(PEER_SILENCE_MS + 1)
    assert (link.counters()["tx_spikes"], link.counters()["tx_no_peer"]) == (2, 1)
    assert [protocol.decode_datagram(d).type for d, _ in tr.take_sent()].count(MsgType.SPIKE) == 3


def test_a_corrupted_datagram_is_counted_once_as_crc_not_also_lost():
    """Issue 22: a datagram that arrives with a bad CRC is `crc`; the gap it
    leaves in the sequence is not `lost` too. A clean duplicate of it later
    is a reordered arrival, and lost stays exact."""
    tr, link, peer = make()
    good = [tof(peer, 100 + k) for k in range(6)]
    bad = bytearray(good[2])
    bad[18] ^= 0x40                                   # a payload bit: the CRC fails, the header is intact
    for d in good[:2] + [bytes(bad)] + good[3:5]:
        tr.deliver(d, ROBOT)
    link.poll()
    c = link.counters()
    assert c["malformed"]["crc"] == 1 and c["lost"] == 0 and c["corrupt_in_gaps"] == 1
    tr.deliver(good[2], ROBOT)                        # its clean copy after all (a duplicated datagram)
    tr.deliver(good[5], ROBOT)
    link.poll()
    c = link.counters()
    assert c["reordered"] == 1 and c["lost"] == 0
    # a datagram really lost still counts
    peer.encode(MsgType.TOF, pack_payload(MsgType.TOF, 1, 0))   # never delivered
    tr.deliver(tof(peer, 7), ROBOT)
    link.poll()
    assert link.counters()["lost"] == 1


def test_receive_gives_the_accepted_messages_as_tuples_with_the_counters_of_handle():
    """receive() (HostStack's tick reads it) and handle() per datagram: the
    same accepted messages (Received's fields), drops and counters, for a
    stream with telemetry, a corrupt copy, a duplicate and a foreign datagram."""
    links = [make(), make()]
    stream = []
    _, _, peer = links[0]
    for i in range(6):
        d = peer.encode(MsgType.TLM_SPIKE, pack_payload(MsgType.TLM_SPIKE, i, 2 * i, 3)) if i % 2 else tof(peer, 100 + i)
        stream.append((d, ROBOT))
    bad = bytearray(stream[2][0])
    bad[-1] ^= 0xFF
    stream += [(bytes(bad), ROBOT), stream[1], (stream[3][0], ("10.0.0.9", 8888))]
    (tr_a, a, _), (tr_b, b, _) = links
    for d, src in stream:
        tr_a.deliver(d, src)
    got = a.receive()
    want = [m for m in (b.handle(d, src) for d, src in stream) if m is not None]
    assert [Received(*m) for m in got] == want and len(want) == 6
    assert got[0][:3] == (MsgType.TOF, 1, (100, 0)) and type(got[0][0]) is MsgType
    assert a.counters() == b.counters()
    c = a.counters()
    assert (c["malformed"]["crc"], c["duplicate"], c["foreign"], c["by_type"]["TLM_SPIKE"]) == (1, 1, 1, 3)


def test_sends_ahead_cache_holds_the_datagrams_still_ahead_of_this_session():
    """sends_ahead's datagrams come back from its cache while their bytes
    stay (the same SEQ, type and payload), are encoded afresh when the
    acknowledgement changes, stay bounded, and are the new session's after a
    new session."""
    tr, link, peer = make()
    first = link.sends_ahead(1000, [150, 250], 8)
    assert link.sends_ahead(1000, [150, 250], 8) == first
    link.tof_ack = 5
    acked = link.sends_ahead(1000, [150, 250], 8)
    fresh = [protocol.encode_datagram(protocol.decode_datagram(d).type, link.tx_seq + i,
                                      protocol.decode_datagram(d).payload, link.session) for i, (_, d) in enumerate(acked)]
    assert [d for _, d in acked] == fresh and acked != first
    for T in range(1, 2000):   # many sends, each planned first: the cache keeps what is still ahead
        link.sends_ahead(T + 400, [T + 7], 16)
        link.service(T)
        assert len(link._sends_encoded) <= 64
    old = link.session
    link._start_session(challenge=0, send=False)
    assert link.session != old and link._sends_encoded == {}
    link._open = True
    assert all(protocol.decode_datagram(d).session == link.session for _, d in link.sends_ahead(3000, [], 4))
