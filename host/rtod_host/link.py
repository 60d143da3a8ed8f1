"""The host's UDP endpoint for the robot (its HUZZAH32 bridge).

- `Transport`: what the link needs from a datagram socket. `UdpTransport` is
  the real one; `MemoryTransport` is an in-process queue pair (unit tests;
  the emulator may supply its own object with the same four methods).
- `RobotLink`: accepts datagrams only from the configured robot address,
  decodes them with `rtod_host.protocol`, applies the sequence rules per
  peer, counts every drop by reason, and sends SPIKE / CMD_* datagrams with
  its own u16 sequence counter. It never raises on bad input.

Order of checks on a received datagram (first failing check counts):
source address (`foreign`) -> datagram codec (`short`, `magic`, `version`,
`too_long`, `crc`) -> sequence (`duplicate`, `stale`; `resync` and `lost`
are counted but the datagram is accepted) -> payload (`unknown_type`,
`bad_length`). The sequence check runs before the payload check because a
datagram with a good CRC carries a real sequence number from the peer even
when this host does not understand its payload.
"""
from __future__ import annotations

import collections
import errno
import select
import socket
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from . import protocol
from .protocol import MsgType, ProtocolError, SeqTracker, SeqVerdict

Addr = tuple[str, int]

DEFAULT_ROBOT: Addr = ("192.168.4.1", 8888)
DEFAULT_BIND: Addr = ("0.0.0.0", 8889)

MALFORMED_REASONS = ("short", "magic", "version", "too_long", "crc", "unknown_type", "bad_length",
                     "wrong_direction")
# what a robot (its bridge) sends; a host -> robot type coming back is dropped
FROM_ROBOT = frozenset({MsgType.TOF, MsgType.BRIDGE_STATUS, MsgType.ROMEO_STATUS, MsgType.TLM_SPIKE,
                        MsgType.TLM_MOTOR, MsgType.TLM_SENT, MsgType.TLM_HELLO, MsgType.BRIDGE_IDENT,
                        MsgType.TLM_IDENT, MsgType.TLM_RAW})
SEQ_DROP_REASONS = ("duplicate", "stale")


# ------------------------------------------------------------------ transports

@runtime_checkable
class Transport(Protocol):
    def send(self, data: bytes, addr: Addr) -> None:
        """Send one datagram; must not raise for network errors."""

    def recv_nowait(self) -> tuple[bytes, Addr] | None:
        """One received datagram and its source, or None when none is waiting."""

    def wait(self, timeout: float) -> bool:
        """Block up to `timeout` s until a datagram is waiting; True if one is."""

    def close(self) -> None: ...


class UdpTransport:
    """A non-blocking UDP socket bound to `bind` (ip, port); port 0 picks a
    free port (see `local_addr`). Send/receive errors are counted, not raised
    (`send_errors`, `recv_errors`, `last_error`)."""

    def __init__(self, bind: Addr = DEFAULT_BIND, rcvbuf: int | None = 1 << 20):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if rcvbuf:
                try:
                    self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
                except OSError:
                    pass
            self.sock.bind((bind[0], int(bind[1])))
            self.sock.setblocking(False)
        except OSError:
            self.sock.close()
            raise
        self.send_errors = 0
        self.recv_errors = 0
        self.last_error: str | None = None

    @property
    def local_addr(self) -> Addr:
        return self.sock.getsockname()[:2]

    def fileno(self) -> int:
        return self.sock.fileno()

    def send(self, data: bytes, addr: Addr) -> None:
        try:
            self.sock.sendto(data, (addr[0], int(addr[1])))
        except OSError as e:  # includes BlockingIOError (buffer full), unreachable
            self.send_errors += 1
            self.last_error = f"send: {e}"

    def recv_nowait(self) -> tuple[bytes, Addr] | None:
        while True:
            try:
                data, addr = self.sock.recvfrom(2048)
                return data, (addr[0], addr[1])
            except (BlockingIOError, InterruptedError):
                return None
            except OSError as e:
                # e.g. ECONNREFUSED from an earlier ICMP error: count, try again
                self.recv_errors += 1
                self.last_error = f"recv: {e}"
                if e.errno not in (errno.ECONNREFUSED, errno.EHOSTUNREACH, errno.ENETUNREACH):
                    return None

    def wait(self, timeout: float) -> bool:
        try:
            r, _, _ = select.select([self.sock], [], [], max(0.0, timeout))
        except (OSError, ValueError):
            return False
        return bool(r)

    def close(self) -> None:
        self.sock.close()


class MemoryTransport:
    """In-process transport: `deliver()` puts a datagram into the inbox (as if
    it arrived from `src`), `sent` collects what the link sent as
    (data, addr) tuples."""

    def __init__(self, local_addr: Addr = DEFAULT_BIND):
        self.local_addr = local_addr
        self.inbox: collections.deque[tuple[bytes, Addr]] = collections.deque()
        self.sent: list[tuple[bytes, Addr]] = []
        self.closed = False

    def deliver(self, data: bytes, src: Addr) -> None:
        self.inbox.append((bytes(data), (src[0], int(src[1]))))

    def send(self, data: bytes, addr: Addr) -> None:
        self.sent.append((bytes(data), (addr[0], int(addr[1]))))

    def recv_nowait(self) -> tuple[bytes, Addr] | None:
        return self.inbox.popleft() if self.inbox else None

    def wait(self, timeout: float) -> bool:
        return bool(self.inbox)

    def close(self) -> None:
        self.closed = True

    def take_sent(self) -> list[tuple[bytes, Addr]]:
        out, self.sent = self.sent, []
        return out


# ------------------------------------------------------------------ the link

@dataclass(frozen=True)
class Received:
    """One accepted message: `values` is the unpacked payload (see
    protocol.PAYLOAD_FORMATS), `src` the peer it came from."""

    type: MsgType
    seq: int
    values: tuple
    src: Addr

    @property
    def tof_us(self) -> int:
        if self.type != MsgType.TOF:
            raise AttributeError("not a TOF message")
        return self.values[0]


class RobotLink:
    """UDP endpoint of the host for one robot."""

    def __init__(self, transport: Transport, robot: Addr = DEFAULT_ROBOT, accept_any_port: bool = False):
        self.transport = transport
        self.robot: Addr = (robot[0], int(robot[1]))
        self.accept_any_port = bool(accept_any_port)
        self.trackers: dict[Addr, SeqTracker] = {}
        self.tx_seq = 0
        self.malformed = {r: 0 for r in MALFORMED_REASONS}
        self.rx_datagrams = 0
        self.foreign = 0
        self.accepted = 0
        self.by_type: dict[str, int] = {}
        self.tx_spikes = 0
        self.tx_commands = 0
        self.last_bridge_status: tuple | None = None
        self.last_romeo_status: tuple | None = None
        self.last_hello: tuple | None = None
        self.bridge_ident: tuple | None = None   # (proto, wifi mode, firmware id): answer to CMD_HELLO
        self.romeo_ident: tuple | None = None    # (build, proto, firmware id)
        # optional tap(direction "rx"|"tx", datagram, peer, verdict): every
        # datagram and what became of it (the rig's per-test logs)
        self.tap = None

    # ---- receive
    def _from_robot(self, src: Addr) -> bool:
        if src[0] != self.robot[0]:
            return False
        return self.accept_any_port or src[1] == self.robot[1]

    def handle(self, data: bytes, src: Addr) -> Received | None:
        """Process one datagram; returns the accepted message or None (dropped,
        counted)."""
        r, verdict = self._handle(data, src)
        if self.tap is not None:
            self.tap("rx", data, src, verdict)
        return r

    def _handle(self, data: bytes, src: Addr) -> tuple[Received | None, str]:
        self.rx_datagrams += 1
        try:
            src = (str(src[0]), int(src[1]))
        except Exception:  # noqa: BLE001 - a transport handing us junk must not crash us
            self.foreign += 1
            return None, "foreign"
        if not self._from_robot(src):
            self.foreign += 1
            return None, "foreign"
        try:
            msg = protocol.decode_datagram(bytes(data))
        except ProtocolError as e:
            reason = e.reason if e.reason in self.malformed else "short"
            self.malformed[reason] += 1
            return None, reason
        except Exception:  # noqa: BLE001 - never raise on bad input
            self.malformed["short"] += 1
            return None, "short"
        tracker = self.trackers.get(src)
        if tracker is None:
            tracker = self.trackers[src] = SeqTracker()
        verdict = tracker.check(msg.seq)
        if verdict in (SeqVerdict.DUPLICATE, SeqVerdict.STALE):
            return None, verdict.name.lower()
        try:
            values = protocol.unpack_payload(msg.type, msg.payload)
        except ProtocolError as e:
            self.malformed[e.reason] += 1
            return None, e.reason
        mtype = MsgType(msg.type)
        if mtype not in FROM_ROBOT:
            self.malformed["wrong_direction"] += 1
            return None, "wrong_direction"
        self.accepted += 1
        self.by_type[mtype.name] = self.by_type.get(mtype.name, 0) + 1
        if mtype == MsgType.BRIDGE_STATUS:
            self.last_bridge_status = values
        elif mtype == MsgType.ROMEO_STATUS:
            self.last_romeo_status = values
        elif mtype == MsgType.TLM_HELLO:
            self.last_hello = values
        elif mtype == MsgType.BRIDGE_IDENT:
            self.bridge_ident = values
        elif mtype == MsgType.TLM_IDENT:
            self.romeo_ident = values
        return Received(mtype, msg.seq, values, src), "accepted" if verdict != SeqVerdict.RESYNC else "accepted (resync)"

    def poll(self, max_datagrams: int | None = None) -> list[Received]:
        """Drain the transport (at most `max_datagrams`); accepted messages in
        arrival order."""
        out: list[Received] = []
        n = 0
        while max_datagrams is None or n < max_datagrams:
            item = self.transport.recv_nowait()
            if item is None:
                break
            n += 1
            r = self.handle(item[0], item[1])
            if r is not None:
                out.append(r)
        return out

    # ---- send
    def _send(self, msg_type: MsgType, *values) -> None:
        payload = protocol.pack_payload(msg_type, *values)
        data = protocol.encode_datagram(msg_type, self.tx_seq, payload)
        self.transport.send(data, self.robot)
        if self.tap is not None:
            self.tap("tx", data, self.robot, "sent")
        self.tx_seq = (self.tx_seq + 1) & 0xFFFF

    def send_spike(self, t_ms: int, neuron: int = 0) -> None:
        self._send(MsgType.SPIKE, int(t_ms) & 0xFFFFFFFF, int(neuron) & 0xFF)
        self.tx_spikes += 1

    def send_synth(self, mode: int, a: int = 0, b: int = 0, step: int = 0) -> None:
        """CMD_SYNTH (test builds of the Romeo only; a production build
        ignores it). mode: protocol.SynthMode."""
        for name, v in (("a", a), ("b", b), ("step", step)):
            if not 0 <= int(v) <= 0xFFFF:
                raise ValueError(f"CMD_SYNTH {name}={v} out of u16 range")
        self._send(MsgType.CMD_SYNTH, int(protocol.SynthMode(mode)), int(a), int(b), int(step))
        self.tx_commands += 1

    def send_synth_fixed(self, tof_us: int) -> None:
        self.send_synth(protocol.SynthMode.FIXED, tof_us, 0, 0)

    def send_synth_triangle(self, a: int, b: int, step: int) -> None:
        self.send_synth(protocol.SynthMode.TRIANGLE, a, b, step)

    def send_synth_ramp(self, a: int, b: int, step: int) -> None:
        self.send_synth(protocol.SynthMode.RAMP, a, b, step)

    def send_synth_off(self) -> None:
        self.send_synth(protocol.SynthMode.SENSOR)

    def send_hello(self) -> None:
        """CMD_HELLO: the bridge answers BRIDGE_IDENT, the Romeo TLM_IDENT
        (every build): who is there, running which firmware."""
        self._send(MsgType.CMD_HELLO)
        self.tx_commands += 1

    def send_telemetry(self, mask: int) -> None:
        """CMD_TELEMETRY mask (protocol.TLM_* bits; test builds only)."""
        if not 0 <= int(mask) <= 0xFF:
            raise ValueError(f"telemetry mask {mask} out of u8 range")
        self._send(MsgType.CMD_TELEMETRY, int(mask))
        self.tx_commands += 1

    # ---- counters
    def counters(self) -> dict:
        dup = sum(t.duplicates for t in self.trackers.values())
        stale = sum(t.stale for t in self.trackers.values())
        c = {
            "rx_datagrams": self.rx_datagrams,
            "accepted": self.accepted,
            "foreign": self.foreign,
            "duplicate": dup,
            "stale": stale,
            "resync": sum(t.resyncs for t in self.trackers.values()),
            "lost": sum(t.lost for t in self.trackers.values()),
            "malformed": dict(self.malformed),
            "dropped": self.foreign + dup + stale + sum(self.malformed.values()),
            "by_type": dict(self.by_type),
            "tx_spikes": self.tx_spikes,
            "tx_commands": self.tx_commands,
        }
        for name in ("send_errors", "recv_errors"):
            v = getattr(self.transport, name, None)
            if isinstance(v, int):
                c[name] = v
        return c

    def close(self) -> None:
        self.transport.close()
