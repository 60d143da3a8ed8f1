#!/usr/bin/env python3
"""Regenerate firmware/rtod_link/test_vectors.json from firmware/rtod_link/python/rtod_link/protocol.py.

The vectors pin the wire format for both implementations (C++ rtod_link and
the Python codec). Regenerate them only when the protocol changes on purpose
(and bump VERSION when the change is incompatible); review the diff.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "host"))

from rtod_link.protocol import (FrameDecoder, MsgType, crc16, encode_datagram,  # noqa: E402
                                encode_frame, pack_payload)


# RFC 4231 section 4: HMAC-SHA-256 test cases 1-7 (case 5 is truncated to
# 128 bits there); the published outputs, checked by both implementations
RFC4231 = [
    ("0b" * 20, b"Hi There".hex(), "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7"),
    (b"Jefe".hex(), b"what do ya want for nothing?".hex(),
     "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"),
    ("aa" * 20, "dd" * 50, "773ea91e36800e46854db8ebd09181a72959098b3ef8c122d9635514ced565fe"),
    (bytes(range(1, 26)).hex(), "cd" * 50, "82558a389a443c0ea4cc819899f2083a85f0faa3e578f8077a2e3ff46729665b"),
    ("0c" * 20, b"Test With Truncation".hex(), "a3b6167473100ee06e0c796c2955552b"),
    ("aa" * 131, b"Test Using Larger Than Block-Size Key - Hash Key First".hex(),
     "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54"),
    ("aa" * 131, b"This is a test using a larger than block-size key and a larger than block-size data. The key "
                 b"needs to be hashed before being used by the HMAC algorithm.".hex(),
     "9b09ffa71b942fcb27635fbcd5b0e944bfdc63644f0713938a7f51535c3a35e2"),
]
KEY = b"test-vector-key-16+"


def build() -> dict:
    assert crc16(b"123456789") == 0x29B1, "CRC-16/CCITT-FALSE check value"
    v = {"_comment": "Checked by host/tests/test_protocol.py and the firmware's native tests. "
                     "Made by tools/gen_test_vectors.py; regenerate only on a protocol change.",
         "crc16": [{"data": b"123456789".hex(), "crc": 0x29B1}, {"data": "", "crc": 0xFFFF},
                   {"data": "a5", "crc": crc16(b"\xa5")}],
         "hmac_sha256": [{"key": k, "data": d, "mac": m} for k, d, m in RFC4231],
         "frames": [], "datagrams": [], "bad_datagrams": [], "streams": []}
    cases = [(MsgType.TOF, 0, pack_payload(MsgType.TOF, 5883, 0)),
             (MsgType.TOF, 7, pack_payload(MsgType.TOF, 60, 0xFFFF)),
             (MsgType.SPIKE, 255, pack_payload(MsgType.SPIKE, 123456, 0)),
             (MsgType.CMD_SYNTH, 3, pack_payload(MsgType.CMD_SYNTH, 1, 1470, 0, 0)),
             (MsgType.TLM_SPIKE, 9, pack_payload(MsgType.TLM_SPIKE, 1000, 1000004, 17)),
             (MsgType.TLM_HELLO, 0, pack_payload(MsgType.TLM_HELLO, 1, 2)),
             (MsgType.ROMEO_STATUS, 200, pack_payload(MsgType.ROMEO_STATUS, 1, 2, 3, 65535, 4, 5)),
             (MsgType.CMD_TELEMETRY, 1, b"\x07"), (0x7F, 42, b""),
             (MsgType.CMD_HELLO, 3, pack_payload(MsgType.CMD_HELLO)),
             (MsgType.CMD_HEARTBEAT, 4, pack_payload(MsgType.CMD_HEARTBEAT, 0x1234, 1)),
             (MsgType.TLM_IDENT, 4, pack_payload(MsgType.TLM_IDENT, 1, 2, 0x14E12BFD)),
             (MsgType.BRIDGE_IDENT, 5, pack_payload(MsgType.BRIDGE_IDENT, 2, 0, 0x85F22484)),
             (MsgType.BRIDGE_STATUS, 6, pack_payload(MsgType.BRIDGE_STATUS, 1, 2, 3, 4, 5, 6, 7, 8)),
             (MsgType.SESSION_OPEN, 0, pack_payload(MsgType.SESSION_OPEN, 0x0123456789ABCDEF)),
             (MsgType.SESSION_STATE, 1, pack_payload(MsgType.SESSION_STATE, 0, 0xFEDCBA9876543210, 77)),
             (MsgType.BRIDGE_HELLO, 2, pack_payload(MsgType.BRIDGE_HELLO, 2))]
    for t, s, p in cases:
        v["frames"].append({"type": int(t), "seq": s, "payload": p.hex(), "frame": encode_frame(t, s, p).hex()})
    sessions = [0, 1, 0x8000000000000000, 0xFFFFFFFFFFFFFFFF]
    dcases = cases + [(MsgType.SPIKE, 0xFFFFFFFF, pack_payload(MsgType.SPIKE, 0xFFFFFFFF, 0))]
    for i, (t, s, p) in enumerate(dcases):
        session = sessions[i % len(sessions)] if i else 0x0011223344556677
        for key in (None, KEY):
            v["datagrams"].append({"type": int(t), "seq": s, "session": f"{session:016x}", "payload": p.hex(),
                                   "key": key.hex() if key else "",
                                   "datagram": encode_datagram(t, s, p, session, key).hex()})
    good = encode_datagram(MsgType.SPIKE, 5, pack_payload(MsgType.SPIKE, 77, 0), 0xABCDEF)
    tagged = encode_datagram(MsgType.SPIKE, 5, pack_payload(MsgType.SPIKE, 77, 0), 0xABCDEF, KEY)

    def recrc(d: bytes) -> bytes:
        return d[:-2] + crc16(d[:-2]).to_bytes(2, "little")
    bad = [("short", good[:18]), ("magic", b"XT" + good[2:]), ("version", good[:2] + b"\x01" + good[3:]),
           ("flags", recrc(good[:4] + b"\x02" + good[5:])),
           ("crc", good[:-1] + bytes([good[-1] ^ 1])), ("too_long", recrc(good[:17] + bytes(17) + good[-2:])),
           ("short", b""), ("short", recrc(good[:4] + b"\x01" + good[5:])),   # AUTH flag but no room for a tag
           ("crc", tagged[:-3] + bytes([tagged[-3] ^ 1]) + tagged[-2:])]
    for r, d in bad:
        v["bad_datagrams"].append({"reason": r, "datagram": d.hex()})
    # tag checks (structure fine): a flipped tag bit, an untagged datagram, a wrong key
    forged = bytearray(tagged)
    forged[-3] ^= 0x80
    v["auth_datagrams"] = [
        {"name": "good", "key": KEY.hex(), "datagram": tagged.hex(), "ok": True},
        {"name": "bad tag", "key": KEY.hex(), "datagram": recrc(bytes(forged)).hex(), "ok": False},
        {"name": "other key", "key": b"another-key-0123".hex(), "datagram": tagged.hex(), "ok": False},
        {"name": "untagged", "key": KEY.hex(), "datagram": good.hex(), "ok": False},
    ]
    f1 = encode_frame(MsgType.TOF, 1, pack_payload(MsgType.TOF, 1000, 1))
    f2 = encode_frame(MsgType.TOF, 2, pack_payload(MsgType.TOF, 2000, 2))
    corrupt = bytearray(f1)
    corrupt[4] ^= 0x10
    streams = [("garbage then frame", b"\x00\xff\x12" + f1),
               ("frame, corrupted frame, frame", f1 + bytes(corrupt) + f2),
               ("bad length header", b"\xa5\x40" + f2),
               ("start marker inside garbage", b"\xa5\xa5\x01" + f1 + f2),
               ("split feed is the same as whole", f1 + f2)]
    for name, data in streams:
        d = FrameDecoder()
        msgs = d.feed(data)
        v["streams"].append({"name": name, "bytes": data.hex(),
                             "messages": [{"type": m.type, "seq": m.seq, "payload": m.payload.hex()} for m in msgs],
                             "frames": d.frames, "bad_header": d.bad_header, "bad_crc": d.bad_crc,
                             "skipped": d.skipped})
    return v


if __name__ == "__main__":
    out = ROOT / "firmware" / "rtod_link" / "test_vectors.json"
    out.write_text(json.dumps(build(), indent=1))
    print(f"wrote {out}")
