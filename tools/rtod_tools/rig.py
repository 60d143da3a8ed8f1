"""One rig surface, three targets (labgrid-style): the same scenario test runs
on the lockstep emulator (`emu`), the emulated robot in real time over
loopback (`emu-rt`) or the real boards on the bench (`bench`).

What a test may use on every target:
- commands to a test-build Romeo: `synth_fixed`, `synth_triangle`,
  `synth_ramp`, `synth_off`, `telemetry(mask)`;
- `run_for(seconds)`: let the rig run (virtual time on `emu`, wall time
  elsewhere);
- what the host saw: `tof_received()`, `injected_ms()`, `output_spikes_ms()`,
  `telemetry_records(name)` (TLM_SPIKE / TLM_MOTOR / TLM_SENT with the
  Romeo's own millis/micros), `host_counters()`.
Ground truth that only an emulator has (pins, traces, the arena) is under
`rig.emu` (None on other targets); tests that need it mark themselves
`emu_only`.
"""
from __future__ import annotations

import json
import queue
import signal
import socket
import subprocess
import sys
import threading
import time

from rtod_host.protocol import SynthMode

NS_PER_MS = 1_000_000


class RigError(RuntimeError):
    pass


class Rig:
    target = "?"
    emu = None  # LockstepRig on the emu target

    COMMAND_SPACING_S = 0.01
    _last_command_s: float | None = None

    def _send_command(self, method: str, *args) -> None:
        # commands closer than the network's jitter could arrive reordered,
        # and the bridge drops the older one as stale: space them out
        if self._last_command_s is not None:
            gap = self.now_s - self._last_command_s
            if gap < self.COMMAND_SPACING_S:
                self.run_for(self.COMMAND_SPACING_S - gap)
        self._command(method, *args)
        self._last_command_s = self.now_s

    # ---- commands (sent by the host to the robot, as on the bench)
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

    # ---- observation (host side)
    def _stack(self):
        raise NotImplementedError

    def tof_received(self) -> list[tuple[int, int]]:
        h = self._stack()
        return list(zip(h.tof_t, h.tof_us))

    def injected_ms(self) -> list[int]:
        return list(self._stack().inj_t)

    def output_spikes_ms(self) -> list[int]:
        return list(self._stack().out_t)

    def telemetry_records(self, name: str | None = None) -> list[tuple[int, str, tuple]]:
        return [r for r in list(self._stack().tlm) if name is None or r[1] == name]

    def host_counters(self) -> dict:
        return self._stack().link.counters()

    @property
    def host_ms(self) -> int:
        return self._stack().t_ms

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

    def close(self) -> None:
        pass


# ------------------------------------------------------------------ emu
class EmuRig(Rig):
    """Lockstep emulator: boards, links, world and host on one virtual clock."""
    target = "emu"

    def __init__(self, scenario, **lockstep_kw):
        from rtod_emu.cosim import LockstepRig

        self.emu = LockstepRig(scenario, **lockstep_kw)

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
    runner's thread at the start of a tick (no shared-socket races)."""

    def __init__(self, stack):
        self._stack = stack
        self.commands: queue.Queue = queue.Queue()

    def tick(self):
        while True:
            try:
                fn = self.commands.get_nowait()
            except queue.Empty:
                break
            fn()
        return self._stack.tick()

    def __getattr__(self, k):
        return getattr(self._stack, k)


class RealtimeHostRig(Rig):
    """The host stack in this process, paced to the wall clock, talking real
    UDP to a robot at `robot` (emulated or real)."""

    def __init__(self, robot: tuple[str, int], bind: tuple[str, int], backend: str = "reference",
                 mode: str = "fixed"):
        from rtod_host.link import RobotLink, UdpTransport
        from rtod_host.runtime import HostStack, RealtimeRunner
        from rtod_host.snn import load_network, make_backend

        self.transport = UdpTransport(bind=bind)
        self.stack = HostStack(RobotLink(self.transport, robot=robot),
                               make_backend(backend, load_network(None), mode=mode))
        self._q = _QueuedStack(self.stack)
        self.runner = RealtimeRunner(self._q)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rtod-host", daemon=True)
        self._error: BaseException | None = None
        self._t0 = time.monotonic()
        self._thread.start()

    def _run(self):
        try:
            self.runner.run(stop_event=self._stop)
        except BaseException as e:  # noqa: BLE001 - surfaced to the test thread
            self._error = e

    def _stack(self):
        if self._error is not None:
            raise RigError(f"host runner failed: {self._error!r}")
        return self.stack

    def _command(self, method: str, *args) -> None:
        link = self.stack.link
        self._q.commands.put(lambda: getattr(link, method)(*args))

    def run_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            time.sleep(min(0.05, max(0.0, end - time.monotonic())))
            self._stack()

    @property
    def now_s(self) -> float:
        return time.monotonic() - self._t0

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.stack.close()


def free_udp_port(ip: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((ip, 0))
        return s.getsockname()[1]


class EmuRtRig(RealtimeHostRig):
    """`rtod emu` in a child process (real time, real loopback UDP) + the
    host stack in this process: the bench wiring without boards."""
    target = "emu-rt"

    def __init__(self, scenario_name: str = "e1_threshold", firmware: str = "romeo_ble_test",
                 duration_s: float = 60.0, **kw):
        robot_ip = "127.0.0.2"
        try:
            robot_port = free_udp_port(robot_ip)
        except OSError:
            robot_ip, robot_port = "127.0.0.1", free_udp_port("127.0.0.1")
        host_port = free_udp_port("127.0.0.1")
        self.robot_addr = (robot_ip, robot_port)
        cmd = [sys.executable, "-m", "rtod_tools.cli", "emu", "--scenario", scenario_name,
               "--firmware", firmware, "--bind", f"{robot_ip}:{robot_port}", "--host", f"127.0.0.1:{host_port}",
               "--duration", str(duration_s), "--no-consoles", "--json"]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        super().__init__(self.robot_addr, ("127.0.0.1", host_port), **kw)

    def _stack(self):
        if self.proc.poll() not in (None, 0):
            err = self.proc.stderr.read() if self.proc.stderr else ""
            raise RigError(f"rtod emu exited with {self.proc.returncode}: {err[-2000:]}")
        return super()._stack()

    def close(self) -> dict:
        super().close()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            out, err = self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        try:
            self.emu_summary = json.loads(out) if out.strip() else {}
        except json.JSONDecodeError:
            self.emu_summary = {"stdout": out[-2000:], "stderr": err[-2000:]}
        return self.emu_summary


class BenchRig(RealtimeHostRig):
    """The real robot: test-build firmware on the Romeo, the bridge on the
    HUZZAH32, this PC on the robot's WiFi. Optionally the HUZZAH32's USB
    console for its status lines."""
    target = "bench"

    def __init__(self, robot=("192.168.4.1", 8888), bind=("0.0.0.0", 8889), console_port: str | None = None,
                 **kw):
        self.console = None
        self.console_lines: list[str] = []
        if console_port:
            import serial  # pyserial

            try:
                self.console = serial.Serial(console_port, 115200, timeout=0.1)
            except serial.SerialException as e:
                raise RigError(f"cannot open the HUZZAH32 console {console_port}: {e}") from None
        super().__init__(robot, bind, **kw)

    def run_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if self.console is not None:
                line = self.console.readline().decode(errors="replace").strip()
                if line:
                    self.console_lines.append(line)
            else:
                time.sleep(0.05)
            self._stack()

    def close(self) -> None:
        super().close()
        if self.console is not None:
            self.console.close()
