"""The codec against the shared test vectors, and the sequence rules."""
import json
from pathlib import Path

import pytest

from rtod_host import protocol
from rtod_host.protocol import (FrameDecoder, Message, MsgType, ProtocolError, SeqTracker, SeqVerdict,
                                crc16, decode_datagram, encode_datagram, encode_frame)

VECTORS = json.loads((Path(__file__).resolve().parents[2] / "firmware/rtod_link/test_vectors.json").read_text())


@pytest.mark.parametrize("v", VECTORS["crc16"], ids=lambda v: v["data"] or "empty")
def test_crc16(v):
    assert crc16(bytes.fromhex(v["data"])) == v["crc"]


def test_crc16_check_value():
    assert crc16(b"123456789") == 0x29B1


@pytest.mark.parametrize("v", VECTORS["frames"], ids=lambda v: f"t{v['type']}s{v['seq']}")
def test_frames(v):
    frame = bytes.fromhex(v["frame"])
    assert encode_frame(v["type"], v["seq"], bytes.fromhex(v["payload"])) == frame
    d = FrameDecoder()
    assert d.feed(frame) == [Message(v["type"], v["seq"], bytes.fromhex(v["payload"]))]
    assert (d.frames, d.bad_header, d.bad_crc, d.skipped) == (1, 0, 0, 0)


@pytest.mark.parametrize("v", VECTORS["datagrams"], ids=lambda v: f"t{v['type']}s{v['seq']}")
def test_datagrams(v):
    dg = bytes.fromhex(v["datagram"])
    assert encode_datagram(v["type"], v["seq"], bytes.fromhex(v["payload"])) == dg
    assert decode_datagram(dg) == Message(v["type"], v["seq"], bytes.fromhex(v["payload"]))


@pytest.mark.parametrize("v", VECTORS["bad_datagrams"], ids=lambda v: v["reason"])
def test_bad_datagrams(v):
    with pytest.raises(ProtocolError) as e:
        decode_datagram(bytes.fromhex(v["datagram"]))
    assert e.value.reason == v["reason"]


def _check_stream(d, msgs, v):
    assert [(m.type, m.seq, m.payload.hex()) for m in msgs] == [
        (m["type"], m["seq"], m["payload"]) for m in v["messages"]]
    assert (d.frames, d.bad_header, d.bad_crc, d.skipped) == (v["frames"], v["bad_header"], v["bad_crc"],
                                                              v["skipped"])


@pytest.mark.parametrize("v", VECTORS["streams"], ids=lambda v: v["name"])
def test_streams_whole(v):
    d = FrameDecoder()
    _check_stream(d, d.feed(bytes.fromhex(v["bytes"])), v)


@pytest.mark.parametrize("v", VECTORS["streams"], ids=lambda v: v["name"])
def test_streams_byte_by_byte(v):
    d = FrameDecoder()
    msgs = []
    for b in bytes.fromhex(v["bytes"]):
        msgs.extend(d.feed(bytes([b])))
    _check_stream(d, msgs, v)


def test_payload_formats_roundtrip_and_errors():
    p = protocol.pack_payload(MsgType.SPIKE, 123456, 0)
    assert protocol.unpack_payload(MsgType.SPIKE, p) == (123456, 0)
    with pytest.raises(ProtocolError) as e:
        protocol.unpack_payload(MsgType.TOF, b"\x01")
    assert e.value.reason == "bad_length"
    with pytest.raises(ProtocolError) as e:
        protocol.unpack_payload(0x7F, b"")
    assert e.value.reason == "unknown_type"
    for n in range(0, 8):  # every length below the minimum is "short"
        with pytest.raises(ProtocolError) as e:
            decode_datagram(b"RT\x01\x01\x00\x00\x00"[:n])
        assert e.value.reason == "short"


# ------------------------------------------------------------ sequence rules

def test_seq_first_accepted_then_new_and_duplicate():
    t = SeqTracker()
    assert t.check(500) is SeqVerdict.NEW
    assert t.check(500) is SeqVerdict.DUPLICATE
    assert t.check(501) is SeqVerdict.NEW
    assert (t.accepted, t.duplicates, t.lost) == (2, 1, 0)


def test_seq_gap_counts_lost():
    t = SeqTracker()
    t.check(10)
    assert t.check(14) is SeqVerdict.NEW
    assert t.lost == 3 and t.last == 14


def test_seq_wraparound():
    t = SeqTracker()
    t.check(65534)
    assert t.check(65535) is SeqVerdict.NEW
    assert t.check(0) is SeqVerdict.NEW
    assert t.check(2) is SeqVerdict.NEW
    assert (t.lost, t.last, t.stale) == (1, 2, 0)
    assert t.check(65535) is SeqVerdict.STALE  # 3 behind across the wrap


def test_seq_largest_forward_jump_is_new():
    t = SeqTracker()
    t.check(0)
    assert t.check(32767) is SeqVerdict.NEW  # d = 32767 < 32768
    assert t.lost == 32766


def test_seq_stale_window_edge():
    t = SeqTracker()
    t.check(1000)
    assert t.check(1000 - 64) is SeqVerdict.STALE  # 64 behind: stale, dropped
    assert t.last == 1000
    assert t.check(1000 - 65) is SeqVerdict.RESYNC  # 65 behind: peer restarted
    assert t.last == 935
    assert (t.stale, t.resyncs, t.accepted) == (1, 1, 2)


def test_seq_stale_edge_across_wrap():
    t = SeqTracker()
    t.check(10)
    assert t.check((10 - 64) & 0xFFFF) is SeqVerdict.STALE
    assert t.check((10 - 65) & 0xFFFF) is SeqVerdict.RESYNC


def test_seq_resync_on_restart_to_zero():
    t = SeqTracker()
    for s in range(1000, 1010):
        t.check(s)
    assert t.check(0) is SeqVerdict.RESYNC  # robot rebooted
    assert t.check(1) is SeqVerdict.NEW
    assert (t.resyncs, t.lost, t.accepted) == (1, 0, 12)


def test_seq_half_range_is_resync():
    t = SeqTracker()
    t.check(0)
    assert t.check(32768) is SeqVerdict.RESYNC  # d = 32768: not new; far behind
