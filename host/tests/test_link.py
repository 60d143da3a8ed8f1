"""RobotLink: source filter, codec errors, sequence drops, counters, sending."""
import json
import random
from pathlib import Path

from rtod_host import protocol
from rtod_host.link import MALFORMED_REASONS, MemoryTransport, Received, RobotLink, UdpTransport
from rtod_host.protocol import MsgType, encode_datagram, pack_payload

ROBOT = ("192.168.4.1", 8888)
VECTORS = json.loads((Path(__file__).resolve().parents[2] / "firmware/rtod_link/test_vectors.json").read_text())


def tof(seq, us):
    return encode_datagram(MsgType.TOF, seq, pack_payload(MsgType.TOF, us))


def make(**kw):
    tr = MemoryTransport()
    return tr, RobotLink(tr, ROBOT, **kw)


def zero_malformed(**nonzero):
    d = {r: 0 for r in MALFORMED_REASONS}
    d.update(nonzero)
    return d


def test_accepts_tof_from_robot():
    tr, link = make()
    tr.deliver(tof(0, 2294), ROBOT)
    tr.deliver(tof(1, 60), ROBOT)
    got = link.poll()
    assert got == [Received(MsgType.TOF, 0, (2294,), ROBOT), Received(MsgType.TOF, 1, (60,), ROBOT)]
    assert got[0].tof_us == 2294
    c = link.counters()
    assert (c["rx_datagrams"], c["accepted"], c["dropped"], c["lost"]) == (2, 2, 0, 0)
    assert c["by_type"] == {"TOF": 2}


def test_foreign_sources_dropped():
    tr, link = make()
    tr.deliver(tof(0, 100), ("192.168.4.3", 8888))  # other ip
    tr.deliver(tof(1, 100), ("192.168.4.1", 9999))  # right ip, other port
    tr.deliver(tof(2, 100), ROBOT)
    assert [m.seq for m in link.poll()] == [2]
    c = link.counters()
    assert c["foreign"] == 2 and c["accepted"] == 1 and c["dropped"] == 2


def test_accept_any_port():
    tr, link = make(accept_any_port=True)
    tr.deliver(tof(0, 100), ("192.168.4.1", 9999))
    tr.deliver(tof(0, 100), ("192.168.4.1", 8888))  # separate tracker per peer: not a duplicate
    tr.deliver(tof(1, 100), ("10.0.0.1", 8888))
    assert len(link.poll()) == 2
    assert link.counters()["foreign"] == 1


def test_malformed_by_reason_from_vectors():
    tr, link = make()
    for v in VECTORS["bad_datagrams"]:
        tr.deliver(bytes.fromhex(v["datagram"]), ROBOT)
    assert link.poll() == []
    want = {}
    for v in VECTORS["bad_datagrams"]:
        want[v["reason"]] = want.get(v["reason"], 0) + 1
    c = link.counters()
    assert c["malformed"] == zero_malformed(**want)
    assert c["dropped"] == len(VECTORS["bad_datagrams"]) and c["accepted"] == 0


def test_unknown_type_and_bad_length():
    tr, link = make()
    tr.deliver(encode_datagram(0x7F, 0, b""), ROBOT)  # valid datagram, unknown type
    tr.deliver(encode_datagram(MsgType.TOF, 1, b"\x01\x02\x03"), ROBOT)  # TOF with 3 bytes
    tr.deliver(tof(2, 500), ROBOT)
    assert [m.tof_us for m in link.poll()] == [500]
    c = link.counters()
    assert c["malformed"] == zero_malformed(unknown_type=1, bad_length=1)
    assert c["lost"] == 0  # their sequence numbers were consumed


def test_duplicate_stale_resync_lost():
    tr, link = make()
    for s in (100, 100, 101, 105, 103, 105 - 64, 105 - 65, 41):
        tr.deliver(tof(s, s), ROBOT)
    got = [m.seq for m in link.poll()]
    # 100 new; 100 dup; 101 new; 105 new (3 lost); 103 stale; 41 stale (64 behind);
    # 40 resync (65 behind: accepted); 41 new
    assert got == [100, 101, 105, 40, 41]
    c = link.counters()
    assert (c["duplicate"], c["stale"], c["resync"], c["lost"]) == (1, 2, 1, 3)
    assert c["accepted"] == 5 and c["dropped"] == 3 and c["rx_datagrams"] == 8


def test_replayed_datagram_dropped():
    tr, link = make()
    dgs = [tof(s, 1000 + s) for s in range(10)]
    for d in dgs:
        tr.deliver(d, ROBOT)
    for d in dgs:  # an attacker / a looping network replays them all
        tr.deliver(d, ROBOT)
    assert len(link.poll()) == 10
    c = link.counters()
    assert c["duplicate"] == 1 and c["stale"] == 9 and c["accepted"] == 10


def test_garbage_burst_then_valid_traffic():
    rng = random.Random(1)
    tr, link = make()
    n_foreign = 0
    for i in range(10000):
        kind = i % 4
        if kind == 0:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 40)))
        elif kind == 1:  # right header, bad crc
            data = bytearray(tof(i & 0xFFFF, 100))
            data[-1] ^= 0xFF
            data = bytes(data)
        elif kind == 2:  # wrong version
            data = b"RT\x07" + bytes(rng.randrange(256) for _ in range(8))
        else:  # valid datagram from a foreign host
            data = tof(i & 0xFFFF, 100)
            n_foreign += 1
        tr.deliver(data, ROBOT if kind != 3 else ("192.168.4.66", 8888))
    for s in range(5):
        tr.deliver(tof(s, 3000 + s), ROBOT)
    got = link.poll()
    assert [m.tof_us for m in got] == [3000, 3001, 3002, 3003, 3004]
    c = link.counters()
    assert c["rx_datagrams"] == 10005 and c["accepted"] == 5
    assert c["foreign"] == n_foreign == 2500
    assert c["malformed"]["crc"] >= 2500 and c["malformed"]["version"] >= 2500
    assert sum(c["malformed"].values()) == 7500
    assert c["dropped"] == 10000 and c["lost"] == 0


def test_poll_limit_keeps_the_rest():
    tr, link = make()
    for s in range(5):
        tr.deliver(tof(s, s), ROBOT)
    assert len(link.poll(max_datagrams=2)) == 2
    assert len(link.poll()) == 3


def test_junk_inputs_never_raise():
    tr, link = make()
    for data, src in [(None, ROBOT), ("text", ROBOT), (b"RT", None), (b"", ("x",)), (12, ROBOT)]:
        assert link.handle(data, src) is None
    assert link.counters()["rx_datagrams"] == 5


def test_bridge_status_and_hello_kept():
    tr, link = make()
    tr.deliver(encode_datagram(MsgType.TLM_HELLO, 0, pack_payload(MsgType.TLM_HELLO, 1, 1)), ROBOT)
    tr.deliver(encode_datagram(MsgType.BRIDGE_STATUS, 1, pack_payload(MsgType.BRIDGE_STATUS, 1, 2, 3, 4)), ROBOT)
    got = link.poll()
    assert [m.type for m in got] == [MsgType.TLM_HELLO, MsgType.BRIDGE_STATUS]
    assert link.last_hello == (1, 1) and link.last_bridge_status == (1, 2, 3, 4)


def test_send_spike_and_commands():
    tr, link = make()
    link.send_spike(123456, 0)
    link.send_synth_fixed(1495)
    link.send_synth_triangle(60, 3000, 30)
    link.send_telemetry(0x07)
    sent = tr.take_sent()
    assert all(addr == ROBOT for _, addr in sent)
    msgs = [protocol.decode_datagram(d) for d, _ in sent]
    assert [m.seq for m in msgs] == [0, 1, 2, 3]
    assert [(m.type, m.fields()) for m in msgs] == [
        (MsgType.SPIKE, (123456, 0)),
        (MsgType.CMD_SYNTH, (1, 1495, 0, 0)),
        (MsgType.CMD_SYNTH, (2, 60, 3000, 30)),
        (MsgType.CMD_TELEMETRY, (7,)),
    ]
    # the vector for SPIKE seq 255 t=123456 is what the link would send at seq 255
    link.tx_seq = 255
    link.send_spike(123456, 0)
    assert tr.take_sent()[0][0].hex() == "52540102ff0040e2010000c3a0"
    c = link.counters()
    assert c["tx_spikes"] == 2 and c["tx_commands"] == 3


def test_tx_seq_wraps():
    tr, link = make()
    link.tx_seq = 0xFFFF
    link.send_spike(1)
    link.send_spike(2)
    assert [protocol.decode_datagram(d).seq for d, _ in tr.take_sent()] == [0xFFFF, 0]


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
    from rtod_host.protocol import MsgType, encode_datagram, pack_payload

    t = MemoryTransport()
    link = RobotLink(t, robot=("192.168.4.1", 8888))
    t.deliver(encode_datagram(MsgType.SPIKE, 0, pack_payload(MsgType.SPIKE, 5, 0)), ("192.168.4.1", 8888))
    t.deliver(encode_datagram(MsgType.CMD_TELEMETRY, 1, b"\x01"), ("192.168.4.1", 8888))
    t.deliver(encode_datagram(MsgType.TOF, 2, pack_payload(MsgType.TOF, 1000)), ("192.168.4.1", 8888))
    got = link.poll()
    assert [m.type for m in got] == [MsgType.TOF]
    c = link.counters()
    assert c["malformed"] == zero_malformed(wrong_direction=2)
    assert c["accepted"] == 1 and c["dropped"] == 2
