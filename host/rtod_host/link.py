"""The host's UDP endpoint for the robot (its HUZZAH32 bridge).

- `Transport`: what the link needs from a datagram socket. `UdpTransport` is
  the real one; `MemoryTransport` is an in-process queue pair (unit tests;
  the emulator may supply its own object with the same four methods).
- `RobotLink`: the host's end of a session with the robot's bridge
  (docs/protocol.md, "Sessions"): it opens a session (a random 64-bit
  nonce) with the bridge's challenge, sends a CMD_HEARTBEAT every 100 ms
  (the Romeo's fail-safe), tags every datagram when a key is configured,
  accepts datagrams only from the configured robot address and the open
  session, applies the sequence rules, counts every drop by reason, and
  sends SPIKE / CMD_* datagrams with its own u32 sequence counter. It never
  raises on bad input.

Order of checks on a received datagram (first failing check counts), the
cheap ones first so that a flood, even from the robot's own address, costs
little per datagram: source address (`foreign`) -> header bytes (`short`,
`magic`, `version`, `flags`, `too_long`) -> session id (`old_session`: a
datagram of another session, read before any checksum) -> `crc` ->
authentication (`unauthenticated`, `bad_tag`, `tagged`) -> a challenge for
this session is acted on -> sequence (`duplicate`, `stale`, `far`: more than
SEQ_JUMP_MAX ahead, the window stays; `reordered` and `lost` are counted
but the datagram is accepted) -> payload (`unknown_type`, `bad_length`,
`wrong_direction`). A session whose datagrams have all been far ahead for
SEQ_RESYNC_MS (a gap the window cannot span) is renewed (`resyncs`).

Every heartbeat acknowledges the tof_seq of the newest ToF accepted (the
Romeo's end-to-end liveness of the link up, docs/protocol.md).
The sequence check runs before the payload check because an authentic
datagram carries a real sequence number from the peer even when this host
does not understand its payload.
"""
from __future__ import annotations

import binascii
import collections
import errno
import hmac
import secrets
import select
import socket
import struct
import time
from dataclasses import dataclass
from typing import Callable, Protocol, runtime_checkable

from rtod_link import protocol
from rtod_link.protocol import ACCEPTED_VERDICTS, MsgType, ProtocolError, SeqTracker, SeqVerdict, SessionState

Addr = tuple[str, int]

DEFAULT_ROBOT: Addr = ("192.168.4.1", 8888)
DEFAULT_BIND: Addr = ("0.0.0.0", 8889)

MALFORMED_REASONS = ("short", "magic", "version", "flags", "too_long", "crc", "unknown_type", "bad_length",
                     "wrong_direction")
# key configured and no tag / a tag that does not verify; a tag with no key here
AUTH_REASONS = ("unauthenticated", "bad_tag", "tagged")
# what a robot (its bridge) sends; a host -> robot type coming back is dropped
FROM_ROBOT = frozenset({MsgType.TOF, MsgType.BRIDGE_STATUS, MsgType.ROMEO_STATUS, MsgType.TLM_SPIKE,
                        MsgType.TLM_MOTOR, MsgType.TLM_SENT, MsgType.TLM_HELLO, MsgType.BRIDGE_IDENT,
                        MsgType.TLM_IDENT, MsgType.TLM_RAW,
                        MsgType.SESSION_STATE, MsgType.TLM_SONARS, MsgType.TOF_SONAR})
# what the link only counts and records on receipt (telemetry, status): no
# send follows from one (a ToF sets the acknowledgement the heartbeats carry
# and the injector's rate; a session message may open or renew the session).
# The lockstep emulator's kernel runs the robot on past them (cosim.py)
RECORD_ONLY = FROM_ROBOT - protocol.TOF_TYPES - {MsgType.SESSION_STATE}
_RECORD_ONLY_CODES = tuple(sorted(int(t) for t in RECORD_ONLY))
SEQ_DROP_REASONS = ("duplicate", "stale", "far")
# the accepted messages whose last values the link keeps (by type code: the attribute)
_LAST_OF_TYPE = {int(MsgType.BRIDGE_STATUS): "last_bridge_status", int(MsgType.ROMEO_STATUS): "last_romeo_status",
                 int(MsgType.TLM_HELLO): "last_hello", int(MsgType.TLM_SONARS): "sonars",
                 int(MsgType.BRIDGE_IDENT): "bridge_ident", int(MsgType.TLM_IDENT): "romeo_ident"}
# what _handle looks up on every datagram, bound once (protocol's constants and tables)
_crc_hqx = binascii.crc_hqx   # protocol.crc16's routine
_U32_AT = struct.Struct("<I").unpack_from
_FLAG_AUTH, _TAG_LEN, _HEADER_LEN = protocol.FLAG_AUTH, protocol.TAG_LEN, protocol.DGRAM_HEADER
_SESSION_STATE, _CHALLENGE = int(MsgType.SESSION_STATE), int(SessionState.CHALLENGE)
_TOF_TYPES = frozenset(int(t) for t in protocol.TOF_TYPES)
_NEW, _REORDERED, _FAR = SeqVerdict.NEW, SeqVerdict.REORDERED, SeqVerdict.FAR
_DROP_VERDICTS = {v: v.name.lower() for v in SeqVerdict if v not in ACCEPTED_VERDICTS}   # the drop reasons
_TYPE_NAMES = {int(t): t.name for t in MsgType}
_PAYLOAD_STRUCTS, _SPIKE, _HEARTBEAT = protocol.PAYLOAD_STRUCTS, MsgType.SPIKE, MsgType.CMD_HEARTBEAT
# commands waiting for the session to open (sent when it opens); more: dropped, counted
COMMAND_QUEUE_MAX = 16
# a robot unheard this long is not there for the spikes sent to it (counted
# tx_no_peer, not tx_spikes); rig choice: the Romeo's own HOST_SILENCE_STOP_MS
PEER_SILENCE_MS = 1000

# sends_ahead's encoded datagrams kept (a robot run plans at most
# BEATS_PER_RUN_RX + SPIKES_PER_RUN of them, cosim.py: the next run asks for
# most of them again, perhaps with a new acknowledgement in its heartbeats)
SENDS_CACHE_MAX = 64

# poll() reads the clock every this many datagrams (a clock read costs about
# as much as rejecting a cheap datagram)
POLL_CHECK_EVERY = 4
# a session's u32 sequence is renewed (a new session) before it could wrap
SESSION_SEQ_LIMIT = 0x7FFFFFFF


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
        if self.type not in protocol.TOF_TYPES:
            raise AttributeError("not a TOF message")
        return self.values[0]

    @property
    def sonar(self) -> int:
        """The sonar of a ToF message (TOF: 0, the one sonar)."""
        if self.type not in protocol.TOF_TYPES:
            raise AttributeError("not a TOF message")
        return self.values[2] if self.type == MsgType.TOF_SONAR else 0


def new_session_nonce() -> int:
    """A random, non-zero 64-bit session nonce (the OS's CSPRNG)."""
    while True:
        n = secrets.randbits(64)
        if n:
            return n


class OutputSpike(int):
    """A predicted output spike of a multi-sonar network (sends_ahead): its
    tick, an int so that the scheduler compares and sorts it as a bare tick
    (neuron 0's), and the neuron that spikes (the SPIKE's neuron byte)."""

    def __new__(cls, tick: int, neuron: int):
        spike = super().__new__(cls, tick)
        spike.neuron = int(neuron)
        return spike


class RobotLink:
    """UDP endpoint of the host for one robot (see the module docstring).

    `key`: the link's shared key (bytes; None or empty: datagrams are not
    authenticated). `session_nonce`: where session nonces come from (default
    the OS's CSPRNG; the lockstep emulator passes a seeded one so that a run
    is reproducible). `heartbeat_ms`: the CMD_HEARTBEAT period in host ticks.
    """

    def __init__(self, transport: Transport, robot: Addr = DEFAULT_ROBOT, accept_any_port: bool = False,
                 key: bytes | None = None, session_nonce: Callable[[], int] | None = None,
                 heartbeat_ms: int = protocol.HEARTBEAT_MS):
        self.transport = transport
        self.robot: Addr = (robot[0], int(robot[1]))
        self.accept_any_port = bool(accept_any_port)
        self.key = bytes(key) if key else None
        self._nonce = session_nonce or new_session_nonce
        self.heartbeat_ms = int(heartbeat_ms)
        if self.heartbeat_ms < 1:
            raise ValueError(f"heartbeat_ms must be >= 1, got {heartbeat_ms}")
        self.malformed = {r: 0 for r in MALFORMED_REASONS}
        self.auth = {r: 0 for r in AUTH_REASONS}
        self.rx_datagrams = 0
        self.foreign = 0
        self.old_session = 0
        self.accepted = 0
        self.by_type: dict[str, int] = {}
        self.tx_datagrams = 0
        self.tx_spikes = 0
        self.tx_commands = 0
        self.tx_heartbeats = 0
        self.tx_session_opens = 0
        self.spikes_no_session = 0     # spikes not sent: no session open
        self.tx_no_peer = 0            # spikes sent while the robot had been silent for PEER_SILENCE_MS (not in tx_spikes)
        self._now_ms = 0               # the host tick of the last service() call
        self._heard_ms: int | None = None   # the tick at which the robot was last heard (an accepted datagram)
        self.commands_dropped = 0      # commands not sent: queue full while no session was open
        self.challenges = 0            # bridge challenges acted on
        self.stale_challenges = 0      # challenges for this session that were not fresh (replayed)
        self.sessions_opened = 0
        self.resyncs = 0               # sessions renewed: everything stale or far for SEQ_RESYNC_MS
        self.tof_ack: int | None = None   # tof_seq of the newest ToF accepted (sent in every heartbeat)
        self._now_ms = 0               # the tick of the last service() call
        self._last_accept_ms = 0       # ... when this session last accepted a datagram
        self._corrupt: set[int] = set()   # SEQs just ahead that arrived with a bad CRC (not lost)
        self._excused: set[int] = set()
        self.corrupt_in_gaps = 0       # gaps left by corrupted arrivals: counted as `crc`, not `lost`
        self.last_bridge_status: tuple | None = None
        self.last_romeo_status: tuple | None = None
        self.last_hello: tuple | None = None
        self.sonars: tuple | None = None   # TLM_SONARS (extension version, sonars) of a multi-sonar Romeo
        self.bridge_ident: tuple | None = None   # (proto, wifi mode, firmware id): answer to CMD_HELLO
        self.romeo_ident: tuple | None = None    # (build, proto, firmware id)
        # optional tap(direction "rx"|"tx", datagram, peer, verdict): every
        # datagram and what became of it (the rig's per-test logs)
        self.tap = None
        self.poll_cut = 0   # polls that stopped on their time budget (datagrams may have been left waiting)
        # per-session sequence trackers, summed in counters()
        self._done = SeqTracker()
        self._queue: collections.deque[tuple[MsgType, tuple]] = collections.deque()
        self._next_due = 0   # the first service() call sends the first SESSION_OPEN
        # sends_ahead's datagrams of this session: seq -> (type, payload, datagram)
        self._sends_encoded: dict[int, tuple[MsgType, bytes, bytes]] = {}
        self._start_session(challenge=0, send=False)

    # ---- session
    @property
    def session(self) -> int:
        """The current session nonce (open or being opened)."""
        return self._session

    @property
    def session_open(self) -> bool:
        return self._open

    def _start_session(self, challenge: int, send: bool = True) -> None:
        """A new session: fresh nonce and counters; SESSION_OPEN sent now
        (with the bridge's challenge once one is known)."""
        if hasattr(self, "tracker"):
            self._fold(self.tracker)
        n = 0
        while not n:
            n = int(self._nonce()) & 0xFFFFFFFFFFFFFFFF
        self._session = n
        self._session_bytes = n.to_bytes(8, "little")   # compared with the raw header: no decoding
        self._open = False
        self._last_accept_ms = getattr(self, "_now_ms", 0)
        self.tx_seq = 0
        self._sends_encoded.clear()   # sends_ahead's datagrams are the old session's
        self.tracker = SeqTracker()
        self._corrupt, self._excused = set(), set()
        self._challenge = challenge
        self._challenge_echo = -1      # highest seq of ours a challenge has echoed (replays are older)
        if send:
            self._send_open()

    def _fold(self, t: SeqTracker) -> None:
        d = self._done
        for k in ("accepted", "duplicates", "stale", "reordered", "far", "lost"):
            setattr(d, k, getattr(d, k) + getattr(t, k))

    def _send_open(self) -> None:
        self._send(MsgType.SESSION_OPEN, self._challenge)
        self.tx_session_opens += 1

    def _on_challenge(self, challenge: int, echo: int) -> bool:
        """A SESSION_STATE challenge for this session: fresh (it echoes a
        datagram of ours newer than any challenge before) -> open (or reopen:
        the bridge lost our session, e.g. it rebooted) with it."""
        if not self._challenge_echo < echo < self.tx_seq:
            self.stale_challenges += 1
            return False
        self.challenges += 1
        if self._open:
            self._start_session(challenge)   # a new session: the bridge's counters restarted
        else:
            self._challenge, self._challenge_echo = challenge, echo
            self._send_open()
        return True

    def _opened(self) -> None:
        self._open = True
        self.sessions_opened += 1
        while self._queue:
            t, values = self._queue.popleft()
            self._send(t, *values)

    # ---- time: heartbeats and SESSION_OPEN retries
    def next_due_ms(self) -> int:
        """The next host tick at which the link sends on its own (a
        heartbeat, or a SESSION_OPEN retry while the session is not open)."""
        return self._next_due

    def service(self, t_ms: int) -> None:
        """Call at the start of host tick t_ms (before polling): sends what
        is due (every heartbeat_ms ticks, on a fixed grid)."""
        self._now_ms = t_ms
        if t_ms < self._next_due:
            return
        if self._open:
            ack = self.tof_ack
            self._send(_HEARTBEAT, 0 if ack is None else ack & 0xFFFF, 0 if ack is None else protocol.HEARTBEAT_ACK_VALID)
            self.tx_heartbeats += 1
        else:
            self._send_open()
        self._next_due = (t_ms // self.heartbeat_ms + 1) * self.heartbeat_ms

    def sends_known(self, n: int) -> bool:
        """The link's next n sends are heartbeats or spikes whose bytes are
        known now (sends_ahead), given nothing arrives: the session is open,
        no tap watches, and no session renewal comes first."""
        return self._open and self.tap is None and self.tx_seq + n + 1 < SESSION_SEQ_LIMIT

    def sends_ahead(self, before_ms: int, spikes=(), limit: int = 8) -> list[tuple[int, bytes]]:
        """The datagrams this link will send at ticks < before_ms when
        nothing arrives before them (the acknowledged ToF and the session
        stay): its heartbeats (service()) and a SPIKE at each tick of
        `spikes` (send_spike(), the host's predicted output spikes; of neuron
        0, or of an OutputSpike's neuron),
        as (tick, datagram) in send order (a tick's heartbeat before its
        spike), at most `limit`; nothing changes. Empty unless
        sends_known(limit). The lockstep emulator's kernel sends them
        (tools/rtod_tools/cosim.py) and the host's ticks then send the same
        bytes into its transport, which knows them sent."""
        T = self._next_due
        if (T >= before_ms and not (spikes and spikes[0] < before_ms)) or not self.sends_known(limit):
            return []   # most robot runs end before the host's next send
        hb = self.heartbeat_ms
        ticks = []
        while T < before_ms and len(ticks) < limit:
            ticks.append((T, 0, 0))
            T = (T // hb + 1) * hb
        ticks += [(int(S), 1, getattr(S, "neuron", 0)) for S in spikes if S < before_ms]
        ticks.sort()
        del ticks[limit:]
        out: list[tuple[int, bytes]] = []
        seq = self.tx_seq
        ack = self.tof_ack
        beat = protocol.pack_payload(MsgType.CMD_HEARTBEAT, 0 if ack is None else ack & 0xFFFF,
                                     0 if ack is None else protocol.HEARTBEAT_ACK_VALID)
        cache = self._sends_encoded
        for T, kind, neuron in ticks:
            mtype, payload = ((_HEARTBEAT, beat) if kind == 0 else
                              (_SPIKE, _PAYLOAD_STRUCTS[_SPIKE].pack(T & 0xFFFFFFFF, neuron & 0xFF)))
            # most robot runs stop before these sends: the next run asks for the same bytes
            e = cache.get(seq)
            if e is not None and e[0] == mtype and e[1] == payload:
                data = e[2]
            else:
                if len(cache) >= SENDS_CACHE_MAX:
                    self._prune_sends()
                data = protocol.encode_datagram(mtype, seq, payload, self._session, self.key)
                cache[seq] = (mtype, payload, data)
            out.append((T, data))
            seq += 1
        return out

    def _prune_sends(self) -> None:
        """sends_ahead's cache, full: the datagrams sent already (an older
        SEQ) go; the ones still ahead stay (the next robot run asks for them
        again), unless they alone fill it."""
        cache, tx = self._sends_encoded, self.tx_seq
        for seq in [seq for seq in cache if seq < tx]:
            del cache[seq]
        if len(cache) >= SENDS_CACHE_MAX:
            cache.clear()

    def record_only_rule(self) -> tuple[list[int], int, int] | None:
        """When a datagram from the robot sends nothing on receipt, given
        that the session stays (sends_known): its type is RECORD_ONLY and its
        SEQ is 1 .. span ahead of the newest accepted (no `far` verdict,
        whose resync would open a new session); (types, newest, span), or
        None before anything was accepted. A datagram that fails its CRC or
        tag is a counted drop: it sends nothing either."""
        last = self.tracker.last
        if last is None or not self._open:
            return None
        return list(_RECORD_ONLY_CODES), last, protocol.SEQ_JUMP_MAX

    def adopt_followed(self, r: dict) -> None:
        """The link's state after host ticks that the lockstep emulator's
        kernel ran for it (HostBeats.follow + track: emu/kernel/host_beats.h;
        `r` its host_report(), tools/rtod_tools/cosim.py `_adopt_host`), as
        if service(), receive() and send_spike() had run them here: what it
        received (rx_datagrams, old_session, the `tagged` drops, its
        tracker's window and counts, accepted and by_type, the robot heard,
        the newest ToF acknowledged, the last status / hello / identity
        message of each type) and what it sent (the SEQ, the heartbeats and
        SPIKEs and their counters, the next heartbeat's tick), and its clock.
        The kernel follows only an open, untagged session with no tap and
        none of _handle's corrupt-arrival bookkeeping pending (a receipt it
        cannot keep exactly makes the run replay the ticks instead)."""
        self.rx_datagrams += r["rx"]
        self.old_session += r["old_session"]
        self.auth["tagged"] += r["tagged"]
        tr = self.tracker
        tr.first, tr.last, tr.window, acc, dup, stale, reo, far, lost = r["tracker"]
        tr.accepted += acc
        tr.duplicates += dup
        tr.stale += stale
        tr.reordered += reo
        tr.far += far
        tr.lost += lost
        if r["last_accept"] >= 0:
            self._last_accept_ms = r["last_accept"]
        if r["heard"] >= 0:
            self._heard_ms = r["heard"]
        self.accepted += r["accepted"]
        by_type = self.by_type
        for code, n in r["by_type"]:
            name = _TYPE_NAMES[code]
            by_type[name] = by_type.get(name, 0) + n
        self.tof_ack = r["tof_ack"]
        for code, payload in r["last_payload"].items():
            last = _LAST_OF_TYPE.get(code)
            if last is not None:
                setattr(self, last, protocol.unpack_payload(code, payload))
        beats, spikes, no_peer = r["beats"], r["spikes_sent"], r["no_peer"]
        self.tx_seq = r["tx_seq"]
        self.tx_datagrams += beats + spikes
        self.tx_heartbeats += beats
        self.tx_spikes += spikes - no_peer
        self.tx_no_peer += no_peer
        self._next_due = r["next_due"]
        if r["last_clock"] >= 0:
            self._now_ms = r["last_clock"]

    def followable(self) -> bool:
        """Nothing of _handle's corrupt-arrival bookkeeping is pending (no
        corrupted datagram's SEQ noted, no gap excused): the state
        adopt_followed sets is all the receive path holds."""
        return not self._corrupt and not self._excused

    # ---- receive
    def _from_robot(self, src: Addr) -> bool:
        if src[0] != self.robot[0]:
            return False
        return self.accept_any_port or src[1] == self.robot[1]

    def handle(self, data: bytes, src: Addr) -> Received | None:
        """Process one datagram; returns the accepted message or None (dropped,
        counted, or a session message handled here)."""
        msg, verdict = self._handle(data, src)
        if self.tap is not None:
            self.tap("rx", data, src, verdict)
        return None if msg is None else Received(*msg)

    def _handle(self, data: bytes, src: Addr) -> tuple[tuple | None, str]:
        """One datagram through the checks (the module docstring's order):
        ((type, seq, values, src) of an accepted message, or None; the verdict)."""
        self.rx_datagrams += 1
        try:
            ip, port = src[0], src[1]
        except Exception:  # noqa: BLE001 - a transport handing us junk must not crash us
            self.foreign += 1
            return None, "foreign"
        robot = self.robot
        if ip != robot[0] or not (self.accept_any_port or port == robot[1]):
            self.foreign += 1
            return None, "foreign"
        # cheap checks on the raw bytes first (no copy, no CRC, no HMAC): a
        # flood from the robot's address costs little per datagram
        try:
            n = len(data)
            reason = self._header_reason(data, n)
        except Exception:  # noqa: BLE001 - never raise on bad input
            reason = "short"
        if reason is not None:
            self.malformed[reason] += 1
            return None, reason
        if data[5:13] != self._session_bytes:
            self.old_session += 1
            return None, "old_session"
        # then the CRC and the tag, inline (no exception on the flood path)
        if type(data) is not bytes:
            data = bytes(data)
        if _crc_hqx(data[:-2], 0xFFFF) != data[-2] | data[-1] << 8:   # protocol.crc16, on bytes
            self.malformed["crc"] += 1
            self._arrived_corrupt(_U32_AT(data, 13)[0])
            return None, "crc"
        tagged = data[4] & _FLAG_AUTH
        end = n - 2 - (_TAG_LEN if tagged else 0)
        if self.key:
            if not tagged:
                self.auth["unauthenticated"] += 1
                return None, "unauthenticated"
            if not hmac.compare_digest(protocol.datagram_tag(self.key, data[:end]), data[end:n - 2]):
                self.auth["bad_tag"] += 1
                return None, "bad_tag"
        elif tagged:
            self.auth["tagged"] += 1     # the robot has a key, this host has none
            return None, "tagged"
        t = data[3]
        seq = _U32_AT(data, 13)[0]
        payload = data[_HEADER_LEN:end]
        if t == _SESSION_STATE and end - _HEADER_LEN == 13 and data[_HEADER_LEN] == _CHALLENGE:
            _, challenge, echo = protocol.unpack_payload(t, payload)
            return None, "challenge" if self._on_challenge(challenge, echo) else "stale_challenge"
        tracker = self.tracker
        prev = tracker.last
        verdict = tracker.check(seq)
        if verdict is _NEW:
            if prev is not None and self._corrupt:
                self._excuse_gap(prev, seq)
        elif verdict is _REORDERED:
            if seq in self._excused:
                # a clean copy of a datagram that arrived corrupted (a duplicate):
                # the tracker takes it off `lost`, which already had it off
                self._excused.discard(seq)
                tracker.lost += 1
        else:
            if verdict is _FAR:
                self._maybe_resync()
            return None, _DROP_VERDICTS[verdict]
        self._last_accept_ms = self._now_ms
        if not self._open:
            self._opened()   # only the bridge answers in our session: it is open there
        try:
            values = protocol.unpack_payload(t, payload)
        except ProtocolError as e:
            self.malformed[e.reason] += 1
            return None, e.reason
        if t not in FROM_ROBOT:
            self.malformed["wrong_direction"] += 1
            return None, "wrong_direction"
        self.accepted += 1
        self._heard_ms = self._now_ms
        name = _TYPE_NAMES[t]
        by_type = self.by_type
        by_type[name] = by_type.get(name, 0) + 1
        if t == _SESSION_STATE:
            return None, "session"
        if t in _TOF_TYPES:
            if verdict is _NEW:
                self.tof_ack = values[1]   # the newest ToF heard: the next heartbeat acknowledges it
        else:
            last = _LAST_OF_TYPE.get(t)   # status, hello, identity: the last of each kept
            if last is not None:
                setattr(self, last, values)
        return (protocol.MSG_TYPES[t], seq, values, src), "accepted" if verdict is _NEW else "reordered"

    def _arrived_corrupt(self, seq: int) -> None:
        """A datagram of this session failed its CRC: it arrived, corrupted.
        Its SEQ (unverified, from the raw header) is noted when just ahead of
        the window, so the gap it leaves is not counted `lost` as well (a
        corruption counts once, as `crc`)."""
        last = self.tracker.last
        if last is not None and 1 <= ((seq - last) & 0xFFFFFFFF) <= protocol.SEQ_JUMP_MAX:
            self._corrupt.add(seq & 0xFFFFFFFF)
            if len(self._corrupt) > 2 * protocol.SEQ_WINDOW:
                self._corrupt.clear()

    def _excuse_gap(self, prev: int, seq: int) -> None:
        """A new datagram left a gap prev+1 .. seq-1: the corrupted arrivals in
        it are not lost."""
        d = (seq - prev) & 0xFFFFFFFF
        for r in list(self._corrupt):
            k = (r - prev) & 0xFFFFFFFF
            if 1 <= k < d:
                self.tracker.lost -= 1
                self.corrupt_in_gaps += 1
                self._excused.add(r)
            if k < d or k >= 0x80000000:
                self._corrupt.discard(r)   # filled or passed
        if len(self._excused) > 2 * protocol.SEQ_WINDOW:
            self._excused.clear()

    @staticmethod
    def _header_reason(data, n: int) -> str | None:
        """The structural checks of protocol.decode_datagram that need no
        checksum, on the raw bytes, in its order; None when they pass."""
        if n < protocol.DGRAM_OVERHEAD:
            return "short"
        if data[0] != 0x52 or data[1] != 0x54:
            return "magic"
        if data[2] != protocol.VERSION:
            return "version"
        flags = data[4]
        if flags & ~protocol.FLAG_AUTH & 0xFF:
            return "flags"
        lo = protocol.DGRAM_OVERHEAD + (protocol.TAG_LEN if flags & protocol.FLAG_AUTH else 0)
        if n < lo:
            return "short"
        if n > lo + protocol.MAX_PAYLOAD:
            return "too_long"
        return None

    def _maybe_resync(self) -> None:
        """Everything of this session far ahead for SEQ_RESYNC_MS (a gap
        the window cannot span): a new session. One spoofed datagram cannot
        do it while the robot's genuine datagrams are being accepted."""
        if self._now_ms - self._last_accept_ms < protocol.SEQ_RESYNC_MS:
            return
        self.resyncs += 1
        self._start_session(challenge=0)

    def poll(self, max_datagrams: int | None = None, budget_ns: int | None = None,
             clock: Callable[[], int] = time.perf_counter_ns) -> list[Received]:
        """Drain the transport: at most `max_datagrams`, and stopping once
        `budget_ns` of `clock` time has gone (checked every POLL_CHECK_EVERY
        datagrams; a budget of 0 still takes that many), so a flood cannot
        hold a tick; the rest waits in the socket. Accepted messages in
        arrival order."""
        return [Received(*m) for m in self.receive(max_datagrams, budget_ns, clock)]

    def receive(self, max_datagrams: int | None = None, budget_ns: int | None = None,
                clock: Callable[[], int] = time.perf_counter_ns) -> list[tuple[MsgType, int, tuple, Addr]]:
        """poll(), the accepted messages as plain (type, seq, values, src)
        tuples (Received's fields): what HostStack's tick reads, on the
        lockstep emulator's hot path, without an object per message."""
        out: list[tuple] = []
        n = 0
        deadline = None if budget_ns is None else clock() + budget_ns
        recv = self.transport.recv_nowait
        while max_datagrams is None or n < max_datagrams:
            item = recv()
            if item is None:
                break
            n += 1
            data, src = item[0], item[1]
            msg, verdict = self._handle(data, src)
            if self.tap is not None:
                self.tap("rx", data, src, verdict)
            if msg is not None:
                out.append(msg)
            if deadline is not None and not n % POLL_CHECK_EVERY and clock() >= deadline:
                self.poll_cut += 1
                break
        return out

    # ---- send
    def _send(self, msg_type: MsgType, *values) -> None:
        payload = _PAYLOAD_STRUCTS[msg_type].pack(*values)   # protocol.pack_payload (a type of ours)
        seq = self.tx_seq
        e = self._sends_encoded.get(seq)   # sends_ahead's encoding of this very datagram?
        if e is not None and e[0] == msg_type and e[1] == payload:
            data = e[2]
        else:
            data = protocol.encode_datagram(msg_type, seq, payload, self._session, self.key)
        self.transport.send(data, self.robot)
        if self.tap is not None:
            self.tap("tx", data, self.robot, "sent")
        self.tx_seq = seq = seq + 1
        self.tx_datagrams += 1
        if seq >= SESSION_SEQ_LIMIT:
            self._start_session(self._challenge)   # never let a session's sequence wrap

    def _command(self, msg_type: MsgType, *values) -> None:
        """A command now, or when the session opens (queued until then)."""
        if self._open:
            self._send(msg_type, *values)
        elif len(self._queue) < COMMAND_QUEUE_MAX:
            self._queue.append((msg_type, values))
        else:
            self.commands_dropped += 1
            return
        self.tx_commands += 1

    def send_spike(self, t_ms: int, neuron: int = 0) -> None:
        if not self._open:
            self.spikes_no_session += 1   # the bridge would drop it: no session of ours there yet
            return
        self._send(_SPIKE, int(t_ms) & 0xFFFFFFFF, int(neuron) & 0xFF)
        if self.peer_silent_ms() >= PEER_SILENCE_MS:
            self.tx_no_peer += 1   # sent into a session nobody answers in: the robot may be gone
        else:
            self.tx_spikes += 1

    def peer_silent_ms(self) -> int:
        """Host ticks since the robot was last heard (since the start if never)."""
        return self._now_ms - (self._heard_ms if self._heard_ms is not None else 0)

    def send_synth(self, mode: int, a: int = 0, b: int = 0, step: int = 0) -> None:
        """CMD_SYNTH (test builds of the Romeo only; a production build
        ignores it). mode: protocol.SynthMode."""
        for name, v in (("a", a), ("b", b), ("step", step)):
            if not 0 <= int(v) <= 0xFFFF:
                raise ValueError(f"CMD_SYNTH {name}={v} out of u16 range")
        self._command(MsgType.CMD_SYNTH, int(protocol.SynthMode(mode)), int(a), int(b), int(step))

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
        self._command(MsgType.CMD_HELLO)

    def send_reset(self) -> None:
        """CMD_RESET (every build): the Romeo goes back to its boot state
        (answers TLM_HELLO and a ROMEO_STATUS of zeros), then the bridge
        closes this session and starts its counters from zero; the link
        opens a new session on the bridge's challenge (docs/protocol.md)."""
        self._command(MsgType.CMD_RESET)

    def send_telemetry(self, mask: int) -> None:
        """CMD_TELEMETRY mask (protocol.TLM_* bits; test builds only)."""
        if not 0 <= int(mask) <= 0xFF:
            raise ValueError(f"telemetry mask {mask} out of u8 range")
        self._command(MsgType.CMD_TELEMETRY, int(mask))

    # ---- counters
    def counters(self) -> dict:
        t = SeqTracker()
        for tr in (self._done, self.tracker):
            for k in ("accepted", "duplicates", "stale", "reordered", "far", "lost"):
                setattr(t, k, getattr(t, k) + getattr(tr, k))
        auth = sum(self.auth.values())
        c = {
            "rx_datagrams": self.rx_datagrams,
            "accepted": self.accepted,
            "foreign": self.foreign,
            "duplicate": t.duplicates,
            "stale": t.stale,
            "far": t.far,
            "reordered": t.reordered,
            "lost": t.lost,
            "old_session": self.old_session,
            "stale_challenge": self.stale_challenges,
            "auth": dict(self.auth),
            "malformed": dict(self.malformed),
            "dropped": (self.foreign + t.duplicates + t.stale + t.far + sum(self.malformed.values()) + auth
                        + self.old_session + self.stale_challenges),
            "by_type": dict(self.by_type),
            "session_open": self._open,
            "sessions_opened": self.sessions_opened,
            "resyncs": self.resyncs,
            "corrupt_in_gaps": self.corrupt_in_gaps,
            "challenges": self.challenges,
            "tx_datagrams": self.tx_datagrams,
            "tx_spikes": self.tx_spikes,
            "tx_commands": self.tx_commands,
            "tx_heartbeats": self.tx_heartbeats,
            "tx_session_opens": self.tx_session_opens,
            "spikes_no_session": self.spikes_no_session,
            "tx_no_peer": self.tx_no_peer,
            "commands_dropped": self.commands_dropped,
            "poll_cut": self.poll_cut,
        }
        for name in ("send_errors", "recv_errors"):
            v = getattr(self.transport, name, None)
            if isinstance(v, int):
                c[name] = v
        return c

    def close(self) -> None:
        self.transport.close()
