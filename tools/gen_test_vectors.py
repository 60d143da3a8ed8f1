#!/usr/bin/env python3
"""Regenerate firmware/rtod_link/test_vectors.json from host/rtod_host/protocol.py.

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

from rtod_host.protocol import (FrameDecoder, MsgType, crc16, encode_datagram,  # noqa: E402
                                encode_frame, pack_payload)


def build() -> dict:
    assert crc16(b"123456789") == 0x29B1, "CRC-16/CCITT-FALSE check value"
    v = {"_comment": "Checked by host/tests/test_protocol.py and the firmware's native tests. "
                     "Made by tools/gen_test_vectors.py; regenerate only on a protocol change.",
         "crc16": [{"data": b"123456789".hex(), "crc": 0x29B1}, {"data": "", "crc": 0xFFFF},
                   {"data": "a5", "crc": crc16(b"\xa5")}],
         "frames": [], "datagrams": [], "bad_datagrams": [], "streams": []}
    cases = [(MsgType.TOF, 0, pack_payload(MsgType.TOF, 5883)),
             (MsgType.TOF, 7, pack_payload(MsgType.TOF, 60)),
             (MsgType.SPIKE, 255, pack_payload(MsgType.SPIKE, 123456, 0)),
             (MsgType.CMD_SYNTH, 3, pack_payload(MsgType.CMD_SYNTH, 1, 1470, 0, 0)),
             (MsgType.TLM_SPIKE, 9, pack_payload(MsgType.TLM_SPIKE, 1000, 1000004, 17)),
             (MsgType.TLM_HELLO, 0, pack_payload(MsgType.TLM_HELLO, 1, 1)),
             (MsgType.ROMEO_STATUS, 200, pack_payload(MsgType.ROMEO_STATUS, 1, 2, 3, 65535)),
             (MsgType.CMD_TELEMETRY, 1, b"\x07"), (0x7F, 42, b""),
             (MsgType.CMD_HELLO, 3, pack_payload(MsgType.CMD_HELLO)),
             (MsgType.TLM_IDENT, 4, pack_payload(MsgType.TLM_IDENT, 1, 1, 0x14E12BFD)),
             (MsgType.BRIDGE_IDENT, 5, pack_payload(MsgType.BRIDGE_IDENT, 1, 0, 0x85F22484))]
    for t, s, p in cases:
        v["frames"].append({"type": int(t), "seq": s, "payload": p.hex(), "frame": encode_frame(t, s, p).hex()})
    for t, s, p in cases + [(MsgType.SPIKE, 65535, pack_payload(MsgType.SPIKE, 0xFFFFFFFF, 0))]:
        v["datagrams"].append({"type": int(t), "seq": s, "payload": p.hex(),
                               "datagram": encode_datagram(t, s, p).hex()})
    good = encode_datagram(MsgType.SPIKE, 5, pack_payload(MsgType.SPIKE, 77, 0))
    bad = [("short", good[:7]), ("magic", b"XT" + good[2:]), ("version", good[:2] + b"\x02" + good[3:]),
           ("crc", good[:-1] + bytes([good[-1] ^ 1])), ("too_long", good[:6] + bytes(17) + good[-2:]),
           ("short", b"")]
    for r, d in bad:
        v["bad_datagrams"].append({"reason": r, "datagram": d.hex()})
    f1 = encode_frame(MsgType.TOF, 1, pack_payload(MsgType.TOF, 1000))
    f2 = encode_frame(MsgType.TOF, 2, pack_payload(MsgType.TOF, 2000))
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
