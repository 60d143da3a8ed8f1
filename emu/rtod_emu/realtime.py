"""The emulated robot paced to the wall clock, talking real UDP on loopback.

`rtod emu` runs this: both firmwares, the UART, the spike line, the sensor
and the world advance in 1 ms quanta of virtual time, each quantum started no
earlier than its wall-clock instant; the HUZZAH32's WiFiUDP is a real socket
(default 127.0.0.2:8888), so an unmodified `rtod host --robot 127.0.0.2:8888
--bind 127.0.0.1:8889` in another process drives it as it drives the real
robot. The HUZZAH32's USB console and the Romeo's UART are pseudo-terminals
that pyserial or any terminal can open.

Flashing the emulated robot (the stand-in for a USB cable and avrdude):
`flash_socket=PATH` opens a UNIX datagram socket there; `rtod flash romeo
--image IMAGE --emu PATH` sends {"board": "romeo", "image": IMAGE} and gets
{"ok": true, "firmware_id": ...} back. The robot is then built again with
that image and starts from power-on (both boards boot, the world restarts
at the scenario's start), as a real robot does when it is flashed and its
bridge reset; the wall clock, the UDP socket and the ptys carry on.
"""
from __future__ import annotations

import secrets

import errno
import json
import os
import socket
import select
import threading
import time
from dataclasses import dataclass, field

from .robot import HOST_ADDR, HUZZAH_CONSOLE_PORT, NS_PER_MS, EmulatedRobot
from . import firmware_config
from .models import LoopbackUdpPort
from .scenario import Scenario
from rtod_link.trace import Trace


@dataclass
class PtyPort:
    """A pseudo-terminal: the rig writes the board's output into the master
    side; a user opens `path` (the slave) with pyserial or a terminal."""
    name: str
    master: int = -1
    slave: int = -1
    path: str = ""
    dropped: int = 0
    written: int = 0
    _rx: bytearray = field(default_factory=bytearray)

    def open(self) -> "PtyPort":
        import tty

        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        return self

    def write(self, data: bytes) -> None:
        if self.master < 0 or not data:
            return
        try:
            n = os.write(self.master, data)
            self.written += n
            self.dropped += len(data) - n
        except BlockingIOError:
            self.dropped += len(data)  # nobody reads: drop, never block the rig
        except OSError as e:
            if e.errno != errno.EIO:
                raise
            self.dropped += len(data)

    def read(self) -> bytes:
        if self.master < 0:
            return b""
        try:
            return os.read(self.master, 4096)
        except (BlockingIOError, OSError):
            return b""

    def close(self) -> None:
        for fd in (self.master, self.slave):
            if fd >= 0:
                os.close(fd)
        self.master = self.slave = -1


CONSOLE_BAUD = firmware_config.get("huzzah32", "CONSOLE_BAUD")
# falling behind the wall clock by more than this is worth one warning: the
# host sees the robot's datagrams late by as much (rig choice: 10 UDP
# latencies of the default link)
SLIP_WARN_NS = 30 * NS_PER_MS


class RealtimeRobot:
    def __init__(self, scn: Scenario, bind=("127.0.0.2", 8888), host_real=("127.0.0.1", 8889),
                 consoles: bool = True, trace: bool = False, quantum_ns: int = NS_PER_MS,
                 flash_socket: str | None = None, random_seed: int | None = None):
        self.scn = scn
        self.trace = Trace(enabled=trace)
        self.consoles = {}
        if consoles:
            self.consoles = {"huzzah32": PtyPort("huzzah32 console").open(),
                             "romeo": PtyPort("romeo uart").open()}
        self.quantum_ns = quantum_ns
        self.random_seed = random_seed
        self.flashes = 0
        self.robot = self._build(scn)
        self.port = LoopbackUdpPort(bind=bind, peers={HOST_ADDR: tuple(host_real)})
        self.t_ns = 0
        self.t_boot_ns = 0          # wall-paced instant of the robot's last power-on (a flash)
        self.flash_socket = None
        self.flash_path = None
        if flash_socket:
            self.flash_path = str(flash_socket)
            self.flash_socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            try:
                self.flash_socket.bind(self.flash_path)
            except OSError as e:
                self.flash_socket.close()
                self.port.close()
                raise ValueError(f"cannot open the flash socket {flash_socket}: {e.strerror or e}") from None
            self.flash_socket.setblocking(False)
        self.behind_quanta = 0      # quanta started later than one quantum after their instant
        self.max_behind_ns = 0
        self.udp_in = 0
        self.udp_out = 0
        self._stop = threading.Event()
        # called once, the first time pacing slips by more than SLIP_WARN_NS
        self.on_slip: callable = None
        self._warned_slip = False

    def _build(self, scn: Scenario) -> EmulatedRobot:
        con, uart = self.consoles.get("huzzah32"), self.consoles.get("romeo")
        # a real-time robot boots like the real one: its challenges from the
        # OS's entropy at every power-on, unless a seed is given (reproducible
        # runs: the seed, plus one per flash)
        seed = self.random_seed + self.flashes if self.random_seed is not None else secrets.randbits(63)
        return EmulatedRobot(scn, self.trace, console_sink=con.write if con else None,
                             romeo_uart_sink=uart.write if uart else None, quantum_ns=self.quantum_ns,
                             fast_forward=bool(scn.fast_forward), random_seed=seed)

    def flash(self, board: str, image: str) -> dict:
        """The Romeo flashed with `image` (a shipped image or a sketch
        folder): the robot powers on again with it. Returns what the
        flasher prints: the image and its firmware id."""
        from .scenario import ScenarioError

        if board != "romeo":
            raise ValueError(f"the emulated robot can flash the romeo only (its bridge image follows the "
                             f"scenario's [link]), not {board!r}")
        try:
            scn = self.scn.with_overrides(firmware=image)
        except ScenarioError as e:
            raise ValueError(str(e)) from None
        robot = self._build(scn)
        self.scn, self.robot = scn, robot
        self.t_boot_ns = self.t_ns
        self.flashes += 1
        return {"board": board, "image": scn.firmware, "firmware_id": f"{robot.romeo.firmware_id:08x}"}

    def _serve_flash(self) -> None:
        try:
            data, peer = self.flash_socket.recvfrom(4096)
        except (BlockingIOError, InterruptedError):
            return
        try:
            req = json.loads(data)
            answer = {"ok": True, **self.flash(str(req["board"]), str(req["image"]))}
        except (ValueError, KeyError, TypeError, RuntimeError) as e:
            answer = {"ok": False, "error": str(e)}
        if peer:
            try:
                self.flash_socket.sendto(json.dumps(answer).encode(), peer)
            except OSError:
                pass   # the flasher gave up waiting: nothing to tell

    def stop(self) -> None:
        self._stop.set()

    def run(self, duration_s: float | None = None, status: callable = None, status_every_s: float = 5.0,
            on_start: callable = None) -> dict:
        """Run until `duration_s` of virtual time, `stop()`, SIGINT or SIGTERM.
        `on_start(t0_ns)`: called once paced, with the wall instant of
        virtual time 0 (time.perf_counter_ns, CLOCK_MONOTONIC on Linux: the
        same clock in every process, so a host can put its origin there)."""
        from rtod_link.signals import stop_on_signals

        end = None if duration_s is None else int(duration_s * 1e9)
        with stop_on_signals(lambda _signum: self._stop.set()):
            start = time.perf_counter_ns() - self.t_ns
            if on_start is not None:
                on_start(start)
            next_status = time.monotonic() + status_every_s
            while not self._stop.is_set() and (end is None or self.t_ns < end):
                self._quantum(start)
                if status is not None and time.monotonic() >= next_status:
                    status(self.summary())
                    next_status += status_every_s
        return self.summary()

    def _quantum(self, start: int) -> None:
        t1 = self.t_ns + self.quantum_ns
        lag = time.perf_counter_ns() - start - self.t_ns
        if lag < 0:
            select.select([self.port.fileno()], [], [], -lag / 1e9)
            lag = time.perf_counter_ns() - start - self.t_ns
        if lag > self.quantum_ns:
            self.behind_quanta += 1
            self.max_behind_ns = max(self.max_behind_ns, lag)
            if lag > SLIP_WARN_NS and not self._warned_slip and self.on_slip is not None:
                self._warned_slip = True
                self.on_slip(self.t_ns, lag)
        if self.flash_socket is not None:
            self._serve_flash()
        tb = self.t_ns - self.t_boot_ns   # the robot's own clock: from its last power-on
        incoming = [(tb, src, payload) for payload, src in self.port.poll()]
        self.udp_in += len(incoming)
        con = self.consoles.get("huzzah32")
        if con is not None:
            typed = con.read()
            if typed:
                byte_ns = 10 * 1_000_000_000 // CONSOLE_BAUD   # console bytes arrive back to back
                self.robot.huzzah.uart_inject(HUZZAH_CONSOLE_PORT,
                                              [(tb + i * byte_ns, b) for i, b in enumerate(typed)])
        for _t, _src, dst, payload in self.robot.step(t1 - self.t_boot_ns, incoming):
            if self.port.send(payload, dst):
                self.udp_out += 1
        self.robot.flush_trace()
        self.t_ns = t1

    def summary(self) -> dict:
        rc = self.robot.counters()
        return {
            "sim_time_s": self.t_ns / 1e9,
            "udp_in": self.udp_in,
            "udp_out": self.udp_out,
            "udp_foreign": self.port.foreign,
            "udp_unroutable": self.port.unroutable,
            "spike_pulses": self.robot.spike_line.counters["pulses"],
            "pings": rc["sensor"]["pings"],
            "turns": self.robot.motors.turns,
            "collisions": len(self.robot.robot.collisions),
            "behind_quanta": self.behind_quanta,
            "max_behind_ms": round(self.max_behind_ns / 1e6, 3),
            "consoles": {k: v.path for k, v in self.consoles.items()},
            "firmware": self.scn.firmware,
            "flashes": self.flashes,
        }

    def close(self) -> None:
        self.port.close()
        if self.flash_socket is not None:
            self.flash_socket.close()
            try:
                os.unlink(self.flash_path)
            except OSError:
                pass
        for c in self.consoles.values():
            c.close()
