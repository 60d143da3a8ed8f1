"""rtod_link (C++) against the shared test vectors and the Python codec."""
from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path

import pytest

FW = Path(__file__).resolve().parents[1]
VECTORS = json.loads((FW / "rtod_link" / "test_vectors.json").read_text())


def run(driver: Path, commands: list[str]) -> list[dict]:
    r = subprocess.run([str(driver)], input="\n".join(commands) + "\n", capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == len(commands), r.stdout
    return [json.loads(x) for x in lines]


def h(s: str) -> str:
    return s if s else "-"


def test_crc16(link_driver):
    res = run(link_driver, [f"crc {h(v['data'])}" for v in VECTORS["crc16"]])
    assert [r["crc"] for r in res] == [v["crc"] for v in VECTORS["crc16"]]


def test_encode_frames(link_driver):
    res = run(link_driver, [f"frame {v['type']} {v['seq']} {h(v['payload'])}" for v in VECTORS["frames"]])
    assert [r["out"] for r in res] == [v["frame"] for v in VECTORS["frames"]]


def test_encode_datagrams(link_driver):
    res = run(link_driver, [f"dgram {v['type']} {v['seq']} {v['session']} {h(v['payload'])} {h(v['key'])}"
                            for v in VECTORS["datagrams"]])
    assert [r["out"] for r in res] == [v["datagram"] for v in VECTORS["datagrams"]]


def test_decode_datagrams(link_driver):
    res = run(link_driver, [f"decode {v['datagram']} {h(v['key'])}" for v in VECTORS["datagrams"]])
    for v, r in zip(VECTORS["datagrams"], res):
        assert r["status"] == "ok"
        assert r["tag"] == ("ok" if v["key"] else "unchecked")
        assert r["msg"] == {"type": v["type"], "seq": v["seq"], "session": v["session"], "tagged": bool(v["key"]),
                            "payload": v["payload"]}


def test_bad_datagrams(link_driver):
    res = run(link_driver, [f"decode {h(v['datagram'])}" for v in VECTORS["bad_datagrams"]])
    assert [r["status"] for r in res] == [v["reason"] for v in VECTORS["bad_datagrams"]]


def test_auth_datagrams(link_driver):
    res = run(link_driver, [f"decode {v['datagram']} {v['key']}" for v in VECTORS["auth_datagrams"]])
    for v, r in zip(VECTORS["auth_datagrams"], res):
        assert (r["status"] == "ok" and r["tag"] == "ok") == v["ok"], v["name"]


def test_hmac_sha256_rfc4231(link_driver):
    """The own SHA-256/HMAC (rtod_auth.cpp, the native builds' stand-in for
    mbedTLS) against RFC 4231's published outputs."""
    res = run(link_driver, [f"hmac {v['key']} {v['data']}" for v in VECTORS["hmac_sha256"]])
    for v, r in zip(VECTORS["hmac_sha256"], res):
        assert r["mac"].startswith(v["mac"])


def test_hmac_sha256_any_length_matches_python(link_driver):
    import hashlib
    import hmac
    rng = random.Random(4231)
    cases = [(bytes(rng.randrange(256) for _ in range(rng.choice([0, 1, 63, 64, 65, 200]))),
              bytes(rng.randrange(256) for _ in range(n))) for n in (0, 1, 55, 56, 63, 64, 65, 119, 120, 1000)]
    res = run(link_driver, [f"hmac {h(k.hex())} {h(d.hex())}" for k, d in cases])
    for (k, d), r in zip(cases, res):
        assert r["mac"] == hmac.new(k, d, hashlib.sha256).hexdigest()


def test_decode_frames_byte_by_byte(link_driver):
    res = run(link_driver, [f"stream {v['frame']}" for v in VECTORS["frames"]])
    for v, r in zip(VECTORS["frames"], res):
        assert r["messages"] == [{"type": v["type"], "seq": v["seq"], "payload": v["payload"]}]
        assert (r["frames"], r["bad_header"], r["bad_crc"], r["skipped"]) == (1, 0, 0, 0)


@pytest.mark.parametrize("stream", VECTORS["streams"], ids=[s["name"] for s in VECTORS["streams"]])
def test_streams_exact_counters(link_driver, stream):
    (r,) = run(link_driver, [f"stream {stream['bytes']}"])
    assert r["messages"] == stream["messages"]
    for k in ("frames", "bad_header", "bad_crc", "skipped"):
        assert r[k] == stream[k], k
    assert r["overflow"] == 0


def _python_protocol():
    sys.path.insert(0, str(FW.parent / "host"))
    try:
        from rtod_link import protocol  # noqa: PLC0415
    finally:
        sys.path.pop(0)
    return protocol


def test_random_streams_match_python_decoder(link_driver):
    """Frames, garbage, corruptions and cuts: the C++ decoder fed byte by byte
    gives the messages and counters of protocol.py's FrameDecoder."""
    protocol = _python_protocol()
    rng = random.Random(1234)
    streams = []
    for _ in range(300):
        b = bytearray()
        for _ in range(rng.randint(1, 8)):
            k = rng.random()
            if k < 0.5:
                n = rng.randint(0, 16)
                f = bytearray(protocol.encode_frame(rng.randint(0, 255), rng.randint(0, 255), bytes(rng.randrange(256) for _ in range(n))))
                if rng.random() < 0.3:
                    f[rng.randrange(len(f))] ^= 1 << rng.randrange(8)
                if rng.random() < 0.15:
                    f = f[: rng.randrange(len(f))]
                b += f
            elif k < 0.8:
                b += bytes(rng.choice([0xA5, rng.randrange(256)]) for _ in range(rng.randint(1, 6)))
            else:
                b += bytes([0xA5, rng.randint(17, 255)])
        streams.append(bytes(b))
    res = run(link_driver, [f"stream {s.hex() or '-'}" for s in streams])
    for s, r in zip(streams, res):
        dec = protocol.FrameDecoder()
        msgs = dec.feed(s)
        assert r["messages"] == [{"type": m.type, "seq": m.seq, "payload": m.payload.hex()} for m in msgs], s.hex()
        assert (r["frames"], r["bad_header"], r["bad_crc"], r["skipped"]) == (
            dec.frames, dec.bad_header, dec.bad_crc, dec.skipped), s.hex()
        assert r["buffered"] == len(dec._buf), s.hex()


SEQ_CASES = [
    ([5], ["new"], dict(accepted=1, duplicates=0, stale=0, reordered=0, lost=0)),
    ([5, 5], ["new", "duplicate"], dict(accepted=1, duplicates=1)),
    ([5, 6, 9], ["new", "new", "new"], dict(accepted=3, lost=2)),
    ([5, 9, 7, 7], ["new", "new", "reordered", "duplicate"], dict(accepted=3, lost=2, reordered=1, duplicates=1)),
    ([100, 99, 36, 35], ["new", "stale", "stale", "stale"], dict(stale=3, accepted=1)),   # before the first
    ([0, 64, 1, 0], ["new", "new", "reordered", "stale"], dict(reordered=1, stale=1, lost=62)),   # window 64
    ([4294967295, 0, 1], ["new", "new", "new"], dict(lost=0, accepted=3)),
    # a jump beyond SEQ_JUMP_MAX (64) is `far`: dropped, counted, the window stays
    ([0, 65, 1], ["new", "far", "new"], dict(far=1, lost=0, accepted=2)),
    ([0, 2147483647], ["new", "far"], dict(far=1, lost=0)),
    # one spoofed datagram 2^31 - 16 ahead locks nobody out: the genuine peer's next ones are new
    ([7, 7 + 2**31 - 16, 8, 9, 10], ["new", "far", "new", "new", "new"], dict(far=1, lost=0, accepted=4)),
    ([0, 2147483648], ["new", "stale"], dict(stale=1)),
    ([10, 4294967290], ["new", "stale"], dict(stale=1)),   # behind the first across the wrap
]
@pytest.mark.parametrize("seqs,verdicts,counts", SEQ_CASES)
def test_seq_tracker(link_driver, seqs, verdicts, counts):
    (r,) = run(link_driver, ["seq " + " ".join(map(str, seqs))])
    assert r["verdicts"] == verdicts
    for k, v in counts.items():
        assert r[k] == v, k
    protocol = _python_protocol()
    tr = protocol.SeqTracker()
    assert [tr.check(s).value for s in seqs] == verdicts
    for k in ("accepted", "duplicates", "stale", "reordered", "far", "lost"):
        assert r[k] == getattr(tr, k), k
