"""The robot link protocol: UART frames, UDP datagrams, message payloads.

docs/protocol.md is the human description; firmware/rtod_link/src/rtod_link.h
is the C++ side; firmware/rtod_link/test_vectors.json is checked by both.
"""
from __future__ import annotations

import binascii
import enum
import struct
from dataclasses import dataclass, field

FRAME_START = 0xA5
MAX_PAYLOAD = 16
MAGIC = b"RT"
VERSION = 1
TOF_MAX_US = 5883
STALE_WINDOW = 64


class MsgType(enum.IntEnum):
    TOF = 0x01
    SPIKE = 0x02
    BRIDGE_STATUS = 0x03
    ROMEO_STATUS = 0x04
    BRIDGE_IDENT = 0x05
    CMD_SYNTH = 0x10
    CMD_TELEMETRY = 0x11
    CMD_HELLO = 0x12
    TLM_SPIKE = 0x20
    TLM_MOTOR = 0x21
    TLM_SENT = 0x22
    TLM_HELLO = 0x23
    TLM_IDENT = 0x24
    TLM_RAW = 0x25


class SynthMode(enum.IntEnum):
    SENSOR = 0
    FIXED = 1
    TRIANGLE = 2
    RAMP = 3


class MotorState(enum.IntEnum):
    FORWARD = 0
    TURN_RIGHT = 1
    STOPPED = 2


TLM_SPIKES = 0x01
TLM_MOTOR_BIT = 0x02
TLM_SENT_BIT = 0x04
TLM_RAW_BIT = 0x08      # TLM_RAW: every ping's raw echo (what a bench recording replays)

# struct formats of each payload (little-endian)
PAYLOAD_FORMATS: dict[MsgType, str] = {
    MsgType.TOF: "<H",
    MsgType.SPIKE: "<IB",
    MsgType.BRIDGE_STATUS: "<HHHH",
    MsgType.ROMEO_STATUS: "<HHHH",
    MsgType.CMD_SYNTH: "<BHHH",
    MsgType.CMD_TELEMETRY: "<B",
    MsgType.TLM_SPIKE: "<IIH",
    MsgType.TLM_MOTOR: "<BI",
    MsgType.TLM_SENT: "<HI",
    MsgType.TLM_HELLO: "<BB",
    MsgType.BRIDGE_IDENT: "<BBI",
    MsgType.CMD_HELLO: "<",
    MsgType.TLM_IDENT: "<BBI",
    MsgType.TLM_RAW: "<HHHI",
}

# identity messages: their firmware id is who a board is, not what it did,
# so trace records keep only the fields before it (trace_payload)
IDENT_TYPES = {MsgType.BRIDGE_IDENT: 2, MsgType.TLM_IDENT: 2}


def trace_payload(msg_type: int, payload: bytes) -> bytes:
    """A message's payload as trace records keep it: identity messages lose
    their firmware id, so two builds that behave alike trace alike."""
    keep = IDENT_TYPES.get(msg_type)
    return payload if keep is None else payload[:keep]


class ProtocolError(ValueError):
    """A frame or datagram that is not valid; `reason` names the check."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection):
    binascii's CRC-CCITT (XMODEM) routine with the FALSE variant's init."""
    return binascii.crc_hqx(bytes(data), crc)


@dataclass(frozen=True)
class Message:
    type: int
    seq: int
    payload: bytes = b""

    def fields(self) -> tuple:
        """Unpack the payload by its type's format."""
        return unpack_payload(self.type, self.payload)


def pack_payload(msg_type: int, *values) -> bytes:
    fmt = PAYLOAD_FORMATS[MsgType(msg_type)]
    return struct.pack(fmt, *values)


def unpack_payload(msg_type: int, payload: bytes) -> tuple:
    try:
        fmt = PAYLOAD_FORMATS[MsgType(msg_type)]
    except ValueError:
        raise ProtocolError("unknown_type", f"0x{msg_type:02x}") from None
    if len(payload) != struct.calcsize(fmt):
        raise ProtocolError("bad_length", f"type 0x{msg_type:02x} payload {len(payload)} bytes")
    return struct.unpack(fmt, payload)


# ---------------------------------------------------------------- UART frames

def encode_frame(msg_type: int, seq: int, payload: bytes = b"") -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = bytes([len(payload), msg_type & 0xFF, seq & 0xFF]) + payload
    crc = crc16(body)
    return bytes([FRAME_START]) + body + bytes([crc & 0xFF, crc >> 8])


@dataclass
class FrameDecoder:
    """Byte-at-a-time UART frame receiver with resynchronisation.

    Mirrors rtod_link's C++ decoder: counts bad headers, CRC failures and
    garbage bytes skipped while hunting for a start marker.
    """

    frames: int = 0
    bad_header: int = 0
    bad_crc: int = 0
    skipped: int = 0
    _buf: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes) -> list[Message]:
        out: list[Message] = []
        self._buf.extend(data)
        buf = self._buf
        while buf:
            if buf[0] != FRAME_START:
                buf.pop(0)
                self.skipped += 1
                continue
            if len(buf) < 2:
                break
            n = buf[1]
            if n > MAX_PAYLOAD:
                self.bad_header += 1
                buf.pop(0)
                continue
            total = 4 + n + 2
            if len(buf) < total:
                break
            body = bytes(buf[1:4 + n])
            crc = buf[4 + n] | (buf[5 + n] << 8)
            if crc16(body) != crc:
                self.bad_crc += 1
                buf.pop(0)
                continue
            out.append(Message(body[1], body[2], bytes(body[3:])))
            self.frames += 1
            del buf[:total]
        return out

    def reset(self) -> None:
        """Abandon a partial frame (inter-byte timeout)."""
        self._buf.clear()


# -------------------------------------------------------------- UDP datagrams

def encode_datagram(msg_type: int, seq: int, payload: bytes = b"") -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    head = MAGIC + bytes([VERSION, msg_type & 0xFF]) + struct.pack("<H", seq & 0xFFFF)
    crc = crc16(head + payload)
    return head + payload + struct.pack("<H", crc)


def decode_datagram(data: bytes) -> Message:
    """Decode one datagram or raise ProtocolError (reason: short, magic,
    version, crc, too_long)."""
    if len(data) < 8:
        raise ProtocolError("short", f"{len(data)} bytes")
    if data[:2] != MAGIC:
        raise ProtocolError("magic", data[:2].hex())
    if data[2] != VERSION:
        raise ProtocolError("version", str(data[2]))
    if len(data) > 8 + MAX_PAYLOAD:
        raise ProtocolError("too_long", f"{len(data)} bytes")
    (crc,) = struct.unpack_from("<H", data, len(data) - 2)
    if crc16(data[:-2]) != crc:
        raise ProtocolError("crc")
    (seq,) = struct.unpack_from("<H", data, 4)
    return Message(data[3], seq, bytes(data[6:-2]))


class SeqVerdict(enum.Enum):
    NEW = "new"
    DUPLICATE = "duplicate"
    STALE = "stale"
    RESYNC = "resync"


@dataclass
class SeqTracker:
    """Receiver-side sequence check of one peer (docs/protocol.md)."""

    last: int | None = None
    accepted: int = 0
    duplicates: int = 0
    stale: int = 0
    resyncs: int = 0
    lost: int = 0

    def check(self, seq: int) -> SeqVerdict:
        seq &= 0xFFFF
        if self.last is None:
            self.last = seq
            self.accepted += 1
            return SeqVerdict.NEW
        d = (seq - self.last) & 0xFFFF
        if d == 0:
            self.duplicates += 1
            return SeqVerdict.DUPLICATE
        if d < 0x8000:
            self.lost += d - 1
            self.last = seq
            self.accepted += 1
            return SeqVerdict.NEW
        if 0x10000 - d <= STALE_WINDOW:
            self.stale += 1
            return SeqVerdict.STALE
        self.resyncs += 1
        self.last = seq
        self.accepted += 1
        return SeqVerdict.RESYNC
