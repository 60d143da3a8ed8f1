"""Shared helpers of the emulator tests.

pytest runs with --import-mode=importlib, so test modules cannot import a
helper module: the firmware-test helpers live here and reach the tests
through the ``fw`` fixture (``def test_x(fw): b = fw.romeo()``).

Everything is virtual time in integer nanoseconds.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable

import pytest

from rtod_emu.board import KIND_LEVEL, Board
from rtod_link import protocol as P

MS = 1_000_000
US = 1_000

# 38400 8N1: 10 bit-times per byte, rounded to the nanosecond (260.4 us)
LINK_BAUD = 38400
LINK_BYTE_NS = round(10 * 1_000_000_000 / LINK_BAUD)  # 260_417


def _board(image: str) -> Board:
    # no skip when the native module is missing: after `make setup` it must
    # exist, and NativeModuleMissing names the build command
    return Board(image)


# ------------------------------------------------------------------ Romeo
class Romeo:
    """Pins and constants of firmware/romeo_ble/config.h."""

    TRIG, ECHO, SPIKE = 8, 9, 2
    M1_DIR, M2_DIR, M1_PWM, M2_PWM = 4, 7, 5, 6
    PORT = 0
    PING_PERIOD_US = 60_000
    TRIG_HIGH_US = 10
    PULSEIN_TIMEOUT_US = 8_000
    TOF_MAX_US = 5883
    MAX_HITS = 4
    MAX_ERROR_US = 120
    TURN_TIMEOUT_MS = 500
    FORWARD_PWM = TURN_PWM = 150
    SPIKE_RING_SIZE = 8


_T0_START: list[int] = []


def timer0_start_ns() -> int:
    """When timer0 starts counting on a Romeo (init() in the AVR core's main,
    after the C runtime: the core's `timer0_start` cost, emu/core/timing.cpp)."""
    if not _T0_START:
        _T0_START.append(int(_board("romeo_ble").get_costs()["timer0_start"]))
    return _T0_START[0]


def avr_millis(t_ns: int) -> int:
    """millis() of the AVR core at t_ns (timer0 overflow every 1024 us from
    its start; the overflow ISR adds 1 ms, and 1 more per 1000 us of the
    24 us remainders)."""
    d = t_ns - timer0_start_ns()
    return 0 if d < 0 else (d // 1_024_000) * 1024 // 1000


def avr_micros(t_ns: int) -> int:
    """micros() of the AVR core at t_ns (4 us timer0 tick from its start)."""
    d = t_ns - timer0_start_ns()
    return 0 if d < 0 else (d // 4000) * 4


# the AVR's pulseIn counts loop iterations, so time in interrupt handlers
# during a pulse is not counted (the timer0 overflow every 1.024 ms, the UART
# ISRs), and it reads 1 us more than it counted (emu/core/timing.cpp). Tests
# of the firmware's logic on readings (maxHits, TOF_MAX) take these costs so
# that a reading is the echo width to the microsecond; the calibrated
# readings are tested on their own and against the ELF (rtod conformance).
EXACT_PULSE_COSTS = {"timer0_isr": 0, "uart_rx_isr": 0, "uart_tx_isr": 0, "pulse_in_offset": 0}


NO_ECHO = None  # ECHO never rises
STUCK = "stuck"  # ECHO rises and stays HIGH 38 ms (the module's no-echo timeout)
STUCK_NS = 38 * MS


class Sonar:
    """Scripted HC-SR04 wired to a Romeo board.

    ``run_until`` watches TRIG: run_until returns when TRIG changes; at each
    falling edge of the trigger the next scripted reading is played on ECHO:
    ECHO HIGH ``echo_delay_us`` after the fall, for ``reading`` us (an int),
    or never (``NO_ECHO``), or for 38 ms (``STUCK``). Once the script is
    exhausted every ping gets ``after``.
    """

    def __init__(self, board: Board, readings: Iterable = (), *, echo_delay_us: int = 460,
                 after=NO_ECHO, on_fall: Callable[[int, int], None] | None = None):
        self.b = board
        self.script = list(readings)
        self.after = after
        self.echo_delay_ns = echo_delay_us * US
        self.on_fall = on_fall
        self.rises: list[int] = []
        self.falls: list[int] = []
        self.echoes: list[tuple[int, int] | None] = []  # (rise, fall) per ping
        board.set_watch(Romeo.TRIG, True)

    def reading(self, i: int):
        return self.script[i] if i < len(self.script) else self.after

    def run_until(self, t_ns: int) -> None:
        b = self.b
        while True:
            hb = getattr(b, "_heartbeats", None)   # inject_heartbeats: each sent when due, with a fresh ack
            stop = t_ns if hb is None else min(t_ns, hb.pump(b.now_ns))
            if not b.run_until(stop):
                if stop >= t_ns:
                    break
                continue
            now = b.now_ns
            if b.pin_state(Romeo.TRIG).out_level:
                self.rises.append(now)
                continue
            self.falls.append(now)
            i = len(self.falls) - 1
            r = self.reading(i)
            rise = now + self.echo_delay_ns
            if r is NO_ECHO:
                self.echoes.append(None)
            else:
                width = STUCK_NS if r == STUCK else int(r) * US
                b.drive_pulse(Romeo.ECHO, rise, width)
                self.echoes.append((rise, rise + width))
            if self.on_fall:
                self.on_fall(i, now)

    def run_for(self, dt_ns: int) -> None:
        self.run_until(self.b.now_ns + dt_ns)


# ------------------------------------------------------------------ UART
class UartRx:
    """Frames a board wrote to one of its UARTs, decoded with FrameDecoder.

    ``take()`` returns [(t_ns of the frame's last stop bit, Message)] of the
    bytes sent since the last call (bytes committed to the line after now
    included).
    """

    def __init__(self, board: Board, port: int):
        self.b = board
        self.port = port
        # every reader of one board's port sees every frame (the heartbeat
        # pump reads the ToFs too): one decoder per port, a queue per reader
        hubs = board.__dict__.setdefault("_tx_hubs", {})
        self.hub = hubs.setdefault(port, {"dec": P.FrameDecoder(), "readers": [], "log": []})
        self.queue: list = list(self.hub["log"])   # what was read before this reader came
        self.hub["readers"].append(self.queue)

    def take(self) -> list[tuple[int, P.Message]]:
        for t, byte in self.b.uart_take_tx(self.port):
            for m in self.hub["dec"].feed(bytes([byte])):
                self.hub["log"].append((t, m))
                for q in self.hub["readers"]:
                    q.append((t, m))
        out, self.queue[:] = list(self.queue), []
        return out


def inject_bytes(board: Board, port: int, t0_ns: int, data: bytes, byte_ns: int = LINK_BYTE_NS) -> int:
    """Bytes back to back on the line: the first stop bit ends at t0_ns.
    Returns the instant the last byte's stop bit ends."""
    board.uart_inject(port, [(t0_ns + i * byte_ns, b) for i, b in enumerate(data)])
    return t0_ns + (len(data) - 1) * byte_ns


HEARTBEAT_NS = 100_000_000   # the host's CMD_HEARTBEAT period (protocol.HEARTBEAT_MS)


class _Heartbeats:
    """The host's heartbeats as the bridge forwards them, each acknowledging
    the newest ToF the Romeo had sent before it (a host on a perfect link):
    injected when due by Sonar.run_until (pump), so the ack is fresh."""

    def __init__(self, board: Board, port: int):
        self.b = board
        self.port = port
        self.due: list[tuple[int, int]] = []   # (t_ns, seq)
        self.rx = UartRx(board, 0)
        self.ack: int | None = None

    def pump(self, now_ns: int) -> int:
        """Inject the heartbeats due before now + 1 ms; the instant to stop
        at for the next one."""
        for t, m in self.rx.take():
            if m.type == P.MsgType.TOF:
                self.ack = m.fields()[1]
        while self.due and self.due[0][0] <= now_ns + 1_000_000:
            t, seq = self.due.pop(0)
            ack = self.ack
            payload = P.pack_payload(P.MsgType.CMD_HEARTBEAT, 0 if ack is None else ack,
                                     0 if ack is None else P.HEARTBEAT_ACK_VALID)
            inject_bytes(self.b, self.port, max(t, now_ns + LINK_BYTE_NS),
                         P.encode_frame(P.MsgType.CMD_HEARTBEAT, seq & 0xFF, payload))
        return self.due[0][0] - 1_000_000 if self.due else 2 ** 62


def inject_heartbeats(board: Board, port: int, t0_ns: int, t1_ns: int, seq0: int = 0) -> int:
    """CMD_HEARTBEAT frames every 100 ms from t0_ns up to t1_ns, as the
    bridge forwards the host's heartbeats (the Romeo's fail-safe stops the
    motors after HOST_SILENCE_STOP_MS without one, or when its ToFs go
    unacknowledged that long): each acknowledges the newest ToF sent before
    it, injected when due by Sonar.run_until. Returns the next SEQ."""
    hb = board.__dict__.get("_heartbeats")
    if hb is None:
        hb = board._heartbeats = _Heartbeats(board, port)
    seq = seq0
    for t in range(t0_ns, t1_ns, HEARTBEAT_NS):
        hb.due.append((t, seq))
        seq += 1
    hb.due.sort()
    return seq


def levels(events, pin: int) -> list[tuple[int, int]]:
    return [(e.t_ns, e.value) for e in events if e.pin == pin and e.kind == KIND_LEVEL]


def pulses(events, pin: int) -> list[tuple[int, int]]:
    """(rise, fall) of each HIGH pulse on an output pin."""
    out, rise = [], None
    for t, v in levels(events, pin):
        if v and rise is None:
            rise = t
        elif not v and rise is not None:
            out.append((rise, t))
            rise = None
    return out


# --------------------------------------------------------------- HUZZAH32
class Huzzah:
    """Pins, ports and constants of firmware/huzzah32/config.h."""

    SPIKE = 27
    LINK_PORT = 2
    CONSOLE_PORT = 0
    CONSOLE_BAUD = 115200
    LISTEN = 8888
    HOST_IP = "192.168.4.2"
    HOST_PORT = 8889
    SELF_IP = "192.168.4.1"
    PULSE_WIDTH_US = 50
    PULSE_GAP_US = 50
    UART_TIMEOUT_MS = 10
    STATUS_PERIOD_MS = 5000


@dataclass
class Console:
    """Lines of the HUZZAH32's USB console (port 0), parsed as README.md says."""

    b: Board
    _buf: bytes = b""
    lines: list[tuple[str, dict]] = field(default_factory=list)

    def poll(self) -> list[tuple[str, dict]]:
        self._buf += self.b.uart_take_tx_bytes(Huzzah.CONSOLE_PORT)
        new = []
        while b"\r\n" in self._buf:
            raw, self._buf = self._buf.split(b"\r\n", 1)
            tag, *rest = raw.decode().strip().split()
            new.append((tag, dict(kv.split("=", 1) for kv in rest)))
        self.lines.extend(new)
        return new

    def events(self, ev: str | None = None) -> list[dict]:
        self.poll()
        return [f for tag, f in self.lines if tag == "EVENT" and (ev is None or f["ev"] == ev)]

    def status(self) -> list[dict]:
        self.poll()
        return [f for tag, f in self.lines if tag == "STATUS"]


# The host session the firmware tests open with the bridge (huzzah()): its
# nonce, and the host SEQ the tests' datagram number 0 maps to (the two
# SESSION_OPENs of the handshake were SEQ 0 and 1).
SESSION = 0x5E55_1017_0000_0001
HOST_SEQ0 = 2


def host_dgram(msg_type: int, seq: int, *values, payload: bytes | None = None, session: int = SESSION,
               key: bytes | None = None) -> bytes:
    """A host datagram of the tests' session: `seq` counts from the first
    datagram after the handshake (0 = host SEQ HOST_SEQ0)."""
    if payload is None:
        payload = P.pack_payload(msg_type, *values) if values else b""
    return P.encode_datagram(msg_type, seq + HOST_SEQ0, payload, session, key)


def spike_dgram(seq: int, t_ms: int = 0, neuron: int = 0) -> bytes:
    return host_dgram(P.MsgType.SPIKE, seq, t_ms, neuron)


def open_session(b: Board, t_ns: int, session: int = SESSION, key: bytes | None = None) -> int:
    """The host's side of the handshake (docs/protocol.md, "Sessions") at
    t_ns: SESSION_OPEN(0) -> the bridge's challenge -> SESSION_OPEN(challenge)
    -> ACCEPTED (the bridge's SEQ 0). Takes the bridge's answers out of its
    UDP output; returns the time reached."""
    b.udp_inject(t_ns, Huzzah.HOST_IP, Huzzah.HOST_PORT, Huzzah.LISTEN,
                 P.encode_datagram(P.MsgType.SESSION_OPEN, 0, P.pack_payload(P.MsgType.SESSION_OPEN, 0), session, key))
    b.run_until(t_ns + MS)
    (ch,) = [P.decode_datagram(d.payload, key) for d in b.udp_take_tx()]
    state, challenge, echo = ch.fields()
    assert (ch.type, ch.session, state, echo) == (P.MsgType.SESSION_STATE, session, P.SessionState.CHALLENGE, 0)
    b.udp_inject(t_ns + MS, Huzzah.HOST_IP, Huzzah.HOST_PORT, Huzzah.LISTEN,
                 P.encode_datagram(P.MsgType.SESSION_OPEN, 1, P.pack_payload(P.MsgType.SESSION_OPEN, challenge),
                                   session, key))
    b.run_until(t_ns + 2 * MS)
    (ok,) = [P.decode_datagram(d.payload, key) for d in b.udp_take_tx()]
    assert (ok.type, ok.seq, ok.fields()[0]) == (P.MsgType.SESSION_STATE, 0, P.SessionState.ACCEPTED)
    return t_ns + 2 * MS


def huzzah(boot_ms: int = 5, session: bool = True, image: str = "huzzah32", key: bytes | None = None) -> Board:
    """A HUZZAH32 with its WiFi link up, run `boot_ms` so setup() is done,
    then (session=True) with the tests' host session open (SESSION): its
    datagrams to the host start at SEQ 1."""
    b = _board(image)
    b.wifi_set_link(True)
    b.run_until(boot_ms * MS)
    if session:
        open_session(b, boot_ms * MS, key=key)
    return b


def from_host(b: Board, t_ns: int, data: bytes, ip: str = Huzzah.HOST_IP, port: int = Huzzah.HOST_PORT) -> None:
    b.udp_inject(t_ns, ip, port, Huzzah.LISTEN, data)


def datagrams(b: Board) -> list[tuple[int, P.Message, object]]:
    """(t_ns, decoded Message, raw Datagram) of what the board sent."""
    return [(d.t_ns, P.decode_datagram(d.payload), d) for d in b.udp_take_tx()]


class FW:
    """Namespace handed to the firmware tests by the ``fw`` fixture."""

    MS, US = MS, US
    LINK_BYTE_NS = LINK_BYTE_NS
    P = P
    Romeo = Romeo
    Huzzah = Huzzah
    Sonar = Sonar
    UartRx = UartRx
    Console = Console
    NO_ECHO, STUCK, STUCK_NS = NO_ECHO, STUCK, STUCK_NS
    avr_millis = staticmethod(avr_millis)
    avr_micros = staticmethod(avr_micros)
    timer0_start_ns = staticmethod(timer0_start_ns)
    EXACT_PULSE_COSTS = EXACT_PULSE_COSTS
    inject_bytes = staticmethod(inject_bytes)
    inject_heartbeats = staticmethod(inject_heartbeats)
    levels = staticmethod(levels)
    pulses = staticmethod(pulses)
    host_dgram = staticmethod(host_dgram)
    spike_dgram = staticmethod(spike_dgram)
    huzzah = staticmethod(huzzah)
    open_session = staticmethod(open_session)
    SESSION, HOST_SEQ0 = SESSION, HOST_SEQ0
    from_host = staticmethod(from_host)
    datagrams = staticmethod(datagrams)

    @staticmethod
    def board(image: str) -> Board:
        return _board(image)

    @staticmethod
    def romeo(image: str = "romeo_ble", boot_ms: int = 0, exact_pulse: bool = False) -> Board:
        """A Romeo board; exact_pulse: pulseIn reads the echo width exactly
        (EXACT_PULSE_COSTS)."""
        b = _board(image)
        if exact_pulse:
            b.set_costs(EXACT_PULSE_COSTS)
        if boot_ms:
            b.run_until(boot_ms * MS)
        return b


@pytest.fixture
def fw():
    return FW


# ------------------------------------------------------- core probe sketch
CORE_PROBE_A0 = {"core_probe": 14, "core_probe32": 26}


@pytest.fixture
def probe(request):
    """probe(mode, image=..., quiet=True, **costs) -> a fresh core_probe board
    running `mode` (the sketch reads it from A0; modes: core_probe.ino).
    quiet: every Arduino call free and one loop() pass = 1 us, so the
    arithmetic of the core tests is readable; **costs then set explicitly.
    The default image is the test module's PROBE_IMAGE (else core_probe)."""
    default_image = getattr(request.module, "PROBE_IMAGE", "core_probe")

    def make(mode, image=None, quiet=True, **costs):
        image = image or default_image
        b = Board(image)   # a missing native module fails the test (its message says how to build)
        if quiet:
            b.set_costs({k: 0 for k in b.get_costs()})
            b.set_costs(loop=1000)
        if costs:
            b.set_costs(costs)
        b.drive_analog(CORE_PROBE_A0[image], mode)
        return b
    return make
