"""One rig surface, three targets (labgrid-style): the same scenario test runs
on the lockstep emulator (`emu`), the emulated robot in real time over
loopback (`emu-rt`) or the real boards on the bench (`bench`).

What a test may use on every target:
- commands to a test-build Romeo: `synth_fixed`, `synth_triangle`,
  `synth_ramp`, `synth_off`, `telemetry(mask)`; `hello()` asks both boards
  who they are (`identity()`);
- `run_for(seconds)`: let the rig run (virtual time on `emu`, wall time
  elsewhere); `expect_console(pattern | [patterns], timeout_s, exact=,
  not_matching=)` waits for a HUZZAH32 console line, `expect_frame(type |
  [types], timeout_s, where=, not_matching=)` for a message from the robot
  (both in virtual time on `emu`); both return the match (docs/plugin.md);
- what the host saw: `tof_received()`, `injected_ms()`, `output_spikes_ms()`,
  `telemetry_records(name)` (TLM_SPIKE / TLM_MOTOR / TLM_SENT with the
  Romeo's own millis/micros), `host_counters()`, `console_lines`.
  Times are host ticks (ms) from one origin on every target: t = 0 is the
  Romeo's start (power-on on emu and emu-rt, the reset before the test on
  bench: its TLM_HELLO), `origin_ms` host ticks after the host's own start;
  what arrived before it is not shown.
Ground truth that only an emulator has (pins, traces, the arena) is under
`rig.emu` (None on other targets); tests that need it mark themselves
`emu_only`. The scenario's start commands (its `telemetry` mask and `synth`
profile) are sent by the host on every target, at the scenario's `synth.at_s`.

A recording is replayed into firmware builds and diffed by
rtod_tools.replay.replay_and_diff (docs/replay.md): the replay sits above
the rig (its bench recordings run on it), so the rig does not import it.

`attach_logs(dir)` writes, for one test: `huzzah32_console.log` (console
lines), `romeo_frames.log` (every message from the Romeo, decoded) and
`host_datagrams.log` (every datagram the host sent or received, decoded, or
why it was dropped).
"""
from __future__ import annotations

import json
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from rtod_link.protocol import MsgType, SynthMode

NS_PER_MS = 1_000_000
ROMEO_TYPES = frozenset({MsgType.TOF, MsgType.ROMEO_STATUS, MsgType.TLM_SPIKE, MsgType.TLM_MOTOR,
                         MsgType.TLM_SENT, MsgType.TLM_HELLO, MsgType.TLM_IDENT, MsgType.TLM_RAW})
IDENT_WAIT_S = 4.0


class RigError(RuntimeError):
    pass


class RigTimeout(RigError, AssertionError):
    """An expect_* that did not see what it waited for (or saw what it
    must not)."""


class Expected:
    """What an expect_* returned: `index` (which of the patterns matched,
    0 for a single one), `pattern`, `value` (the console line or the
    Received message), `match` (the re.Match of a console line, None for
    a frame or an exact match), `t_ms` (host tick, from the rig's origin).
    Indexing and .group() go to the re.Match, as before."""

    def __init__(self, index: int, pattern, value, match, t_ms: int | None):
        self.index, self.pattern, self.value, self.match, self.t_ms = index, pattern, value, match, t_ms

    def group(self, *a):
        return self.match.group(*a) if self.match is not None else self.value

    def groups(self, *a):
        return self.match.groups(*a) if self.match is not None else ()

    def __getitem__(self, k):
        return self.group(k)

    @property
    def values(self):   # a frame's payload fields
        return self.value.values

    @property
    def type(self):
        return self.value.type

    def __repr__(self) -> str:
        return f"Expected(index={self.index}, pattern={self.pattern!r}, value={self.value!r}, t_ms={self.t_ms})"


def _patterns(p) -> list:
    return list(p) if isinstance(p, (list, tuple)) else [p]


def _msg_type(t) -> MsgType:
    if isinstance(t, MsgType):
        return t
    if isinstance(t, str):
        try:
            return MsgType[t.upper()]
        except KeyError:
            raise ValueError(f"unknown message type {t!r}; known: {', '.join(m.name for m in MsgType)}") from None
    return MsgType(int(t))


class RigLogs:
    """The per-test log files (see the module docstring)."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._console = open(self.folder / "huzzah32_console.log", "w", buffering=1)
        self._frames = open(self.folder / "romeo_frames.log", "w", buffering=1)
        self._dgrams = open(self.folder / "host_datagrams.log", "w", buffering=1)
        self._lock = threading.Lock()

    def console(self, t_s: float, line: str) -> None:
        with self._lock:
            self._console.write(f"{t_s:12.6f}  {line}\n")

    def frame(self, t_ms: int, m) -> None:
        with self._lock:
            self._frames.write(f"{t_ms / 1e3:12.3f}  {m.type.name:14s} seq {m.seq:5d}  {list(m.values)}\n")

    def datagram(self, t_ms: int, direction: str, peer, data: bytes, verdict: str) -> None:
        from rtod_link import protocol

        try:
            d = protocol.decode_datagram(bytes(data))
            name = MsgType(d.type).name if d.type in MsgType._value2member_map_ else f"0x{d.type:02x}"
            what = f"{name:14s} seq {d.seq:5d} payload {d.payload.hex()}"
        except protocol.ProtocolError as e:
            what = f"undecodable ({e.reason}) {bytes(data)[:24].hex()}"
        with self._lock:
            self._dgrams.write(f"{t_ms / 1e3:12.3f}  {direction} {peer[0]}:{peer[1]}  {what}  [{verdict}]\n")

    def close(self) -> None:
        for f in (self._console, self._frames, self._dgrams):
            f.close()


class Rig:
    target = "?"
    emu = None  # LockstepRig on the emu target

    COMMAND_SPACING_S = 0.01
    _last_command_s: float | None = None
    logs: RigLogs | None = None
    # host tick of t = 0 (the module docstring); observations are shown from it
    origin_ms: int = 0

    def __init__(self):
        self.console_lines: list[str] = []
        self._console_t: list[int | None] = []   # host tick of each line (None: not known)
        self._console_cursor = 0
        self._messages: list[tuple[int, object]] = []   # (host tick, Received) from the robot
        self._frame_cursor = 0

    # ---- commands (sent by the host to the robot, as on the bench)
    def _send_command(self, method: str, *args) -> None:
        # commands closer than the network's jitter could arrive reordered,
        # and the bridge drops the older one as stale: space them out
        if self._last_command_s is not None:
            gap = self.now_s - self._last_command_s
            if gap < self.COMMAND_SPACING_S:
                self.run_for(self.COMMAND_SPACING_S - gap)
        self._command(method, *args)
        self._last_command_s = self.now_s

    def synth_fixed(self, tof_us: int) -> None:
        self._send_command("send_synth", int(SynthMode.FIXED), int(tof_us), 0, 0)

    def synth_triangle(self, a: int, b: int, step: int) -> None:
        self._send_command("send_synth", int(SynthMode.TRIANGLE), a, b, step)

    def synth_ramp(self, a: int, b: int, step: int) -> None:
        self._send_command("send_synth", int(SynthMode.RAMP), a, b, step)

    def synth_off(self) -> None:
        self._send_command("send_synth", int(SynthMode.SENSOR), 0, 0, 0)

    def telemetry(self, mask: int) -> None:
        self._send_command("send_telemetry", int(mask))

    def hello(self) -> None:
        """CMD_HELLO: both boards answer with their identity (BRIDGE_IDENT,
        TLM_IDENT)."""
        self._send_command("send_hello")

    def reset(self, timeout_s: float = 3.0) -> int:
        """CMD_RESET now (docs/protocol.md, "Reset"): both boards back to
        their boot state, checked (a fresh TLM_HELLO, a ROMEO_STATUS of
        zeros, a new session); t = 0 moves to the hello. Returns the new
        origin (host tick). Raises RigError when the state is not fresh."""
        from .bench.reset import ResetError, link_reset

        try:
            t = link_reset(self, timeout_s)
        except ResetError as e:
            raise RigError(f"reset: {e}") from None
        self.origin_ms = t
        self._frame_cursor = len(self._messages)
        self._console_cursor = len(self.console_lines)
        return t

    # ---- observation (host side)
    def _stack(self):
        raise NotImplementedError

    def tof_received(self) -> list[tuple[int, int]]:
        """[(t_ms, tof_us)]: every ToF the host accepted, t from the origin."""
        h = self._stack()
        o = self.origin_ms
        return [(t - o, v) for t, v in zip(list(h.tof_t), list(h.tof_us)) if t >= o]

    def injected_ms(self) -> list[int]:
        """Host ticks (ms from the origin) of the input spikes injected."""
        o = self.origin_ms
        return [t - o for t in list(self._stack().inj_t) if t >= o]

    def output_spikes_ms(self) -> list[int]:
        """Host ticks (ms from the origin) of the network's output spikes."""
        o = self.origin_ms
        return [t - o for t in list(self._stack().out_t) if t >= o]

    def telemetry_records(self, name: str | None = None) -> list[tuple[int, str, tuple]]:
        """[(t_ms, type name, values)] of the telemetry, status and hello
        messages, t from the origin; `name` keeps one type."""
        o = self.origin_ms
        return [(t - o, n, v) for t, n, v in list(self._stack().tlm) if t >= o and (name is None or n == name)]

    def host_counters(self) -> dict:
        return self._stack().link.counters()

    def robot_status(self) -> dict:
        """The robot's own counters as the host last heard them:
        {"bridge": BRIDGE_STATUS fields, "romeo": ROMEO_STATUS fields}
        (each None until its first status message; docs/protocol.md)."""
        s = self._stack().summary()
        return {"bridge": s.get("bridge_status"), "romeo": s.get("romeo_status")}

    @property
    def host_ms(self) -> int:
        """The host's current tick, ms from the origin."""
        return self._stack().t_ms - self.origin_ms

    def identity(self) -> dict:
        """What the boards said about themselves (after `hello()`):
        {"romeo": {"build", "proto", "firmware_id"}, "huzzah32": {...}};
        a board that has not answered is missing."""
        link = self._stack().link
        out = {}
        if link.romeo_ident:
            b, p, fid = link.romeo_ident
            out["romeo"] = {"build": "test" if b == 1 else "production", "proto": p, "firmware_id": fid}
        if link.bridge_ident:
            p, mode, fid = link.bridge_ident
            out["huzzah32"] = {"proto": p, "wifi_mode": "sta" if mode == 1 else "ap", "firmware_id": fid}
        return out

    def identify(self, timeout_s: float = IDENT_WAIT_S) -> dict:
        """Ask both boards who they are (CMD_HELLO, repeated every 0.5 s of
        rig time) until both answered or `timeout_s` passed; `identity()`."""
        waited = 0.0
        while waited < timeout_s:
            self.hello()
            for _ in range(10):
                got = self.identity()
                if "romeo" in got and "huzzah32" in got:
                    return got
                self.run_for(0.05)
                waited += 0.05
        return self.identity()

    def wait_ready(self, timeout_s: float = 15.0) -> float:
        """Run until the host has heard the robot (a first ToF datagram: both
        boards booted, the bridge up); returns the rig time then."""
        step = 0.05
        waited = 0.0
        while not self.tof_received():
            if waited >= timeout_s:
                raise RigError(f"no ToF from the robot within {timeout_s} s "
                               f"(host link counters: {self.host_counters()})")
            self.run_for(step)
            waited += step
        return self.now_s

    # ---- messages and console lines, and waiting for them
    def _on_message(self, T: int, m) -> None:
        self._messages.append((T, m))
        if self.logs is not None and m.type in ROMEO_TYPES:
            self.logs.frame(T, m)

    def _on_console_line(self, t_s: float, line: str) -> None:
        # the host's tick now (read without _stack(): this may be the console reader's thread)
        host = getattr(self, "stack", None) or getattr(self.emu, "host", None)
        t = host.t_ms if host is not None else None
        self._console_t.append(t)
        self.console_lines.append(line)
        if self.logs is not None:
            self.logs.console(t_s, line)

    def _wait_step_s(self) -> float:
        return 0.01

    def _expect(self, what: str, source, cursor_attr: str, pats: list, test, not_matching, timeout_s: float,
                describe):
        """The common wait of expect_console / expect_frame: the first new
        item that `test(pattern, item)` accepts for one of `pats` ->
        Expected; an item accepted by `not_matching` first raises."""
        bad = [] if not_matching is None else _patterns(not_matching)
        t0 = self.now_s   # the timeout counts the rig's own clock, not the steps asked for
        while True:
            items = source()
            while getattr(self, cursor_attr) < len(items):
                i = getattr(self, cursor_attr)
                t_ms, item = items[i]
                setattr(self, cursor_attr, i + 1)
                for b in bad:
                    hit = test(b, item)
                    if hit is not False:
                        raise RigTimeout(f"{what}: got {describe(item)}, which matches not_matching={b!r} "
                                         f"({self.target}, t={t_ms} ms)")
                for k, p in enumerate(pats):
                    hit = test(p, item)
                    if hit is not False:
                        return Expected(k, p, item, hit, t_ms)
            left = timeout_s - (self.now_s - t0)
            if left <= 1e-9:
                return None
            self.run_for(min(self._wait_step_s(), left))

    def expect_frame(self, msg_type, timeout_s: float = 5.0, where=None, not_matching=None) -> Expected:
        """The next message the host accepts from the robot (after the
        previous expect_frame) whose type is `msg_type` (a name, number or
        MsgType, or a list of them: `.index` says which matched) and, with
        `where(values) -> bool`, whose payload fields pass it. A message of a
        type in `not_matching` seen first raises RigTimeout. Returns an
        Expected (`.values`, `.type`, `.t_ms`); raises RigTimeout after
        timeout_s of rig time (virtual on emu, wall elsewhere)."""
        pats = [_msg_type(t) for t in _patterns(msg_type)]
        bad = None if not_matching is None else [_msg_type(t) for t in _patterns(not_matching)]

        def test(want, m):
            return None if m.type == want and (where is None or want not in pats or where(m.values)) else False

        def source():
            o = self.origin_ms
            return [(T - o, m) for T, m in self._messages]

        got = self._expect("expect_frame", source, "_frame_cursor", pats, test, bad, timeout_s,
                           lambda m: f"{m.type.name} {tuple(m.values)}")
        if got is None:
            names = "/".join(p.name for p in pats)
            raise RigTimeout(f"no {names} from the robot within {timeout_s} s ({self.target})")
        return got

    def expect_console(self, pattern, timeout_s: float = 5.0, exact: bool = False, not_matching=None) -> Expected:
        """The first HUZZAH32 console line after the previous expect_console
        that matches `pattern` (a regex, searched; with exact=True a string
        the whole line must equal), or one of a list of them (`.index` says
        which). A line matching `not_matching` (a pattern or list, same
        rules) seen first raises RigTimeout. Returns an Expected (`[1]`,
        `.group()` as re.Match; `.value` the line; `.t_ms`); raises
        RigTimeout after timeout_s of rig time."""
        pats = _patterns(pattern)

        def test(p, line):
            if exact:
                return None if line == p else False
            m = re.search(p, line)
            return m if m else False

        def source():
            o = self.origin_ms
            return [(None if t is None else t - o, line) for t, line in zip(self._console_t, self.console_lines)]

        got = self._expect("expect_console", source, "_console_cursor", pats, test, not_matching, timeout_s, repr)
        if got is None:
            tail = " | ".join(self.console_lines[-3:])
            shown = pattern if len(pats) > 1 else pats[0]
            raise RigTimeout(f"no console line {'equal to' if exact else 'matching'} {shown!r} within {timeout_s} s "
                             f"({self.target}); last lines: {tail or '(none)'}")
        return got

    # ---- logs
    def attach_logs(self, folder: str | Path) -> RigLogs:
        self.logs = RigLogs(folder)
        for line in self.console_lines:
            self.logs.console(0.0, line)
        link = self._stack().link
        logs = self.logs
        host = self._stack()
        prev = link.tap   # a tap given to the rig keeps hearing

        def tap(direction, data, peer, verdict):
            logs.datagram(host.t_ms, direction, peer, data, verdict)
            if prev is not None:
                prev(direction, data, peer, verdict)

        link.tap = tap
        return logs

    def close(self):
        if self.logs is not None:
            self.logs.close()


# ------------------------------------------------------------------ emu
class EmuRig(Rig):
    """Lockstep emulator: boards, links, world and host on one virtual clock."""
    target = "emu"

    def __init__(self, scenario, **lockstep_kw):
        from rtod_tools.cosim import LockstepRig

        super().__init__()
        self._console_buf = bytearray()
        self.emu = LockstepRig(scenario, console_sink=self._console_bytes, **lockstep_kw)
        self.emu.host.on_message = self._on_message

    def _console_bytes(self, data: bytes) -> None:
        self._console_buf += data
        while b"\n" in self._console_buf:
            line, _, rest = bytes(self._console_buf).partition(b"\n")
            self._console_buf = bytearray(rest)
            self._on_console_line(self.emu.t_ns / 1e9, line.decode(errors="replace").rstrip("\r"))

    def _stack(self):
        return self.emu.host

    def _command(self, method: str, *args) -> None:
        # sent at the current host tick, like a bench user typing it
        self.emu.transport.now_ns = self.emu.t_ns
        getattr(self.emu.host.link, method)(*args)

    def run_for(self, seconds: float) -> None:
        self.emu.run((self.emu.t_ns + int(round(seconds * 1e9))) / 1e9)

    @property
    def now_s(self) -> float:
        return self.emu.t_ns / 1e9


# ------------------------------------------------- host in a real-time thread
class _QueuedStack:
    """Wraps a HostStack so that commands from the test thread run on the
    runner's thread at the start of a tick (no shared-socket races), and
    scheduled commands at their tick."""

    def __init__(self, stack, scheduled=(), hold: bool = False):
        self._stack = stack
        self.commands: queue.Queue = queue.Queue()
        self.scheduled = sorted(scheduled, key=lambda c: c[0])
        self.t0: int | None = None
        self.hold = hold   # scheduled commands wait (a reset first); start_schedule() sets t0

    def tick(self, rx_budget_ns=None):
        while True:
            try:
                fn = self.commands.get_nowait()
            except queue.Empty:
                break
            fn()
        if self.hold:
            return self._stack.tick()
        if self.t0 is None:
            self.t0 = self._stack.t_ms
        while self.scheduled and self.scheduled[0][0] <= self._stack.t_ms - self.t0:
            _, method, args = self.scheduled.pop(0)
            getattr(self._stack.link, method)(*args)
        return self._stack.tick(rx_budget_ns)

    def __getattr__(self, k):
        return getattr(self._stack, k)


class RealtimeHostRig(Rig):
    """The host stack in this process, paced to the wall clock, talking real
    UDP to a robot at `robot` (emulated or real)."""

    def __init__(self, robot: tuple[str, int], bind: tuple[str, int], backend: str = "reference",
                 mode: str = "fixed", scheduled=(), transport=None, tap=None, hold_schedule: bool = False):
        from rtod_host.link import RobotLink
        from rtod_host.runtime import HostStack, RealtimeRunner
        from rtod_host.snn import load_network, make_backend

        super().__init__()
        self.transport = transport if transport is not None else listen(bind)
        self.stack = HostStack(RobotLink(self.transport, robot=robot),
                               make_backend(backend, load_network(None), mode=mode))
        self.stack.on_message = self._on_message
        if tap is not None:   # tap(stack, direction, data, peer, verdict): every datagram, from the first
            stack = self.stack
            stack.link.tap = lambda d, data, peer, verdict: tap(stack, d, data, peer, verdict)
        self._q = _QueuedStack(self.stack, scheduled, hold=hold_schedule)
        self.runner = RealtimeRunner(self._q)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rtod-host", daemon=True)
        self._error: BaseException | None = None
        self._t0 = time.monotonic()
        self._thread.start()

    def _run(self):
        try:
            self.runner.run(stop_event=self._stop, handle_sigint=False)
        except BaseException as e:  # noqa: BLE001 - surfaced to the test thread
            self._error = e

    def _stack(self):
        if self._error is not None:
            raise RigError(f"host runner failed: {self._error!r}")
        return self.stack

    def _command(self, method: str, *args) -> None:
        link = self.stack.link
        self._q.commands.put(lambda: getattr(link, method)(*args))

    def start_schedule(self, origin_ms: int) -> None:
        """Set the time origin (a host tick) and let the scenario's start
        commands go, at their times from it (after a reset)."""
        self.origin_ms = int(origin_ms)

        def go():
            self._q.t0 = int(origin_ms)
            self._q.hold = False

        self._q.commands.put(go)

    def run_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            time.sleep(min(0.05, max(0.0, end - time.monotonic())))
            self._stack()

    def _wait_step_s(self) -> float:
        return 0.05

    @property
    def now_s(self) -> float:
        return time.monotonic() - self._t0

    def stop_host(self) -> None:
        """Stop the host's runner at a tick boundary and wait for it: from
        here on the stack holds still (what a recording reads must be of
        one instant: the runner's tick starts and the stack's records).
        The robot and the sockets stay as they are; close() still closes."""
        if not self._halt():
            raise RigError("the host runner did not stop within 5 s")
        self._stack()   # a runner that failed says so here

    def _halt(self) -> bool:
        """Ask the runner to stop after its tick, wait up to 5 s; True when it has."""
        self._stop.set()
        self._thread.join(timeout=5)
        return not self._thread.is_alive()

    def close(self) -> None:
        self._halt()
        self.stack.close()
        super().close()


def listen(bind: tuple[str, int]):
    """The host's UDP socket (port 0: any free port, see .local_addr)."""
    from rtod_host.link import UdpTransport

    try:
        return UdpTransport(bind=bind)
    except OSError as e:
        raise RigError(f"cannot listen on {bind[0]}:{bind[1]}: {e.strerror or e}") from None


def free_udp_port(ip: str = "127.0.0.1") -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((ip, 0))
        return s.getsockname()[1]


def _can_bind(ip: str) -> bool:
    try:
        free_udp_port(ip)
        return True
    except OSError:
        return False


class _ConsoleReader(threading.Thread):
    """Reads the HUZZAH32's USB console (pyserial) into lines."""

    def __init__(self, port, on_line):
        super().__init__(name="rtod-console", daemon=True)
        self.port = port
        self.on_line = on_line
        self.stop = threading.Event()
        self.t0 = time.monotonic()
        self.error: Exception | None = None

    def run(self):
        buf = b""
        while not self.stop.is_set():
            try:
                chunk = self.port.read(4096)
            except Exception as e:  # noqa: BLE001 - a vanished port ends the reader, reported
                self.error = e
                return
            if not chunk:
                continue
            buf += chunk
            while b"\n" in buf:
                line, _, buf = buf.partition(b"\n")
                self.on_line(time.monotonic() - self.t0, line.decode(errors="replace").rstrip("\r"))


class BenchRig(RealtimeHostRig):
    """The real robot: firmware on the Romeo (test build for synthetic
    ToF), the bridge on the HUZZAH32, this PC on the robot's WiFi;
    optionally the HUZZAH32's USB console (`console_port`) for its lines."""
    target = "bench"

    def __init__(self, robot=("192.168.4.1", 8888), bind=("0.0.0.0", 8889), console_port: str | None = None,
                 scheduled=(), transport=None, console_baud: int = 115200, **kw):
        self.console = None
        self._reader = None
        if console_port:
            import serial  # pyserial

            try:
                self.console = serial.Serial(console_port, console_baud, timeout=0.1)
            except (serial.SerialException, OSError) as e:
                raise RigError(f"cannot open the HUZZAH32 console {console_port}: {e}") from None
        self.robot_addr = tuple(robot)
        super().__init__(robot, bind, scheduled=scheduled, transport=transport, **kw)
        if self.console is not None:
            self._reader = _ConsoleReader(self.console, self._on_console_line)
            self._reader.start()

    def close(self) -> None:
        super().close()
        if self._reader is not None:
            self._reader.stop.set()
            self._reader.join(timeout=2)
        if self.console is not None:
            self.console.close()


class EmuRtRig(BenchRig):
    """`rtod emu` in a child process (real time, real loopback UDP, its
    HUZZAH32 console a pty read with pyserial) + the host stack in this
    process: the bench code, wired to an emulated robot."""
    target = "emu-rt"

    def __init__(self, scenario, duration_s: float | None = None, consoles: bool = True,
                 random_seed: int | None = None, **kw):
        transport = listen(("127.0.0.1", 0))
        host = transport.local_addr
        self._tmp = tempfile.TemporaryDirectory(prefix="rtod-emurt-")
        scn_file = Path(self._tmp.name) / "scenario.json"
        scenario.save(scn_file)
        ready = Path(self._tmp.name) / "ready.json"
        dur = duration_s if duration_s is not None else scenario.duration_s + 30
        # the robot on 127.0.0.2 when the machine routes it (a real peer's
        # address differs from the host's), any free port, told back in
        # the ready file
        robot_ip = "127.0.0.2" if _can_bind("127.0.0.2") else "127.0.0.1"
        cmd = [sys.executable, "-m", "rtod_tools.cli", "emu", "--scenario", str(scn_file),
               "--bind", f"{robot_ip}:0", "--host", f"{host[0]}:{host[1]}",
               "--duration", str(dur), "--json", "--ready-file", str(ready)]
        if not consoles:
            cmd.append("--no-consoles")
        # the emulator's own files of the run (events.tsv, pins.vcd, run.png),
        # copied to `keep_emu_out` at close when a caller asks (test evidence)
        self.emu_out = Path(self._tmp.name) / "emu-out"
        self.keep_emu_out: Path | None = None
        cmd += ["--out", str(self.emu_out)]
        if random_seed is not None:   # its esp_random (session challenges) reproducible: a replay needs it
            cmd += ["--random-seed", str(int(random_seed))]
        # the host's modules loaded before the robot powers on: imported
        # after (seconds on a loaded machine) they held the host's session
        # back past the robot's first ToFs
        import rtod_host.runtime
        import rtod_host.snn  # noqa: F401
        if consoles:
            import serial  # noqa: F401

        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        from .emu_process import EmuProcessError, wait_ready
        try:
            info = wait_ready(self.proc, ready)
        except EmuProcessError as e:
            transport.close()
            raise RigError(str(e)) from None
        console = info.get("consoles", {}).get("huzzah32") if consoles else None
        super().__init__(tuple(info["robot"]), host, console_port=console,
                         scheduled=scenario.start_commands(), transport=transport, **kw)
        self._set_origin(info.get("t0_monotonic_ns"))

    def _set_origin(self, robot_t0_ns: int | None) -> None:
        """t = 0 at the emulated robot's power-on, as on emu: its instant
        (CLOCK_MONOTONIC, shared by the processes) in host ticks."""
        if robot_t0_ns is None:
            return
        end = time.monotonic() + 5.0
        while self.runner.start_ns is None and time.monotonic() < end and self._thread.is_alive():
            time.sleep(0.001)
        if self.runner.start_ns is not None:
            self.origin_ms = self.runner.start_tick + round((int(robot_t0_ns) - self.runner.start_ns) / 1e6)

    def lateness_ms(self, t_ms: int) -> tuple[float, float]:
        """How far this run's own lateness records let the host's time of a
        message it heard at `t_ms` (from the origin) sit from the robot's
        instant of sending it, in ms: (early, late). Early: the host's ticks
        ran behind the wall clock, so an arrival was counted at an earlier
        tick (the worst lateness of that tick and the next: one preempted
        in the middle shows in the next), plus one tick. Late: the emulated
        robot ran behind the wall clock (`rtod emu`'s max_behind_ms: call
        after close()), so it sent later than its own clock said, plus its
        1 ms quantum."""
        lat = self.runner.lateness_ns
        i = t_ms + self.origin_ms - self.runner.start_tick
        early = max((lat[k] for k in (i, i + 1) if 0 <= k < len(lat)), default=0) / 1e6 + 1.0
        behind = getattr(self, "emu_summary", {}).get("max_behind_ms")
        if behind is None:
            raise RigError("the emulated robot's lateness is known once the rig is closed (its summary)")
        return early, float(behind) + 1.0

    def _stack(self):
        if self.proc.poll() not in (None, 0):
            err = self.proc.stderr.read() if self.proc.stderr else ""
            raise RigError(f"rtod emu exited with {self.proc.returncode}: {err[-2000:]}")
        return super()._stack()

    def close(self) -> dict:
        super().close()
        from .emu_process import wait_exit

        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        # it writes its files now: as long as that takes on a loaded machine
        out, err, killed = wait_exit(self.proc)
        try:
            self.emu_summary = json.loads(out) if out.strip() else {}
        except json.JSONDecodeError:
            self.emu_summary = {"stdout": out[-2000:], "stderr": err[-2000:]}
        if killed:
            err += f"\nrtod_tools.rig: rtod emu killed at close: it {killed}\n"
            self.emu_summary["killed"] = killed
        self.emu_stderr = err
        if self.keep_emu_out is not None and self.emu_out.is_dir():
            shutil.copytree(self.emu_out, self.keep_emu_out, dirs_exist_ok=True)
        self._tmp.cleanup()
        return self.emu_summary


def expected_firmware_ids(romeo_image: str) -> dict:
    """{board: (image, firmware id)} of the local tree's builds of
    `romeo_image` and the HUZZAH32 bridge: what a robot flashed from this
    tree reports (the id covers the firmware sources only, so the native
    build the rig has, checked fresh by rtod_link.native, has the same)."""
    from rtod_link import native

    out = {}
    for board, image in (("romeo", romeo_image), ("huzzah32", "huzzah32")):
        try:
            _, manifest = native.locate(image)
        except (native.NativeModuleMissing, native.StaleFirmware, native.FirmwareBuildError) as e:
            raise RigError(f"cannot tell which firmware {image} the tree builds: {e}") from None
        out[board] = (image, int((manifest or {}).get("firmware_id32", 0)))
    return out


def check_firmware(rig: Rig, romeo_image: str, ident: dict | None = None) -> dict:
    """Raise RigError unless both boards report the firmware ids of the
    local tree's builds (`romeo_image` on the Romeo). Returns the ids."""
    ident = ident if ident is not None else rig.identity()
    want = expected_firmware_ids(romeo_image)
    problems = []
    for board, (image, fid) in want.items():
        got = ident.get(board)
        if got is None:
            problems.append(f"the {board} did not say who it is (no {'TLM' if board == 'romeo' else 'BRIDGE'}_IDENT)")
        elif got["firmware_id"] != fid:
            shown = "unknown (built outside the rig)" if got["firmware_id"] == 0 else f"{got['firmware_id']:08x}"
            problems.append(f"the {board} runs firmware {shown}, the tree's {image} is {fid:08x}: "
                            f"flash it with `rtod flash {board} --image {image}`"
                            if board == "romeo" else
                            f"the {board} runs firmware {shown}, the tree's {image} is {fid:08x}: "
                            f"flash it with `rtod flash huzzah32`")
    if problems:
        raise RigError("firmware under test is not what the robot runs: " + "; ".join(problems) +
                       " (or pass --rig-no-confirm-firmware)")
    return {board: f"{fid:08x}" for board, (_, fid) in want.items()}
