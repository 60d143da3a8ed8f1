"""Co-simulation: both boards, their links, the sensor, the world and (in
lockstep) the host stack, advanced by one scheduler on one virtual clock.

Synchronisation (docs/emulator.md): time moves in quanta of Q ns, Q no longer
than the minimum UDP latency. In each quantum [t, t+Q):

1. the host runs its ticks in [t, t+Q) (its inputs all arrived before t,
   because nothing crosses the network faster than Q);
2. datagrams arriving before t+Q are handed to the HUZZAH32 at their instants;
3. the HUZZAH32 runs to t+Q; its spike-line edges go through the SpikeLine
   model to the Romeo's interrupt pin (exact instants: the Romeo has not run
   this quantum yet), its UART bytes through the UART model to the Romeo;
4. the Romeo runs to t+Q, stopping whenever its TRIG pin changes so the
   HC-SR04 model can schedule the echo at once; motor pins go to the robot;
5. the Romeo's UART bytes go to the HUZZAH32 (they reach it at its next
   quantum: at most Q late, the one approximation of the scheme);
6. the world advances to t+Q; the HUZZAH32's datagrams enter the network.
"""
from __future__ import annotations

import math
import random
import struct
import time
from dataclasses import dataclass, field
from typing import Callable

from rtod_host.protocol import FrameDecoder, decode_datagram, ProtocolError, trace_payload

from . import firmware_config
from .board import Board
from .models import (Arena, Box, DiffDrive, HcSr04, MotorPins, ProfileSource, SonarArenaSource,
                     SpikeLine, UartChannel, UdpNetwork, profiles)
from .scenario import SYNTH_MODES, Scenario, ScenarioError
from rtod_host.trace import HostCursor, Kind, Trace, u32

NS_PER_MS = 1_000_000
ROBOT_ADDR = ("192.168.4.1", 8888)   # HUZZAH32 in AP mode (firmware/huzzah32/config.h)
HOST_ADDR = ("192.168.4.2", 8889)    # the PC
HUZZAH_LINK_PORT = 2                 # Serial2
HUZZAH_CONSOLE_PORT = 0              # Serial (USB)
ROMEO_LINK_PORT = 0                  # Serial

WORLD_STEP_NS = 20_000_000         # advance the arena model in steps of at most this
MOTOR_SETTLE_NS = 200_000            # pin writes closer than this form one motor command


def _built(scn: Scenario, what: str, fn, *args, **kw):
    """Build one model from the scenario; a value the model rejects becomes
    a ScenarioError that names the scenario and the part."""
    try:
        return fn(*args, **kw)
    except (ValueError, TypeError, KeyError, OverflowError) as e:
        raise ScenarioError(f"scenario {scn.name!r} ({scn.source}): {what}: {e}") from e


def _seeds(seed: int, n: int) -> list[int]:
    r = random.Random(seed)
    return [r.getrandbits(32) for _ in range(n)]


def build_arena(scn: Scenario) -> Arena:
    a = scn.arena
    boxes = [Box(float(b["cx"]), float(b["cy"]), float(b["w"]), float(b["h"]),
                 float(b.get("angle_deg", 0.0)), str(b.get("name", f"box{i}")))
             for i, b in enumerate(a.get("boxes", []))]
    w = a.get("walled")
    if w:
        return Arena.walled(float(w["width"]), float(w["height"]), float(w.get("thickness", 0.05)),
                            boxes=boxes)
    return Arena(boxes)


@dataclass
class MotorTracker:
    """Motor state (forward / turn right / other) from the Romeo's pins."""
    pins: MotorPins
    levels: dict = field(default_factory=dict)
    duty: dict = field(default_factory=dict)
    state: str = "stopped"
    changes: list = field(default_factory=list)   # (t_ns, state)
    _pending: tuple | None = None

    def feed(self, t: int, pin: int, kind: int, value: int) -> None:
        if self._pending is not None and t - self._pending[0] > MOTOR_SETTLE_NS:
            self._commit()
        if kind == 0:
            self.levels[pin] = value
        elif kind == 1:
            self.duty[pin] = value
        else:
            return
        self._pending = (t, self._classify())

    def flush(self, now: int) -> None:
        if self._pending is not None and now - self._pending[0] > MOTOR_SETTLE_NS:
            self._commit()

    def _commit(self) -> None:
        t, st = self._pending
        self._pending = None
        if st != self.state:
            self.state = st
            self.changes.append((t, st))

    def signed_duties(self) -> tuple[int, int]:
        p = self.pins
        l = self.duty.get(p.left_pwm, 0) * (1 if self.levels.get(p.left_dir, 0) == p.left_forward_level else -1)
        r = self.duty.get(p.right_pwm, 0) * (1 if self.levels.get(p.right_dir, 0) == p.right_forward_level else -1)
        return l, r

    def _classify(self) -> str:
        l, r = self.signed_duties()
        if l == 0 and r == 0:
            return "stopped"
        if l > 0 and r > 0:
            return "forward"
        if l > 0 and r < 0:
            return "turn_right"
        if l < 0 and r > 0:
            return "turn_left"
        return "backward" if l < 0 and r < 0 else "other"

    @property
    def turns(self) -> int:
        return sum(1 for _, s in self.changes if s == "turn_right")


MOTOR_CODES = {"forward": 0, "turn_right": 1, "stopped": 2, "turn_left": 3, "backward": 4, "other": 5}


class EmulatedRobot:
    """The robot side: Romeo BLE + HUZZAH32 firmware, UART, spike line,
    HC-SR04, motors and the arena. Talks UDP through whoever calls `step`."""

    def __init__(self, scn: Scenario, trace: Trace | None = None,
                 console_sink: Callable[[bytes], None] | None = None,
                 romeo_uart_sink: Callable[[bytes], None] | None = None):
        self.scn = scn
        self.trace = trace if trace is not None else Trace(enabled=False)
        self.console_sink = console_sink
        self.romeo_uart_sink = romeo_uart_sink
        fw = firmware_config.constants("romeo_ble")
        hz = firmware_config.constants("huzzah32")
        self.pin_trig = fw["PIN_TRIG"]
        self.pin_echo = fw["PIN_ECHO"]
        self.pin_spike_in = fw["PIN_SPIKE"]
        self.pin_spike_out = hz["PIN_SPIKE"]
        self.motor_pins = MotorPins(left_dir=fw["PIN_M1_DIR"], left_pwm=fw["PIN_M1_PWM"],
                                    right_dir=fw["PIN_M2_DIR"], right_pwm=fw["PIN_M2_PWM"])
        s_uart_up, s_uart_down, s_sensor, _ = _seeds(scn.seed, 4)

        self.romeo = Board(scn.firmware, name="romeo")
        self.huzzah = Board("huzzah32", name="huzzah32")
        self.romeo.set_watch(self.pin_trig, True)

        u = scn.links["uart"]
        B = _built
        self.uart_up = B(scn, "links.uart", UartChannel, "romeo->huzzah32", drop_prob=u["drop"],
                         flip_prob=u["flip"], seed=s_uart_up)
        self.uart_down = B(scn, "links.uart", UartChannel, "huzzah32->romeo", drop_prob=u["drop"],
                           flip_prob=u["flip"], seed=s_uart_down)
        self.spike_line = B(scn, "links.spike_line", SpikeLine, int(scn.links["spike_line"]["min_pulse_ns"]))

        r = scn.robot
        self.arena = B(scn, "arena", build_arena, scn)
        self.robot = B(scn, "robot", DiffDrive, self.arena,
                       (float(r["x"]), float(r["y"]), _rad(float(r["heading_deg"]))),
                       wheel_base_m=r["wheel_base_m"], max_wheel_speed_mps=r["max_wheel_speed_mps"],
                       radius_m=r["radius_m"], sensor_offset_m=r["sensor_offset_m"], pins=self.motor_pins)
        s = scn.sensor
        if s["source"] == "arena":
            source = B(scn, "sensor", SonarArenaSource, self.arena, self.robot, cone_half_deg=s["cone_half_deg"],
                       rays=s["rays"], max_incidence_deg=s["max_incidence_deg"], max_range_m=s["max_range_m"])
        elif s["source"] == "profile":
            source = ProfileSource(B(scn, "sensor.profile", profiles.steps, scn.profile_points()))
        else:
            source = ProfileSource(profiles.constant(None))
        self.sensor = B(scn, "sensor", HcSr04, source, temperature_c=s["temperature_c"],
                        noise_std_us=s["noise_std_us"], echo_delay_us=s["echo_delay_us"],
                        max_range_m=s["max_range_m"], seed=s_sensor)
        self.motors = MotorTracker(self.motor_pins)
        self._dec_up = FrameDecoder()
        self._dec_down = FrameDecoder()
        self._echo_rise: int | None = None
        self._spike_rise: int | None = None
        self._n_collisions = 0
        self._n_motor = 0
        self.pin_log: dict[str, list[tuple[int, int]]] = {"trig": [], "echo": [], "spike_line": [],
                                                          "m1_dir": [], "m2_dir": []}
        self.events = sorted(((float(t), ev) for t, ev in scn.events), key=lambda e: e[0])
        self.t_ns = 0
        self.huzzah.wifi_set_link(True)
        self.trace.add(0, Kind.WIFI, b"\x01")

    # ------------------------------------------------------------ stepping
    def step(self, t1: int, udp_in=()) -> list[tuple[int, tuple, tuple, bytes]]:
        """Advance the robot to t1. `udp_in`: [(t_ns, (src_ip, src_port), payload)]
        arriving at the HUZZAH32. Returns datagrams it sent: (t_ns, src, dst, payload)."""
        hz, ro = self.huzzah, self.romeo
        while self.events and self.events[0][0] * 1e9 < t1:
            t_ev, ev = self.events.pop(0)
            hz.wifi_set_link(ev == "wifi_up")
            self.trace.add(int(t_ev * 1e9), Kind.WIFI, b"\x01" if ev == "wifi_up" else b"\x00")
        for t, (ip, port), payload in udp_in:
            hz.udp_inject(t, ip, port, ROBOT_ADDR[1], payload)
            self.trace_datagram(t, Kind.UDP_DOWN, payload)

        hzm, rom = hz.module, ro.module
        hzm.run_until(t1)
        hz_now = t1                       # run_until returns at exactly t1 (no watch on the HUZZAH32)
        pend = hzm.pending_outputs()
        out = []
        if pend & Board.OUT_UDP:
            out = [(d.t_ns, ROBOT_ADDR, (d.dst_ip, d.dst_port), bytes(d.payload)) for d in hz.udp_take_tx()]
            for t, _src, _dst, payload in out:
                self.trace_datagram(t, Kind.UDP_UP, payload)
        edges = []
        if pend & Board.OUT_PINS:
            edges = [(e.t_ns, e.value) for e in hz.take_pin_events() if e.pin == self.pin_spike_out and e.kind == 0]
        if edges or self.spike_line.pending_rise_ns is not None:
            for t, lvl in self.spike_line.carry(edges, hz_now):
                ro.drive_pin(self.pin_spike_in, t, lvl)
                self.pin_log["spike_line"].append((t, lvl))
                if lvl:
                    self._spike_rise = t
                elif self._spike_rise is not None:
                    self.trace.add(self._spike_rise, Kind.SPIKE_PULSE, u32(t - self._spike_rise))
                    self._spike_rise = None
        if pend & Board.out_uart(HUZZAH_LINK_PORT):
            down = hz.uart_take_tx(HUZZAH_LINK_PORT)
            rx = self.uart_down.carry(down, hz.uart_baud(HUZZAH_LINK_PORT), ro.uart_baud(ROMEO_LINK_PORT),
                                      now_ns=hz_now)
            if rx:
                ro.uart_inject(ROMEO_LINK_PORT, rx)
            self._trace_frames(down, self._dec_down, Kind.UART_DOWN)
        if pend & Board.out_uart(HUZZAH_CONSOLE_PORT):
            console = hz.uart_take_tx(HUZZAH_CONSOLE_PORT)
            if self.console_sink is not None:
                self.console_sink(bytes(b for _, b in console))

        sl = self.spike_line
        target = t1 if sl.pending_rise_ns is None else min(t1, sl.horizon_ns(hz_now))
        ro_now = rom.now_ns()
        while ro_now < target:
            stopped = rom.run_until(target)
            ro_now = rom.now_ns() if stopped else target
            if rom.pending_outputs() & Board.OUT_PINS:
                self._route_romeo_pins(ro.take_pin_events())
            if not stopped:
                break
        if rom.pending_outputs() & Board.out_uart(ROMEO_LINK_PORT):
            up = ro.uart_take_tx(ROMEO_LINK_PORT)
            rx = self.uart_up.carry(up, ro.uart_baud(ROMEO_LINK_PORT), hz.uart_baud(HUZZAH_LINK_PORT),
                                    now_ns=ro_now)
            if rx:
                hz.uart_inject(HUZZAH_LINK_PORT, rx)
            self._trace_frames(up, self._dec_up, Kind.UART_UP)
            if self.romeo_uart_sink is not None:
                self.romeo_uart_sink(bytes(b for _, b in up))
        m = self.motors
        if m._pending is not None:
            m.flush(ro_now)
            self._trace_motor_changes()
        # the world needs advancing only for collision checks (the sensor
        # asks the robot model for its pose at the ping instant itself);
        # collisions are found at their exact instant within the step
        if ro_now - self.robot.t_ns >= WORLD_STEP_NS:
            self.robot.advance(ro_now)
        while self._n_collisions < len(self.robot.collisions):
            c = self.robot.collisions[self._n_collisions]
            idx = next((i for i, b in enumerate(self.arena.boxes) if b.name == c.box), 0xFFFF)
            self.trace.add(c.t_ns, Kind.COLLISION, struct.pack("<hhH", _mm(c.x), _mm(c.y), idx))
            self._n_collisions += 1
        self.t_ns = t1
        return out

    def _route_romeo_pins(self, events) -> None:
        trig = []
        motor = []
        mp = self.motor_pins
        for e in events:
            if e.pin == self.pin_trig and e.kind == 0:
                trig.append((e.t_ns, e.value))
                self.pin_log["trig"].append((e.t_ns, e.value))
            elif e.pin in (mp.left_dir, mp.left_pwm, mp.right_dir, mp.right_pwm):
                motor.append((e.t_ns, e.pin, e.kind, e.value))
                self.motors.feed(e.t_ns, e.pin, e.kind, e.value)
                if e.kind == 0 and e.pin in (mp.left_dir, mp.right_dir):
                    self.pin_log["m1_dir" if e.pin == mp.left_dir else "m2_dir"].append((e.t_ns, e.value))
        if motor:
            self.robot.on_pin_events(motor)
        if trig:
            for t, lvl in self.sensor.on_trig_edges(trig):
                self.romeo.drive_pin(self.pin_echo, t, lvl)
                self.pin_log["echo"].append((t, lvl))
                if lvl:
                    self._echo_rise = t
                elif self._echo_rise is not None:
                    width_ns = t - self._echo_rise
                    no_echo = width_ns >= self.sensor.no_echo_ns
                    self.trace.add(t, Kind.SENSOR, u32(width_ns // 1000) + bytes([1 if no_echo else 0]))
                    self._echo_rise = None

    def _trace_frames(self, timed_bytes, dec: FrameDecoder, kind: Kind) -> None:
        if not self.trace.enabled:
            return
        for t, b in timed_bytes:
            for m in dec.feed(bytes([b])):
                self.trace.add(t, kind, bytes([m.type, m.seq]) + trace_payload(m.type, m.payload)[:6])

    def trace_datagram(self, t: int, kind: Kind, payload: bytes) -> None:
        if not self.trace.enabled:
            return
        try:
            m = decode_datagram(payload)
            self.trace.add(t, kind, bytes([m.type]) + struct.pack("<H", m.seq) + trace_payload(m.type, m.payload)[:5])
        except ProtocolError:
            self.trace.add(t, kind, b"\xff" + payload[:7])

    def _trace_motor_changes(self) -> None:
        while self._n_motor < len(self.motors.changes):
            t, st = self.motors.changes[self._n_motor]
            l, r = self.motors.signed_duties()
            self.trace.add(t, Kind.MOTOR, struct.pack("<Bhh", MOTOR_CODES[st], l, r))
            self._n_motor += 1

    # ------------------------------------------------------------ reporting
    def counters(self) -> dict:
        ro_u = self.romeo.uart_info(ROMEO_LINK_PORT)
        hz_u = self.huzzah.uart_info(HUZZAH_LINK_PORT)
        return {
            "uart_romeo_to_huzzah32": dict(vars(self.uart_up.counters), rx_overflows=hz_u["rx_overflows"]),
            "uart_huzzah32_to_romeo": dict(vars(self.uart_down.counters), rx_overflows=ro_u["rx_overflows"]),
            "spike_line": dict(vars(self.spike_line.counters)),
            "sensor": dict(vars(self.sensor.counters)),
            "romeo_core": self.romeo.stats(),
            "huzzah32_core": self.huzzah.stats(),
        }


def _rad(deg: float) -> float:
    return math.radians(deg)


def _mm(v: float) -> int:
    return max(-32768, min(32767, int(round(v * 1000))))


class LockstepTransport:
    """rtod_host.link.Transport backed by the in-process UdpNetwork: the host
    sees a datagram once its tick time has reached the arrival instant."""

    def __init__(self, net: UdpNetwork, local: tuple = HOST_ADDR):
        self.net = net
        self.local = local
        self.now_ns = 0
        self._inbox: list[tuple[int, bytes, tuple]] = []
        self.late = 0

    def deliver(self, t_ns: int, payload: bytes, src: tuple) -> None:
        if t_ns < self.now_ns:
            self.late += 1
        self._inbox.append((t_ns, payload, src))

    def send(self, data: bytes, addr) -> None:
        self.net.send(self.now_ns, self.local, tuple(addr), bytes(data))

    def recv_nowait(self):
        if self._inbox and self._inbox[0][0] <= self.now_ns:
            _, payload, src = self._inbox.pop(0)
            return payload, src
        return None

    def wait(self, timeout: float) -> bool:
        return bool(self._inbox)

    def close(self) -> None:
        self._inbox.clear()


class LockstepRig:
    """Robot + network + host stack, all on the scheduler's virtual clock."""

    def __init__(self, scn: Scenario, trace: bool = True, backend=None, sample_path: bool = False,
                 console_sink: Callable[[bytes], None] | None = None):
        from rtod_host.link import RobotLink
        from rtod_host.runtime import HostStack, LockstepRunner

        self.scn = scn
        self.trace = Trace(enabled=trace)
        self.robot = EmulatedRobot(scn, self.trace, console_sink=console_sink)
        u = scn.links["udp"]
        (s_net,) = _seeds(scn.seed + 7919, 1)
        self.net = _built(scn, "links.udp", UdpNetwork, latency_ns=int(u["latency_ms"] * NS_PER_MS),
                          jitter_ns=int(u["jitter_ms"] * NS_PER_MS), loss=u["loss"], duplicate=u["duplicate"],
                          reorder=u["reorder"], corrupt=u["corrupt"], seed=s_net, **scn.wifi_kwargs())
        min_lat = self.net.min_latency_ns
        # quantum: whole host ticks, no longer than the fastest datagram
        self.quantum_ns = max(NS_PER_MS, (min_lat // NS_PER_MS) * NS_PER_MS)
        self.transport = LockstepTransport(self.net)
        link = RobotLink(self.transport, robot=ROBOT_ADDR)
        h = scn.host
        if backend is None:
            from rtod_host.snn import load_network, make_backend

            try:
                spec = load_network(h["network"], overrides=h["params"] or None)
                backend = make_backend(h["backend"], spec, mode=h["mode"])
            except (ValueError, TypeError, KeyError, ImportError, OSError) as e:
                raise ScenarioError(f"scenario {scn.name!r} ({scn.source}): host: {e}") from e
        self.host = HostStack(link, backend)
        self.runner = LockstepRunner(self.host)
        self.t_ns = 0
        self._commands = scn.start_commands()   # (host tick, link method, args)
        self._host_cursor = HostCursor()
        self.wall_s = 0.0
        self.sample_path = sample_path
        self.path_xy: list[tuple[float, float]] = []
        self.timing = {"host": 0.0, "boards_and_models": 0.0, "network": 0.0}

    def schedule_synth(self, at_ms: int, mode: str, a: int, b: int = 0, step: int = 0) -> None:
        self._commands.append((at_ms, "send_synth", (SYNTH_MODES[mode], a, b, step)))
        self._commands.sort(key=lambda c: c[0])

    def step(self) -> None:
        t0 = self.t_ns
        t1 = t0 + self.quantum_ns
        pc = time.perf_counter
        a = pc()
        host, link = self.host, self.host.link
        # everything arriving before t1 was sent before t0 (Q <= min latency)
        to_robot = []
        for d in self.net.deliver_until(t1 - 1):
            if tuple(d.dst) == HOST_ADDR:
                self.transport.deliver(d.t_ns, d.payload, tuple(d.src))
            elif tuple(d.dst) == ROBOT_ADDR:
                to_robot.append((d.t_ns, tuple(d.src), d.payload))
        for T in range(t0 // NS_PER_MS, t1 // NS_PER_MS):
            self.transport.now_ns = T * NS_PER_MS
            while self._commands and self._commands[0][0] <= T:
                _, method, args = self._commands.pop(0)
                getattr(link, method)(*args)
            host.tick()
        self._trace_host()
        b = pc()
        c = pc()
        sent = self.robot.step(t1, to_robot)
        d_ = pc()
        for t, src, dst, payload in sent:
            self.net.send(t, src, dst, payload)
        e = pc()
        self.timing["host"] += b - a
        self.timing["network"] += (c - b) + (e - d_)
        self.timing["boards_and_models"] += d_ - c
        self.t_ns = t1
        if self.sample_path and t1 % (20 * NS_PER_MS) < self.quantum_ns:
            p = self.robot.robot.pose
            self.path_xy.append((p.x, p.y))

    def _trace_host(self) -> None:
        if self.trace.enabled:
            self.trace.records.extend(self._host_cursor.pull(self.host))

    def run(self, duration_s: float | None = None, progress: Callable[[float, float], None] | None = None) -> dict:
        end = int(round((duration_s if duration_s is not None else self.scn.duration_s) * 1e9))
        w0 = time.perf_counter()
        next_report = 0.0
        while self.t_ns < end:
            self.step()
            if progress is not None:
                now = time.perf_counter()
                if now >= next_report:
                    progress(self.t_ns / 1e9, end / 1e9)
                    next_report = now + 0.1
        if progress is not None:
            progress(self.t_ns / 1e9, end / 1e9)
        self.wall_s += time.perf_counter() - w0
        return self.summary()

    # ------------------------------------------------------------ reporting
    def summary(self) -> dict:
        h = self.host.summary()
        net = {f"{s[0]}:{s[1]}->{d[0]}:{d[1]}": vars(c) for (s, d), c in self.net.stats.items()}
        rc = self.robot.counters()
        drops = {
            "uart_romeo_to_huzzah32": {k: rc["uart_romeo_to_huzzah32"][k] for k in rc["uart_romeo_to_huzzah32"]
                                      if k != "bytes"},
            "uart_huzzah32_to_romeo": {k: rc["uart_huzzah32_to_romeo"][k] for k in rc["uart_huzzah32_to_romeo"]
                                      if k != "bytes"},
            "spike_line_lost_short": rc["spike_line"]["lost_short"],
            "udp": {k: {kk: v for kk, v in c.items() if kk in ("lost", "duplicated", "reordered", "corrupted")}
                    for k, c in net.items()},
            "host_link": {k: v for k, v in h["link"].items() if k not in ("accepted", "sent")},
            "host_late_datagrams": self.transport.late,
        }
        bs = h.get("bridge_status")
        if bs:  # the HUZZAH32's own counters, from its last BRIDGE_STATUS datagram
            drops["bridge"] = {"uart_bad": bs[0], "udp_bad": bs[1], "udp_foreign": bs[2]}
        rs = h.get("romeo_status")
        if rs:  # the Romeo's own counters, from its last ROMEO_STATUS frame
            drops["romeo"] = {"tx_dropped": rs[0], "rx_bad": rs[1], "cmd_ignored": rs[2], "stamps_lost": rs[3]}
        return {
            "scenario": self.scn.name,
            "seed": self.scn.seed,
            "firmware": self.scn.firmware,
            "sim_time_s": self.t_ns / 1e9,
            "wall_time_s": round(self.wall_s, 3),
            "speed_x_realtime": round(self.t_ns / 1e9 / self.wall_s, 1) if self.wall_s > 0 else None,
            "quantum_ms": self.quantum_ns / NS_PER_MS,
            "tof_messages": h["tof_received"],
            "injected_spikes": h["injected"],
            "output_spikes": h["output_spikes"],
            "spike_pulses": self.robot.spike_line.counters.pulses,
            "turns": self.robot.motors.turns,
            "collisions": len(self.robot.robot.collisions),
            "pings": rc["sensor"]["pings"],
            "final_pose": [round(v, 4) for v in self.robot.robot.pose],
            "drops": drops,
            "time_breakdown_s": {k: round(v, 3) for k, v in self.timing.items()},
        }
