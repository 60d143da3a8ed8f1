"""The robot link protocol: UART frames, UDP datagrams, message payloads.

docs/protocol.md is the human description; firmware/rtod_link/src/rtod_link.h
is the C++ side; firmware/rtod_link/test_vectors.json is checked by both.
"""
from __future__ import annotations

import binascii
import enum
import hmac
import struct
from dataclasses import dataclass, field

FRAME_START = 0xA5
MAX_PAYLOAD = 16
MAGIC = b"RT"
VERSION = 3           # 3: TOF carries tof_seq, CMD_HEARTBEAT acknowledges it (2: no acknowledgement)
TOF_MAX_US = 5883
DGRAM_HEADER = 17    # magic(2), version, type, flags, session(8), seq(4)
DGRAM_OVERHEAD = 19  # header + CRC
TAG_LEN = 8          # truncated HMAC-SHA256 when FLAG_AUTH is set
FLAG_AUTH = 0x01
SEQ_WINDOW = 64      # receive window of the u32 datagram sequence
SEQ_JUMP_MAX = SEQ_WINDOW   # largest accepted forward jump of a SEQ (further: `far`, the window stays)
SEQ_RESYNC_MS = 300  # nothing accepted this long while far-ahead datagrams of the session arrive: new session
PAYLOAD_LEN_TOF = 4  # u16 tof_us, u16 tof_seq
HEARTBEAT_ACK_VALID = 0x01   # CMD_HEARTBEAT flags: tof_ack holds the tof_seq of a received ToF
HEARTBEAT_MS = 100   # the host's CMD_HEARTBEAT period (rig choice; the Romeo stops after HOST_SILENCE_STOP_MS)


class MsgType(enum.IntEnum):
    TOF = 0x01
    SPIKE = 0x02
    BRIDGE_STATUS = 0x03
    ROMEO_STATUS = 0x04
    BRIDGE_IDENT = 0x05
    CMD_SYNTH = 0x10
    CMD_TELEMETRY = 0x11
    CMD_HELLO = 0x12
    CMD_RESET = 0x13
    CMD_HEARTBEAT = 0x18
    TLM_SPIKE = 0x20
    TLM_MOTOR = 0x21
    TLM_SENT = 0x22
    TLM_HELLO = 0x23
    TLM_IDENT = 0x24
    TLM_RAW = 0x25
    SESSION_OPEN = 0x30
    SESSION_STATE = 0x31
    BRIDGE_HELLO = 0x32
    TLM_SONARS = 0x33     # the multi-sonar extension (docs/protocol.md "Several sonars")
    TOF_SONAR = 0x34


class SessionState(enum.IntEnum):
    CHALLENGE = 0   # the datagram's session is not open at the bridge: open it with this challenge
    ACCEPTED = 1    # the datagram's session is open


class SynthMode(enum.IntEnum):
    SENSOR = 0
    FIXED = 1
    TRIANGLE = 2
    RAMP = 3


class MotorState(enum.IntEnum):
    FORWARD = 0
    TURN_RIGHT = 1
    STOPPED = 2
    TURN_LEFT = 3       # the three-sonar robot (a spike of its right sonar)


# The multi-sonar extension (docs/protocol.md "Several sonars"): its version
# in TLM_SONARS, the sonar indices of TOF_SONAR and of the SPIKE datagram's
# neuron field (the bridge's side lines carry its low two bits).
SONAR_EXT_VERSION = 1
SONAR_CENTRE, SONAR_LEFT, SONAR_RIGHT = 0, 1, 2
SONAR_NAMES = {SONAR_CENTRE: "centre", SONAR_LEFT: "left", SONAR_RIGHT: "right"}
SIDE_CODE_MASK = 0x03
# the ToF messages: (tof_us, tof_seq[, sonar]); TOF is sonar 0's
TOF_TYPES = frozenset({MsgType.TOF, MsgType.TOF_SONAR})


TLM_SPIKES = 0x01
TLM_MOTOR_BIT = 0x02
TLM_SENT_BIT = 0x04
TLM_RAW_BIT = 0x08      # TLM_RAW: every ping's raw echo (what a bench recording replays)

# struct formats of each payload (little-endian)
PAYLOAD_FORMATS: dict[MsgType, str] = {
    MsgType.TOF: "<HH",          # tof_us, tof_seq (the Romeo's ToF counter, acknowledged by the heartbeat)
    MsgType.SPIKE: "<IB",
    # uart_bad, uart_lost, udp_bad, udp_lost, udp_rejected, udp_foreign, spikes_out, not_sent
    MsgType.BRIDGE_STATUS: "<HHHHHHHH",
    # tx_dropped, rx_bad, cmd_ignored, stamps_lost, rx_lost, failsafe_stops
    MsgType.ROMEO_STATUS: "<HHHHHH",
    MsgType.CMD_SYNTH: "<BHHH",
    MsgType.CMD_TELEMETRY: "<B",
    MsgType.TLM_SPIKE: "<IIH",
    MsgType.TLM_MOTOR: "<BI",
    MsgType.TLM_SENT: "<HI",
    MsgType.TLM_HELLO: "<BB",
    MsgType.BRIDGE_IDENT: "<BBI",
    MsgType.CMD_HELLO: "<",
    MsgType.CMD_HEARTBEAT: "<HB",  # tof_ack, flags (HEARTBEAT_ACK_VALID)
    MsgType.CMD_RESET: "<",
    MsgType.TLM_IDENT: "<BBI",
    MsgType.TLM_RAW: "<HHHI",
    MsgType.SESSION_OPEN: "<Q",
    MsgType.SESSION_STATE: "<BQI",
    MsgType.BRIDGE_HELLO: "<B",
    MsgType.TLM_SONARS: "<BB",   # extension version, sonars
    MsgType.TOF_SONAR: "<HHB",   # tof_us, tof_seq (one counter for all sonars), sonar index
}

# the fields of the status messages, by name (summaries, `rtod demo`)
BRIDGE_STATUS_FIELDS = ("uart_bad", "uart_lost", "udp_bad", "udp_lost", "udp_rejected", "udp_foreign",
                        "spikes_out", "not_sent")
ROMEO_STATUS_FIELDS = ("tx_dropped", "rx_bad", "cmd_ignored", "stamps_lost", "rx_lost", "failsafe_stops")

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


# PAYLOAD_FORMATS compiled once, by type code: the host's receive and send
# paths pack and unpack on every datagram (no enum call, no format parse)
PAYLOAD_STRUCTS: dict[int, struct.Struct] = {int(t): struct.Struct(f) for t, f in PAYLOAD_FORMATS.items()}
# the message types by code: MsgType(code) without a call through the enum machinery
MSG_TYPES: dict[int, MsgType] = {int(t): t for t in MsgType}


def pack_payload(msg_type: int, *values) -> bytes:
    try:
        st = PAYLOAD_STRUCTS[msg_type]
    except (KeyError, TypeError):
        st = PAYLOAD_STRUCTS[MsgType(msg_type)]   # not a type: MsgType's ValueError
    return st.pack(*values)


def unpack_payload(msg_type: int, payload: bytes) -> tuple:
    try:
        st = PAYLOAD_STRUCTS[msg_type]
    except (KeyError, TypeError):
        try:
            st = PAYLOAD_STRUCTS[MsgType(msg_type)]
        except ValueError:
            raise ProtocolError("unknown_type", f"0x{msg_type:02x}") from None
    if len(payload) != st.size:
        raise ProtocolError("bad_length", f"type 0x{msg_type:02x} payload {len(payload)} bytes")
    return st.unpack(payload)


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

@dataclass(frozen=True)
class Datagram:
    """One decoded datagram (docs/protocol.md, "UDP datagram")."""

    type: int
    seq: int
    payload: bytes = b""
    session: int = 0
    tagged: bool = False

    def fields(self) -> tuple:
        return unpack_payload(self.type, self.payload)


def datagram_tag(key: bytes, body: bytes) -> bytes:
    """The 8-byte tag of a datagram's header and payload under `key`."""
    # the one-shot C implementation: a few times faster than hmac.new (flood cost)
    return hmac.digest(key, body, "sha256")[:TAG_LEN]


def encode_datagram(msg_type: int, seq: int, payload: bytes = b"", session: int = 0,
                    key: bytes | None = None) -> bytes:
    """One datagram: tagged (FLAG_AUTH + truncated HMAC-SHA256) when `key`
    is a non-empty key."""
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = _HEADER.pack(MAGIC, VERSION, msg_type & 0xFF, FLAG_AUTH if key else 0, session & 0xFFFFFFFFFFFFFFFF,
                        seq & 0xFFFFFFFF) + payload
    if key:
        body += datagram_tag(key, body)
    return body + _U16.pack(binascii.crc_hqx(body, 0xFFFF))   # crc16(body): body is bytes already


# a datagram's header (magic, version, type, flags, session, seq) and its CRC
_HEADER = struct.Struct("<2sBBBQI")
_U16 = struct.Struct("<H")


def decode_datagram(data: bytes, key: bytes | None = None) -> Datagram:
    """Decode one datagram or raise ProtocolError: short, magic, version,
    flags, too_long, crc (structure, checked in the C++ order), then with a
    `key`: unauthenticated (no tag) or bad_tag. Without a key a tag is not
    checked (`tagged` says it is there)."""
    n = len(data)
    if n < DGRAM_OVERHEAD:
        raise ProtocolError("short", f"{n} bytes")
    if data[:2] != MAGIC:
        raise ProtocolError("magic", bytes(data[:2]).hex())
    if data[2] != VERSION:
        raise ProtocolError("version", str(data[2]))
    flags = data[4]
    if flags & ~FLAG_AUTH & 0xFF:
        raise ProtocolError("flags", f"0x{flags:02x}")
    tagged = bool(flags & FLAG_AUTH)
    lo = DGRAM_OVERHEAD + (TAG_LEN if tagged else 0)
    if n < lo:
        raise ProtocolError("short", f"{n} bytes")
    if n > lo + MAX_PAYLOAD:
        raise ProtocolError("too_long", f"{n} bytes")
    (crc,) = struct.unpack_from("<H", data, n - 2)
    if crc16(data[:-2]) != crc:
        raise ProtocolError("crc")
    end = n - 2 - (TAG_LEN if tagged else 0)
    if key:
        if not tagged:
            raise ProtocolError("unauthenticated")
        if not hmac.compare_digest(datagram_tag(key, bytes(data[:end])), bytes(data[end:n - 2])):
            raise ProtocolError("bad_tag")
    session, seq = struct.unpack_from("<QI", data, 5)
    return Datagram(data[3], seq, bytes(data[DGRAM_HEADER:end]), session, tagged)


class SeqVerdict(enum.Enum):
    NEW = "new"
    DUPLICATE = "duplicate"
    STALE = "stale"
    REORDERED = "reordered"
    FAR = "far"


ACCEPTED_VERDICTS = (SeqVerdict.NEW, SeqVerdict.REORDERED)


@dataclass
class SeqTracker:
    """Receiver-side check of one peer's u32 datagram sequence within one
    session (docs/protocol.md, "Sequence rules"; rtod_link's SeqTracker):
    new (at most SEQ_JUMP_MAX ahead), far (further ahead: dropped, the
    window stays), reordered (late but unseen, within 64: accepted, one
    fewer lost), duplicate (seen), stale (further behind, or before the
    first)."""

    last: int | None = None
    first: int = 0
    window: int = 0       # bit i: seq last - i accepted
    accepted: int = 0
    duplicates: int = 0
    stale: int = 0
    reordered: int = 0
    far: int = 0
    lost: int = 0

    def check(self, seq: int) -> SeqVerdict:
        seq &= 0xFFFFFFFF
        if self.last is None:
            self.first = self.last = seq
            self.window = 1
            self.accepted += 1
            return SeqVerdict.NEW
        d = (seq - self.last) & 0xFFFFFFFF
        if d == 0:
            self.duplicates += 1
            return SeqVerdict.DUPLICATE
        if d < 0x80000000:
            if d > SEQ_JUMP_MAX:      # beyond the bound: never moves the window
                self.far += 1
                return SeqVerdict.FAR
            self.lost += d - 1
            self.window = 1 if d >= SEQ_WINDOW else ((self.window << d) | 1) & 0xFFFFFFFFFFFFFFFF
            self.last = seq
            self.accepted += 1
            return SeqVerdict.NEW
        back = (self.last - seq) & 0xFFFFFFFF
        if back < SEQ_WINDOW and ((seq - self.first) & 0xFFFFFFFF) < 0x80000000:
            bit = 1 << back
            if self.window & bit:
                self.duplicates += 1
                return SeqVerdict.DUPLICATE
            self.window |= bit
            self.lost -= 1
            self.reordered += 1
            self.accepted += 1
            return SeqVerdict.REORDERED
        self.stale += 1
        return SeqVerdict.STALE
