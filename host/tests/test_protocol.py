"""The codec against the shared test vectors, and the sequence rules."""
import hashlib
import hmac
import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtod_link import protocol
from rtod_link.protocol import (Datagram, FrameDecoder, Message, MsgType, ProtocolError, SeqTracker, SeqVerdict,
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


@pytest.mark.parametrize("v", VECTORS["datagrams"],
                         ids=lambda v: f"t{v['type']}s{v['seq']}{'k' if v['key'] else ''}")
def test_datagrams(v):
    dg = bytes.fromhex(v["datagram"])
    key = bytes.fromhex(v["key"]) or None
    session = int(v["session"], 16)
    assert encode_datagram(v["type"], v["seq"], bytes.fromhex(v["payload"]), session, key) == dg
    want = Datagram(v["type"], v["seq"], bytes.fromhex(v["payload"]), session, key is not None)
    assert decode_datagram(dg, key) == want
    assert decode_datagram(dg) == want   # without a key: the tag is not checked


@pytest.mark.parametrize("v", VECTORS["bad_datagrams"], ids=lambda v: v["reason"])
def test_bad_datagrams(v):
    with pytest.raises(ProtocolError) as e:
        decode_datagram(bytes.fromhex(v["datagram"]))
    assert e.value.reason == v["reason"]


@pytest.mark.parametrize("v", VECTORS["auth_datagrams"], ids=lambda v: v["name"])
def test_auth_datagrams(v):
    key, dg = bytes.fromhex(v["key"]), bytes.fromhex(v["datagram"])
    if v["ok"]:
        assert decode_datagram(dg, key).tagged
    else:
        with pytest.raises(ProtocolError) as e:
            decode_datagram(dg, key)
        assert e.value.reason in ("bad_tag", "unauthenticated")


@pytest.mark.parametrize("v", VECTORS["hmac_sha256"], ids=lambda v: f"rfc4231-{len(v['key'])//2}-{len(v['data'])//2}")
def test_hmac_rfc4231(v):
    mac = hmac.new(bytes.fromhex(v["key"]), bytes.fromhex(v["data"]), hashlib.sha256).hexdigest()
    assert mac.startswith(v["mac"])
    assert protocol.datagram_tag(bytes.fromhex(v["key"]), bytes.fromhex(v["data"])).hex() == v["mac"][:16]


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
    full = encode_datagram(MsgType.TOF, 0, b"")
    for n in range(0, len(full)):  # every length below the minimum is "short"
        with pytest.raises(ProtocolError) as e:
            decode_datagram(full[:n])
        assert e.value.reason == "short"


# ------------------------------------------------------------ sequence rules
# (the C++ tracker is checked against the same cases: firmware/tests/test_rtod_link.py)

def test_seq_first_accepted_then_new_and_duplicate():
    t = SeqTracker()
    assert t.check(500) is SeqVerdict.NEW
    assert t.check(500) is SeqVerdict.DUPLICATE
    assert t.check(501) is SeqVerdict.NEW
    assert (t.accepted, t.duplicates, t.lost) == (2, 1, 0)


def test_seq_gap_counts_lost_and_a_late_one_fills_it():
    t = SeqTracker()
    t.check(10)
    assert t.check(14) is SeqVerdict.NEW
    assert t.lost == 3 and t.last == 14
    assert t.check(12) is SeqVerdict.REORDERED     # late, unseen: accepted, no longer lost
    assert t.check(12) is SeqVerdict.DUPLICATE     # and only once
    assert (t.lost, t.reordered, t.accepted, t.last) == (2, 1, 3, 14)


def test_seq_replay_at_any_age_is_rejected():
    t = SeqTracker()
    for s in range(0, 300):
        assert t.check(s) is SeqVerdict.NEW
    for s in (299, 250, 236):          # within the window: seen
        assert t.check(s) is SeqVerdict.DUPLICATE
    for s in (235, 100, 0):            # further behind: stale
        assert t.check(s) is SeqVerdict.STALE
    assert t.check(300) is SeqVerdict.NEW
    assert (t.duplicates, t.stale, t.lost) == (3, 3, 0)


def test_seq_before_the_first_is_stale_not_a_filled_gap():
    t = SeqTracker()
    t.check(100)
    assert t.check(99) is SeqVerdict.STALE
    assert t.lost == 0


def test_seq_wraparound():
    t = SeqTracker()
    t.check(0xFFFFFFFE)
    assert t.check(0xFFFFFFFF) is SeqVerdict.NEW
    assert t.check(0) is SeqVerdict.NEW
    assert t.check(2) is SeqVerdict.NEW
    assert (t.lost, t.last, t.stale) == (1, 2, 0)
    assert t.check(1) is SeqVerdict.REORDERED       # 1 behind across the wrap
    assert t.check(0xFFFFFFFF) is SeqVerdict.DUPLICATE


def test_seq_largest_forward_jump_is_new_half_range_is_stale():
    t = SeqTracker()
    t.check(0)
    assert t.check(protocol.SEQ_JUMP_MAX) is SeqVerdict.NEW
    assert t.lost == protocol.SEQ_JUMP_MAX - 1
    assert t.check(2 * protocol.SEQ_JUMP_MAX + 1) is SeqVerdict.FAR   # beyond the bound: the window stays
    assert (t.last, t.far, t.lost) == (protocol.SEQ_JUMP_MAX, 1, protocol.SEQ_JUMP_MAX - 1)
    assert t.check(0x7FFFFFFF) is SeqVerdict.FAR
    t = SeqTracker()
    t.check(0)
    assert t.check(0x80000000) is SeqVerdict.STALE   # not ahead: behind by 2^31


def test_seq_window_edge():
    t = SeqTracker()
    for s in range(0, 101):
        t.check(s)
    assert t.check(100 - 63) is SeqVerdict.DUPLICATE   # the oldest the window remembers
    assert t.check(100 - 64) is SeqVerdict.STALE
    t = SeqTracker()
    t.check(0)
    t.check(64)                                         # the largest jump: the window shifted out
    assert t.check(1) is SeqVerdict.REORDERED and t.lost == 62
    assert t.check(0) is SeqVerdict.STALE


# ------------------------------------------------------ property tests

@settings(max_examples=300, deadline=None)
@given(t=st.integers(0, 255), seq=st.integers(0, 0xFFFFFFFF), session=st.integers(0, 2**64 - 1),
       payload=st.binary(max_size=16), key=st.one_of(st.none(), st.binary(min_size=1, max_size=80)))
def test_datagram_roundtrip(t, seq, session, payload, key):
    dg = encode_datagram(t, seq, payload, session, key)
    assert len(dg) == protocol.DGRAM_OVERHEAD + len(payload) + (protocol.TAG_LEN if key else 0)
    assert decode_datagram(dg, key) == Datagram(t, seq, payload, session, bool(key))


@settings(max_examples=500, deadline=None)
@given(data=st.binary(max_size=64), key=st.one_of(st.none(), st.just(b"a-key-of-sixteen")))
def test_decode_datagram_never_raises_anything_but_protocol_error(data, key):
    try:
        d = decode_datagram(data, key)
    except ProtocolError as e:
        assert e.reason in ("short", "magic", "version", "flags", "too_long", "crc", "unauthenticated", "bad_tag")
    else:
        assert len(d.payload) <= protocol.MAX_PAYLOAD


@settings(max_examples=300, deadline=None)
@given(dg=st.builds(lambda t, s, p, ses: encode_datagram(t, s, p, ses, b"k" * 16),
                    st.integers(0, 255), st.integers(0, 0xFFFFFFFF), st.binary(max_size=16),
                    st.integers(0, 2**64 - 1)),
       pos=st.integers(0, 42), bit=st.integers(0, 7))
def test_any_flipped_bit_of_a_tagged_datagram_is_refused(dg, pos, bit):
    """A single-bit change anywhere fails the CRC, or (CRC recomputed, as a
    forger would) the tag: a keyed receiver never accepts it."""
    pos %= len(dg)
    b = bytearray(dg)
    b[pos] ^= 1 << bit
    for cand in (bytes(b), bytes(b[:-2]) + crc16(bytes(b[:-2])).to_bytes(2, "little")):
        if cand == dg:
            continue
        try:
            decode_datagram(cand, b"k" * 16)
        except ProtocolError:
            continue
        raise AssertionError(f"accepted a modified datagram (byte {pos}, bit {bit})")


@settings(max_examples=300, deadline=None)
@given(chunks=st.lists(st.binary(max_size=30), max_size=12))
def test_frame_decoder_split_anywhere_gives_the_same_result(chunks):
    whole = FrameDecoder()
    a = whole.feed(b"".join(chunks))
    split = FrameDecoder()
    b = [m for c in chunks for m in split.feed(c)]
    assert a == b
    assert (whole.frames, whole.bad_header, whole.bad_crc, whole.skipped) == (
        split.frames, split.bad_header, split.bad_crc, split.skipped)
    # every byte is in a frame, skipped, rescanned after a bad header/CRC, or still buffered
    assert whole.frames * 6 <= len(b"".join(chunks))


@settings(max_examples=300, deadline=None)
@given(seqs=st.lists(st.integers(0, 400), max_size=200))
def test_seq_tracker_accounting(seqs):
    """Whatever the arrival order: every datagram is new, reordered,
    duplicate or stale; accepted seqs are distinct; lost counts exactly the
    unaccepted seqs between the first and the last accepted one."""
    t = SeqTracker()
    got = []
    for s in seqs:
        v = t.check(s)
        if v in protocol.ACCEPTED_VERDICTS:
            got.append(s)
    assert t.accepted + t.duplicates + t.stale + t.far == len(seqs)
    assert len(set(got)) == len(got) == t.accepted
    if got:
        assert t.lost == (t.last - t.first + 1) - len(got)


def test_payload_structs_are_the_payload_formats_and_errors_stay():
    """pack_payload/unpack_payload through the compiled structs: every
    type's format, by code or by MsgType; an unknown type is still
    unknown_type (unpack) or MsgType's ValueError (pack)."""
    import struct

    from rtod_link.protocol import (MSG_TYPES, PAYLOAD_FORMATS, PAYLOAD_STRUCTS, MsgType, ProtocolError, pack_payload,
                                    unpack_payload)

    assert set(PAYLOAD_STRUCTS) == {int(t) for t in MsgType} and MSG_TYPES[0x20] is MsgType.TLM_SPIKE
    for t, fmt in PAYLOAD_FORMATS.items():
        assert PAYLOAD_STRUCTS[t].format == fmt
        values = tuple(range(1, len(struct.unpack(fmt, bytes(struct.calcsize(fmt)))) + 1))
        assert pack_payload(t, *values) == pack_payload(int(t), *values) == struct.pack(fmt, *values)
        assert unpack_payload(int(t), struct.pack(fmt, *values)) == values
    with pytest.raises(ProtocolError, match="unknown_type"):
        unpack_payload(0x7F, b"")
    with pytest.raises(ProtocolError, match="bad_length"):
        unpack_payload(MsgType.TOF, b"\x00")
    with pytest.raises(ValueError, match="not a valid MsgType"):
        pack_payload(0x7F)
