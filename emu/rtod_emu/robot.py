"""The robot as a declaration: boards, parts and the nets between their ports.

`declare(scenario)` says what the robot is made of, as data, built from
the scenario's robot file (`[robot] model`, rtod_emu/robots/NAME.toml;
robot_file.py reads, checks and builds it):

    boards  the two firmware boards, in the order they run within a quantum
            (the HUZZAH32 first: its spike line reaches the Romeo at the
            exact instants; the Romeo's UART bytes reach it one quantum late)
    parts   the spike line, the two UART channels, the HC-SR04s, the motor
            tracker, the arena world, the Python parts of the file
            (rtod_emu/parts.py: IR ranger, bumper, wheel encoder) and any a
            user adds: a Python object that listens to board pins and
            drives board pins
    nets    ("huzzah32.pin27", "spike_line.in"), ("spike_line.out", "romeo.pin2"), ...
    vcd     pin-level signals for pins.vcd: name -> tap
    events  the scenario's scripted WiFi link changes

and `EmulatedRobot` builds it in the C++ kernel (emu/kernel/robot.h) and
steps it. Adding a part (a second sensor, a bumper switch, a third board)
is an entry in a robot file and, for a new kind of part, a model; the
scheduler never changes. See docs/emulator.md, "Parts and nets".
"""
from __future__ import annotations

from typing import Any, Callable

from . import robot_file
from .board import Board
from .robot_file import Declaration, _seeds  # noqa: F401 (robot.Declaration, robot._seeds: their home is robot_file)
from .scenario import EVENTS, Scenario, ScenarioError

NS_PER_MS = 1_000_000
# Kind.LINK ids (rtod_link.trace.LINK_IDS)
LINK_ID_UPLINK, LINK_ID_DOWNLINK, LINK_ID_UART_UP = 1, 2, 3
ROBOT_ADDR = ("192.168.4.1", 8888)   # HUZZAH32 in AP mode (firmware/huzzah32/config.h)
HOST_ADDR = ("192.168.4.2", 8889)    # the PC
HUZZAH_LINK_PORT = 2                 # Serial2
HUZZAH_CONSOLE_PORT = 0              # Serial (USB)
ROMEO_LINK_PORT = 0                  # Serial
WORLD_STEP_NS = 20_000_000           # the arena model moves in steps of at most this
PATH_EVERY_NS = 20_000_000           # the robot's path is sampled this often (figures)

# trace kinds of the parts' records (firmware/rtod_link/python/rtod_link/trace.py Kind)
from rtod_link.trace import Kind  # noqa: E402


def boot_random_seed(seed: int, board: str, boot: int = 0) -> int:
    """The esp_random seed of one boot of a board: from the run's seed, the
    board and its boot count (a signed 64-bit value for set_config)."""
    import hashlib

    h = hashlib.sha256(f"esp_random:{seed}:{board}:{boot}".encode()).digest()
    return int.from_bytes(h[:8], "little", signed=True)


def _built(scn: Scenario, what: str, fn, *args, **kw):
    """Build one part from the scenario; a value the model rejects becomes a
    ScenarioError that names the scenario and the part."""
    try:
        return fn(*args, **kw)
    except (ValueError, TypeError, KeyError, OverflowError) as e:
        raise ScenarioError(f"scenario {scn.name!r} ({scn.source}): {what}: {e}") from e


def declare(scn: Scenario) -> Declaration:
    """The robot of a scenario as data: its robot file ([robot] model,
    rtod_emu/robots/*.toml) built with the scenario's settings
    (robot_file.build; see the module docstring)."""
    return robot_file.build(scn)


def _arena(K, arena_decl: dict):
    boxes = [K.Box(float(b["cx"]), float(b["cy"]), float(b["w"]), float(b["h"]), float(b.get("angle_deg", 0.0)),
                   str(b.get("name", f"box{i}")))
             for i, b in enumerate(arena_decl.get("boxes", []))]
    w = arena_decl.get("walled")
    if w:
        return K.Arena.walled(float(w["width"]), float(w["height"]), float(w.get("thickness", 0.05)), boxes=boxes)
    return K.Arena(boxes)


def _counters(obj) -> dict:
    c = obj.counters
    return dict(c) if isinstance(c, dict) else {k: getattr(c, k) for k in dir(c) if not k.startswith("_")}


class EmulatedRobot:
    """The robot side (both boards, their links, the sensor, the motors and
    the arena), built from `declare(scn)` in the C++ kernel. Talks UDP through
    whoever calls `step` (the lockstep scheduler, or the real-time loop)."""

    def __init__(self, scn: Scenario, trace=None, console_sink: Callable[[bytes], None] | None = None,
                 romeo_uart_sink: Callable[[bytes], None] | None = None, quantum_ns: int = 2 * NS_PER_MS,
                 fast_forward: bool = True, declaration: Declaration | None = None, sample_path: bool = False,
                 random_seed: int | None = None):
        from rtod_link.trace import Trace

        from rtod_link.native import load_rig_module

        K = load_rig_module("kernel")
        self.scn = scn
        self.trace = trace if trace is not None else Trace(enabled=False)
        self.console_sink = console_sink
        self.romeo_uart_sink = romeo_uart_sink
        self.declaration = d = declaration or declare(scn)
        self.boards: dict[str, Board] = {}
        for bd in d.boards:
            b = Board(bd["image"], name=bd["name"], core=bd.get("core", "native"), module_file=bd.get("module_file"))
            if not fast_forward:
                b.set_config(fast_forward=0)
            # the ESP32's esp_random (the bridge's session challenges): a stream
            # of its own per boot, never the same twice (a board on simavr has none)
            if b.core == "native":
                b.set_config(random_seed=boot_random_seed(scn.seed if random_seed is None else random_seed,
                                                          bd["name"], boot=0))
            self.boards[bd["name"]] = b
        self.fast_forward = fast_forward
        self.quantum_ns = int(quantum_ns)
        self.world_step_ns = WORLD_STEP_NS
        k = self.kernel = K.Robot([(bd["name"], self.boards[bd["name"]].module.api(), bd["ip"], bd["udp_port"])
                                   for bd in d.boards], quantum_ns, WORLD_STEP_NS,
                                  PATH_EVERY_NS if sample_path else 0)
        self._parts: dict[str, Any] = {}
        self._py_parts: list = []
        self._sonars: dict[str, tuple] = {}      # sensor -> (kernel module, its world source declaration)
        for p in d.parts:
            self._add_part(K, scn, k, p)
        for obj in self._py_parts:   # a Python part's view of the robot it sits on (rtod_emu.parts)
            if hasattr(obj, "attach"):
                obj.attach(self)
        for src, dst in d.nets:
            k.connect(src, dst)
        for sig, tap in d.vcd.items():
            k.add_vcd(sig, tap)
        for t, ev, target in d.events:
            link, up = EVENTS[ev]
            if link == "wifi":
                k.add_event(float(t), up, target)
            else:   # a UART part's wire: traced as Kind.LINK with its id
                k.add_uart_event(float(t), up, target, LINK_ID_UART_UP)
        k.set_trace(bool(self.trace.enabled))
        k.set_console(console_sink is not None)
        k.set_uart_sink(romeo_uart_sink is not None)
        _built(scn, "nets", k.finish)
        self.flush_trace()
        self.t_ns = 0

    def _add_part(self, K, scn, k, p: dict) -> None:
        name, typ = p["name"], p["type"]
        if typ == "spike_line":
            obj = _built(scn, "links.spike_line", k.add_spike_line, name, int(p["min_pulse_ns"]),
                         trace=bool(p.get("trace", True)))
        elif typ == "uart":
            trace_kind = p.get("trace", Kind.UART_UP if p.get("direction") == "up" else Kind.UART_DOWN)
            obj = _built(scn, "links.uart", k.add_uart, name, float(p["drop"]), float(p["flip"]), int(p["seed"]),
                         int(trace_kind))
        elif typ == "motors":
            ld, lp, rd, rp = p["pins"]
            lf, rf = p.get("forward_levels", (1, 1))
            obj = k.add_motors(name, ld, lp, rd, rp, int(lf), int(rf), trace=bool(p.get("trace", True)))
        elif typ == "world":
            arena = _built(scn, "arena", _arena, K, p["arena"])
            ld, lp, rd, rp = p["pins"]
            lf, rf = p.get("forward_levels", (1, 1))
            obj = _built(scn, "robot", k.add_world, name, arena, p["x"], p["y"], p["heading"],
                         float(p["wheel_base_m"]), float(p["max_wheel_speed_mps"]), float(p["radius_m"]),
                         float(p["sensor_offset_m"]), ld, lp, rd, rp, int(lf), int(rf))
        elif typ == "hcsr04":
            obj = _built(scn, "sensor", k.add_sensor, name, float(p["temperature_c"]), float(p["noise_std_us"]),
                         float(p["echo_delay_us"]), float(p["max_range_m"]), int(p["seed"]))
            if p.get("trace_index"):
                k.set_sensor_trace_index(name, int(p["trace_index"]))
            src = p["source"]
            if src["type"] == "world":
                _built(scn, "sensor", k.set_sensor_source_world, name, src["world"], float(src["cone_half_deg"]),
                       int(src["rays"]), float(src["max_incidence_deg"]), float(src["max_range_m"]),
                       src.get("mount"))
                self._sonars[name] = (K, src)
            elif src["type"] == "steps":
                _built(scn, "sensor.profile", k.set_sensor_source_steps, name,
                       [(float(t), None if cm is None else float(cm)) for t, cm in src["points"]])
            elif src["type"] == "python":
                k.set_sensor_source_python(name, src["fn"])
            else:
                k.set_sensor_source_none(name)
        elif typ == "echo_replay":   # recorded echoes in the sensor's place (tools/rtod_tools/replay)
            obj = _built(scn, "echo_replay", k.add_echo_replay, name, list(p["pings"]),
                         int(p.get("trig_tolerance_ns", 0)))
        elif typ == "python":
            obj = p["model"]
            k.add_py_part(name, obj, list(p.get("listen", [])))
            self._py_parts.append(obj)
        else:
            raise ScenarioError(f"unknown part type {typ!r} (part {name!r})")
        self._parts[name] = obj

    # ------------------------------------------------------------ stepping
    def step(self, t1: int, udp_in=()) -> list[tuple[int, tuple, tuple, bytes]]:
        """Advance the robot to t1 (one quantum). `udp_in`: [(t_ns, (src_ip,
        src_port), payload)] arriving at the HUZZAH32. Returns datagrams it
        sent: (t_ns, src, dst, payload)."""
        out = self.kernel.step(int(t1), list(udp_in))
        self._after()
        self.t_ns = int(t1)
        return out

    def run_quanta(self, t_end: int, udp_in=(), beats=None, up=None) -> tuple[list[tuple[int, tuple, tuple, bytes]], int]:
        """Quanta up to t_end, idle stretches in one move; `udp_in`: every
        datagram [(t_ns, (src_ip, src_port), payload)] that arrives at the
        HUZZAH32 before t_end (the caller knows them), in arrival order, each
        delivered in its quantum as step() would. Stops after the first
        quantum that sends a datagram or console/sink bytes (the caller hands
        those to the sinks with flush_sinks() at the instant it chooses).
        Returns (the datagrams sent, how many of udp_in were delivered).
        `beats` (the kernel's HostBeats): the host's heartbeats, sent into
        the network and delivered during the run (tools/rtod_tools/cosim.py);
        `up` (a HostBeats as the robot's leg): the robot's datagrams to the
        host sent into the network by the kernel, the run going on past the
        ones the host only counts (the first up.sent returned are those)."""
        out, used = self.kernel.run_quanta(int(t_end), list(udp_in), beats, up)
        self.t_ns = self.kernel.t_ns
        return out, used

    @property
    def quanta_stepped(self) -> int:
        return self.kernel.steps

    def next_activity(self) -> int:
        """The earliest instant anything in the robot can happen (ns)."""
        return self.kernel.next_activity()

    def advance_idle(self, t_ns: int) -> None:
        """Move to t_ns when nothing happens before it (next_activity() >= t_ns)."""
        self.kernel.advance_idle(int(t_ns))
        self._after()
        self.t_ns = int(t_ns)

    def set_peek(self, t_ns: int) -> None:
        """How far ahead the boards may verify their idle windows."""
        self.kernel.set_peek(int(t_ns))

    def flush_sinks(self) -> None:
        """Console and UART-sink bytes produced so far, to their sinks."""
        self._after()

    def _after(self) -> None:
        if self.console_sink is not None:
            data = self.kernel.take_console()
            if data:
                self.console_sink(data)
        if self.romeo_uart_sink is not None:
            data = self.kernel.take_uart_sink()
            if data:
                self.romeo_uart_sink(data)

    def take_trace(self) -> list[tuple[int, int, bytes, int]]:
        """Robot records since the last call: (t_ns, kind, data, quantum end)."""
        return self.kernel.take_trace()

    def flush_trace(self) -> None:
        """Append the robot's new records to its own trace (a caller that
        does not merge them with a host's, as the real-time loop)."""
        if self.trace.enabled:
            self.trace.records.extend((t, k, d) for t, k, d, _q in self.kernel.take_trace())

    def take_path(self) -> list[tuple[float, float]]:
        return self.kernel.take_path()

    # ------------------------------------------------------------ the parts
    def _rig_board(self, name: str, why: str) -> Board:
        try:
            return self.boards[name]
        except KeyError:
            raise ScenarioError(f"the robot ({self.scn.robot_model_path()}) has no board named {name!r}: {why} "
                                f"(its boards: {', '.join(self.boards)})") from None

    @property
    def romeo(self) -> Board:
        return self._rig_board("romeo", "the rig's host and counters read the robot's controller as 'romeo'")

    @property
    def huzzah(self) -> Board:
        return self._rig_board("huzzah32", "the host's link to the robot runs through the bridge 'huzzah32'")

    @property
    def robot(self):
        """The arena world's differential-drive robot (pose, collisions, sensor_at)."""
        return self._parts["world"]

    @property
    def world(self):
        """The arena world's robot, or None when the declaration has no world
        (a replay: the recorded echoes are the sensor)."""
        return self._parts.get("world")

    @property
    def arena(self):
        return self.kernel.arena("world")

    def sonar_echo_at(self, t_ns: int, sensor: str = "sensor"):
        """What an arena sensor sees at virtual time `t_ns` (within the
        robot's 1 s of pose history): the kernel's own ray cast, the one the
        run's HC-SR04 uses, from the sensor's pose then, with the sensor's
        declared cone, rays and limits. An Echo (distance_m, incidence_deg)
        or None (nothing in the cone). ScenarioError for a sensor whose
        distance source is not the arena."""
        if sensor not in self._sonars:
            raise ScenarioError(f"sensor {sensor!r} does not look into an arena (its source is not the world)")
        K, src = self._sonars[sensor]
        sonar = K.SonarArenaSource(self.kernel.arena(src["world"]), self._parts[src["world"]],
                                   cone_half_deg=float(src["cone_half_deg"]), rays=int(src["rays"]),
                                   max_incidence_deg=float(src["max_incidence_deg"]),
                                   max_range_m=float(src["max_range_m"]))
        if src.get("mount") is not None:
            sonar.set_mount(*src["mount"])
        x, y, h = sonar.pose_at(int(t_ns))
        return sonar.echo_from(x, y, h)

    @property
    def spike_line(self):
        return self._parts["spike_line"]

    @property
    def sensor(self):
        return self._parts["sensor"]

    @property
    def motors(self):
        return self._parts["motors"]

    @property
    def uart_up(self):
        return self._parts["uart_up"]

    @property
    def uart_down(self):
        return self._parts["uart_down"]

    @property
    def pin_log(self) -> dict[str, list[tuple[int, int]]]:
        return self.kernel.vcd()

    def counters(self) -> dict:
        ro_u = self.romeo.uart_info(ROMEO_LINK_PORT)
        hz_u = self.huzzah.uart_info(HUZZAH_LINK_PORT)
        sensor = self._parts.get("sensor")
        out = {
            "uart_romeo_to_huzzah32": dict(_counters(self.uart_up), rx_overflows=hz_u["rx_overflows"]),
            "uart_huzzah32_to_romeo": dict(_counters(self.uart_down), rx_overflows=ro_u["rx_overflows"]),
            # a declaration without the spike line (a replay that drives the Romeo's pin from a recording)
            "spike_line": _counters(self.spike_line) if "spike_line" in self._parts else {"pulses": None,
                                                                                          "lost_short": None},
            # a declaration without the C++ HC-SR04 (e.g. a Python model in its place) has no pings counter
            "sensor": _counters(sensor) if sensor is not None else {"pings": None},
            "romeo_core": self.romeo.stats(),
            "huzzah32_core": self.huzzah.stats(),
        }
        for p in self.declaration.parts:   # a Python part may publish `counters` (a dict)
            if p["type"] == "hcsr04" and p["name"] != "sensor":   # a robot's further sonars
                out[p["name"]] = _counters(self._parts[p["name"]])
            if p["type"] == "python" and isinstance(getattr(p["model"], "counters", None), dict):
                out[p["name"]] = dict(p["model"].counters)
        return out


__all__ = ["Declaration", "declare", "EmulatedRobot", "ROBOT_ADDR", "HOST_ADDR", "HUZZAH_LINK_PORT",
           "HUZZAH_CONSOLE_PORT", "ROMEO_LINK_PORT", "NS_PER_MS", "WORLD_STEP_NS"]
