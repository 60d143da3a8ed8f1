"""Robot files: a robot as data (`robots/NAME.toml`): boards, parts, nets.

A scenario picks its robot with `[robot] model = "NAME"` (a file shipped in
`rtod_emu/robots/`, or the path of a .toml file: scenario.robot_model_file);
`romeo_huzzah32` (the published robot) is the default. `load(path)` reads
and checks a file (its
structure, part types, parameters, ports and nets: every problem a
ScenarioError naming the file and the part or net); `build(scn)` turns the
scenario's robot into the kernel's `robot.Declaration` (the pins resolved
through the boards' config.h, the scenario's [robot], [sensor] and [links]
applied, the run's seeds given out). The format and each part type's
parameters: docs/emulator.md, "Parts and nets".
"""
from __future__ import annotations

import functools
import hashlib
import math
import random
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .scenario import EVENTS, ROBOTS_DIR, ScenarioError  # noqa: F401 (ROBOTS_DIR: the shipped robot files)

# endpoints that are not a board or a part: the lockstep network (a board's
# udp), the bridge's console and the Romeo-UART tap (a UART's bytes, as read)
SPECIAL = ("network", "console", "uart_sink")
BOARD_KEYS = ("name", "image", "sketch", "kind", "core", "config", "ip", "udp_port")
BOARD_KINDS = ("romeo", "huzzah32")
# pins per board kind (emu/core/rtod_core.h kNumPins); A0.. on the Romeo are 14..19
NUM_PINS = {"romeo": 20, "huzzah32": 40}
ANALOG_BASE = {"romeo": 14}

_F, _I, _S, _B = "number", "integer", "string", "bool"
# the pose of a sensor on the robot: x forward, y to the left (m), heading (deg, counter-clockwise)
_POSE = {"x": (_F, None, -10.0, 10.0), "y": (_F, 0.0, -10.0, 10.0), "heading_deg": (_F, 0.0, -360.0, 360.0)}
# an HC-SR04's parameters: the scenario's [sensor] keys of the same names give them (docs)
HCSR04_PARAMS = ("temperature_c", "noise_std_us", "echo_delay_us", "cone_half_deg", "rays", "max_incidence_deg",
                 "max_range_m")


@dataclass(frozen=True)
class PartType:
    """A part type: its ports ("in": fed by a board output, "out": drives a
    board input; `optional` need no net) and its parameters (name -> (kind,
    default, lo, hi); default None: given by the scenario, or `required`)."""
    ports: dict
    params: dict
    optional: tuple = ()
    required: tuple = ()
    doc: str = ""


PART_TYPES: dict[str, PartType] = {
    "spike_line": PartType({"in": "in", "out": "out"}, {"min_pulse_ns": (_I, None, 0, 10**9),
                                                        "trace": (_B, True, None, None)},
                           doc="the HUZZAH32 -> Romeo spike wire (min_pulse_ns: [links.spike_line]); a wire that "
                               "carries levels (the three-sonar robot's side lines) with trace = false: no "
                               "SPIKE_PULSE records"),
    "uart": PartType({"in": "in", "out": "out"}, {"direction": (_S, None, ("up", "down"), None),
                                                  "label": (_S, "", None, None)}, required=("direction",),
                     doc="a UART wire; direction up = romeo -> huzzah32 (trace uart_up, the uart_cut events), "
                         "down = huzzah32 -> romeo; drop/flip: [links.uart]"),
    "motors": PartType({"left_dir": "in", "left_pwm": "in", "right_dir": "in", "right_pwm": "in",
                        "out": "world"},
                       {"left_forward_level": (_I, 1, 0, 1), "right_forward_level": (_I, 1, 0, 1),
                        "trace": (_B, True, None, None)}, optional=("out",),
                       doc="the motor driver (L298-like: a direction pin and a PWM pin per motor)"),
    "world": PartType({"motors": "from_motors"}, {}, optional=("motors",),
                      doc="the arena and the robot's differential drive ([robot] pose, wheel_base_m, ...)"),
    "hcsr04": PartType({"trig": "in", "echo": "out"},
                       dict(_POSE, temperature_c=(_F, None, -60.0, 80.0), noise_std_us=(_F, None, 0.0, 1e6),
                            echo_delay_us=(_F, None, 0.0, 1e6), cone_half_deg=(_F, None, 0.0, 89.9),
                            rays=(_I, None, 1, 1024), max_incidence_deg=(_F, None, 0.0, 90.0),
                            max_range_m=(_F, None, 0.021, 1000.0)),
                       doc="an HC-SR04 ultrasonic ranger looking into the arena from its pose"),
    "ir_gp2y0a21": PartType({"out": "analog"},
                            dict(_POSE, noise_std_v=(_F, 0.0, 0.0, 5.0), period_ms=(_F, 38.3, 1.0, 1000.0),
                                 vref_v=(_F, 5.0, 1.0, 5.5), adc_bits=(_I, 10, 8, 16),
                                 max_range_m=(_F, 1.5, 0.1, 10.0)),
                            doc="a Sharp GP2Y0A21YK0F IR ranger: its output voltage to analogRead on an ADC pin"),
    "bumper": PartType({"out": "out"}, {"closed_level": (_I, 0, 0, 1)},
                       doc="a switch closed while the robot's footprint touches the arena"),
    "wheel_encoder": PartType({"out": "out"}, {"wheel": (_S, None, ("left", "right"), None),
                                               "pulses_per_rev": (_I, 20, 1, 10000),
                                               "wheel_diameter_m": (_F, 0.065, 0.005, 1.0)},
                              required=("wheel",), doc="a wheel encoder: pulses_per_rev pulses per turn of one wheel"),
}
PY_PART_TYPES = ("ir_gp2y0a21", "bumper", "wheel_encoder")   # models in rtod_emu.parts


@dataclass(frozen=True)
class RobotFile:
    path: Path
    name: str
    description: str
    boards: tuple
    parts: tuple
    nets: tuple
    vcd: dict

    def where(self) -> str:
        return f"robot file {self.path}"


def _endpoint(ep, where: str) -> tuple[str, str]:
    if not isinstance(ep, str) or not ep:
        raise ScenarioError(f"{where}: an endpoint is a string \"name.port\", got {ep!r}")
    if ep in SPECIAL:
        return ep, ""
    name, dot, port = ep.partition(".")
    if not dot or not name or not port:
        raise ScenarioError(f"{where}: endpoint {ep!r} is not \"name.port\" (or one of {', '.join(SPECIAL)})")
    return name, port


_BOARD_PORT = re.compile(r"^(pin\d+|A\d+|PIN_\w+|uart\d+|udp)$")


def _check_param(where: str, key: str, v, spec) -> Any:
    kind, _default, lo, hi = spec
    if kind == _B:
        if not isinstance(v, bool):
            raise ScenarioError(f"{where}: {key} must be true or false, got {v!r}")
        return v
    if kind == _S:
        if not isinstance(v, str) or (isinstance(lo, tuple) and v not in lo):
            want = f"one of {', '.join(lo)}" if isinstance(lo, tuple) else "a string"
            raise ScenarioError(f"{where}: {key} must be {want}, got {v!r}")
        return v
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (kind == _I and not isinstance(v, int)):
        raise ScenarioError(f"{where}: {key} must be {'an integer' if kind == _I else 'a number'}, got {v!r}")
    if not math.isfinite(v) or (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ScenarioError(f"{where}: {key} must be in {lo:g}..{hi:g}, got {v!r}")
    return v


def load(path: str | Path) -> RobotFile:
    """Read and check a robot file (see the module docstring); cached while
    the file is unchanged."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError as e:
        raise ScenarioError(f"robot file {path}: {e.strerror or e}") from None
    return _load(path, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=64)
def _load(path: Path, _mtime_ns: int, _size: int) -> RobotFile:
    here = f"robot file {path}"
    try:
        d = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{here}: not a valid TOML file: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{here}: {getattr(e, 'strerror', None) or e}") from None
    known = ("name", "description", "boards", "parts", "nets", "vcd", "defaults")   # defaults: scenario.py
    for k in d:
        if k not in known:
            raise ScenarioError(f"{here}: unknown key {k!r} (known: {', '.join(known)})")
    boards, names = [], {}
    for i, b in enumerate(d.get("boards", [])):
        w = f"{here}: boards[{i}]"
        if not isinstance(b, dict) or not isinstance(b.get("name"), str) or not b["name"]:
            raise ScenarioError(f"{w}: a [[boards]] table with a name")
        w = f"{here}: board {b['name']!r}"
        for k in b:
            if k not in BOARD_KEYS:
                raise ScenarioError(f"{w}: unknown key {k!r} (known: {', '.join(BOARD_KEYS)})")
        if ("image" in b) == ("sketch" in b):
            raise ScenarioError(f"{w}: give an image or a sketch folder (one of them)")
        for k in ("image", "sketch", "core", "config", "ip", "kind"):
            if k in b and not isinstance(b[k], str):
                raise ScenarioError(f"{w}: {k} must be a string, got {b[k]!r}")
        b = dict(b)
        if "sketch" in b:
            if b.get("kind") not in BOARD_KINDS:
                raise ScenarioError(f"{w}: a sketch board needs kind = one of {', '.join(BOARD_KINDS)}")
            b["sketch"] = str((path.parent / b["sketch"]).resolve())
        if b.get("image", "").startswith("@"):
            if b["image"] not in ("@firmware", "@bridge"):
                raise ScenarioError(f"{w}: image {b['image']!r}: the scenario references are @firmware, @bridge")
        elif "image" in b:
            from .images import IMAGES

            if b["image"] not in IMAGES:
                raise ScenarioError(f"{w}: unknown image {b['image']!r} (known: {', '.join(IMAGES)}, @firmware, "
                                    "@bridge; or sketch = \"folder\")")
        core = b.get("core", "native")
        if core not in ("native", "simavr", "@romeo_core"):
            raise ScenarioError(f"{w}: core must be native, simavr or @romeo_core, got {core!r}")
        if "udp_port" in b and not (isinstance(b["udp_port"], int) and 0 <= b["udp_port"] <= 65535):
            raise ScenarioError(f"{w}: udp_port must be an integer 0..65535, got {b['udp_port']!r}")
        if b["name"] in names or b["name"] in SPECIAL:
            raise ScenarioError(f"{w}: the name is taken")
        names[b["name"]] = "board"
        boards.append(b)
    if not boards:
        raise ScenarioError(f"{here}: no [[boards]]")
    parts = []
    for i, p in enumerate(d.get("parts", [])):
        if not isinstance(p, dict) or not isinstance(p.get("name"), str) or not p["name"]:
            raise ScenarioError(f"{here}: parts[{i}]: a [[parts]] table with a name and a type")
        w = f"{here}: part {p['name']!r}"
        typ = p.get("type")
        if typ not in PART_TYPES:
            raise ScenarioError(f"{w}: unknown part type {typ!r} (known: {', '.join(PART_TYPES)})")
        pt = PART_TYPES[typ]
        if p["name"] in names or p["name"] in SPECIAL or "." in p["name"]:
            raise ScenarioError(f"{w}: the name is taken (or has a dot)")
        names[p["name"]] = typ
        params = {}
        for k, v in p.items():
            if k in ("name", "type"):
                continue
            if k in ("nets", "vcd") and k not in pt.params:
                raise ScenarioError(f"{w}: {k!r} is a top-level key of the robot file: in TOML it goes before the "
                                    "first [[boards]] table (after a [[parts]] table it belongs to that part)")
            if k not in pt.params:
                raise ScenarioError(f"{w} ({typ}): unknown parameter {k!r} (known: {', '.join(pt.params) or 'none'})")
            params[k] = _check_param(f"{w} ({typ})", k, v, pt.params[k])
        for k in pt.required:
            if k not in params:
                raise ScenarioError(f"{w} ({typ}): parameter {k!r} is required")
        parts.append({"name": p["name"], "type": typ, "params": params})
    nets = d.get("nets", [])
    if not isinstance(nets, list):
        raise ScenarioError(f"{here}: nets must be a list of [\"src.port\", \"dst.port\"] pairs")
    checked: list[tuple[str, str]] = []
    used: dict[tuple[str, str], list] = {}
    for net in nets:
        w = f"{here}: net {net!r}"
        if not (isinstance(net, list) and len(net) == 2):
            raise ScenarioError(f"{w}: a net is a pair [\"src.port\", \"dst.port\"]")
        (sn, sp), (dn, dp) = _endpoint(net[0], w), _endpoint(net[1], w)
        for n, port, end in ((sn, sp, "src"), (dn, dp, "dst")):
            if n in SPECIAL:
                if end == "src":
                    raise ScenarioError(f"{w}: {n!r} only receives (it is a net's destination)")
                continue
            if n not in names:
                raise ScenarioError(f"{w}: no board or part named {n!r} (boards and parts: {', '.join(names)})")
            if names[n] == "board":
                if not _BOARD_PORT.match(port):
                    raise ScenarioError(f"{w}: board {n!r} has no port {port!r} "
                                        "(pinN, AN, a config.h pin constant PIN_..., uartN, udp)")
                continue
            pt = PART_TYPES[names[n]]
            if port not in pt.ports:
                raise ScenarioError(f"{w}: part {n!r} ({names[n]}) has no port {port!r} "
                                    f"(ports: {', '.join(pt.ports)})")
            direction = pt.ports[port]
            if (end == "src") != (direction in ("out", "analog", "world")):
                raise ScenarioError(f"{w}: port {n}.{port} is {'an output' if end == 'dst' else 'an input'}: "
                                    f"it cannot be the net's {'destination' if end == 'dst' else 'source'}")
            used.setdefault((n, port), []).append(net)
        # what may feed what
        sk, dk = names.get(sn, sn), names.get(dn, dn)
        if sk == "board":
            if sp == "udp" and dn != "network" or dn == "network" and sp != "udp":
                raise ScenarioError(f"{w}: a board's udp goes to \"network\" (and only there)")
            if sp.startswith("uart") != (dn in ("console", "uart_sink") or dk == "uart"):
                raise ScenarioError(f"{w}: a board's uartN feeds a uart part's in, console or uart_sink; "
                                    "a pin feeds a part's input")
            if dk == "board":
                raise ScenarioError(f"{w}: a board cannot feed a board directly (put a part between)")
        else:
            if dk == "world" and sk != "motors":
                raise ScenarioError(f"{w}: a world's motors come from a motors part's out")
            if dk == "board":
                to_uart, to_pin = dp.startswith("uart"), dp.startswith(("pin", "PIN_", "A"))
                if (sk == "uart" and not to_uart) or (sk != "uart" and not to_pin):
                    raise ScenarioError(f"{w}: {sn}.{sp} cannot drive {dn}.{dp} "
                                        f"({'a uart part drives a uartN' if sk == 'uart' else 'it drives a pin'})")
            elif dk != "world":
                raise ScenarioError(f"{w}: a part's output drives a board input (or a motors part a world)")
        checked.append((net[0], net[1]))
    for p in parts:
        pt = PART_TYPES[p["type"]]
        for port in pt.ports:
            if port not in pt.optional and (p["name"], port) not in used:
                raise ScenarioError(f"{here}: part {p['name']!r} ({p['type']}): port {port!r} is not connected "
                                    "to anything (no net)")
        for port, direction in pt.ports.items():
            if len(used.get((p["name"], port), [])) > 1:
                raise ScenarioError(f"{here}: part {p['name']!r} ({p['type']}): "
                                    f"{'input' if direction in ('in', 'from_motors') else 'output'} {port!r} is in "
                                    f"more than one net ({', '.join(map(repr, used[(p['name'], port)]))})")
    vcd = d.get("vcd", {})
    if not isinstance(vcd, dict) or not all(isinstance(v, str) for v in vcd.values()):
        raise ScenarioError(f"{here}: [vcd] maps signal names to taps (\"board.pin\", \"part.port\")")
    for sig, tap in vcd.items():
        n, port = _endpoint(tap, f"{here}: vcd {sig!r}")
        ok = (names.get(n) == "board" and port.startswith(("pin", "PIN_", "A"))) or \
             (names.get(n) == "spike_line" and port == "out") or (names.get(n) == "hcsr04" and port == "echo")
        if not ok:
            raise ScenarioError(f"{here}: vcd {sig!r}: unknown tap {tap!r} (a board pin, <spike_line>.out, "
                                "<hcsr04>.echo)")
    return RobotFile(path, str(d.get("name", path.stem)), str(d.get("description", "")), tuple(boards),
                     tuple(parts), tuple(checked), dict(vcd))


# ---------------------------------------------------------------- building
@dataclass
class Declaration:
    boards: list[dict] = field(default_factory=list)
    parts: list[dict] = field(default_factory=list)
    nets: list[tuple[str, str]] = field(default_factory=list)
    vcd: dict[str, str] = field(default_factory=dict)
    # (t_s, event, target): wifi_up|wifi_down of a board, uart_cut|uart_restore of a UART part (the
    # UDP direction events are the network's: cosim.py)
    events: list[tuple[float, str, str]] = field(default_factory=list)

    def part(self, name: str) -> dict:
        for p in self.parts:
            if p["name"] == name:
                return p
        raise KeyError(name)


def _seeds(seed: int, n: int) -> list[int]:
    r = random.Random(seed)
    return [r.getrandbits(32) for _ in range(n)]


def part_seed(seed: int, part: str) -> int:
    """A part's own 32-bit stream seed, from the run's seed and its name (the
    parts of today's robot keep the run's first streams: build())."""
    h = hashlib.sha256(f"part:{seed}:{part}".encode()).digest()
    return int.from_bytes(h[:4], "little")


class _Pins:
    """A board's pin names: pinN, AN, or a config.h constant (PIN_TRIG)."""

    def __init__(self, rf: RobotFile, board: dict, kind: str, consts: dict[str, int], cfg_name: str):
        self.rf, self.board, self.kind, self.consts, self.cfg = rf, board, kind, consts, cfg_name

    def pin(self, port: str, net) -> int:
        w = f"{self.rf.where()}: net {list(net)!r}" if net is not None else self.rf.where()
        b = self.board["name"]
        if port.startswith("PIN_"):
            if port not in self.consts:
                names = ", ".join(k for k in sorted(self.consts) if k.startswith("PIN_"))
                raise ScenarioError(f"{w}: {b}.{port}: the firmware's config.h ({self.cfg}) has no {port} "
                                    f"(its pins: {names or 'none'})")
            n = self.consts[port]
        elif port.startswith("A"):
            if self.kind not in ANALOG_BASE:
                raise ScenarioError(f"{w}: {b}.{port}: analog pin names are the Romeo's; give pinN")
            n = ANALOG_BASE[self.kind] + int(port[1:])
        else:
            n = int(port[3:])
        if not 0 <= n < NUM_PINS.get(self.kind, 256):
            raise ScenarioError(f"{w}: {b}.{port}: board {b!r} ({self.kind}) has pins 0..{NUM_PINS[self.kind] - 1}")
        return n


def _board_kind(b: dict, image: str) -> str:
    if b.get("kind"):
        return b["kind"]
    return "huzzah32" if image.startswith("huzzah32") or b.get("config") == "huzzah32" else "romeo"


def build(scn) -> Declaration:
    """The scenario's robot as a robot.Declaration (see the module docstring)."""
    from . import firmware_config
    from .scenario import FIRMWARE_IMAGES

    rf = load(scn.robot_model_path())
    here = rf.where()
    s_uart_up, s_uart_down, s_sensor, _ = _seeds(scn.seed, 4)
    u = scn.links["uart"]
    r = scn.robot
    sn = scn.sensor
    d = Declaration()
    pins: dict[str, _Pins] = {}
    for b in rf.boards:
        image = b.get("image")
        consts: dict[str, int] = {}
        cfg = b.get("config", "")
        if "sketch" in b:
            from .sketch import build_sketch

            image = build_sketch(b["sketch"], b["kind"])["image"]
            consts = firmware_config.constants_of_folder(b["sketch"], like=cfg or "romeo_ble")
            cfg = str(Path(b["sketch"]) / "config.h")
        elif image == "@bridge":
            image = scn.bridge_image()
        elif image == "@firmware":
            if scn.firmware not in FIRMWARE_IMAGES:   # a sketch folder (scenario.py): its own config.h
                from .sketch import build_sketch

                consts = firmware_config.constants_of_folder(scn.firmware, like=cfg or "romeo_ble")
                cfg = str(Path(scn.firmware) / "config.h")
                image = build_sketch(scn.firmware, b.get("kind", "romeo"))["image"]
            else:
                image = scn.firmware
        if not consts and b.get("config"):
            try:
                consts = firmware_config.constants(b["config"])
            except firmware_config.FirmwareConfigError as e:
                raise ScenarioError(f"{here}: board {b['name']!r}: config {b['config']!r}: {e}") from None
        core = b.get("core", "native")
        if core == "@romeo_core":
            core = scn.romeo_core
        entry = {"name": b["name"], "image": image, "ip": b.get("ip", "0.0.0.0"), "udp_port": int(b.get("udp_port", 0))}
        if core != "native" or "core" in b:
            entry["core"] = core
        d.boards.append(entry)
        pins[b["name"]] = _Pins(rf, b, _board_kind(b, image), consts, cfg or "none")
    # the kernel's ports: a board port with its pin number
    def kport(ep: str, net) -> str:
        n, port = (ep, "") if ep in SPECIAL else ep.split(".", 1)
        if n in pins and not port.startswith(("uart", "udp")):
            return f"{n}.pin{pins[n].pin(port, net)}"
        return ep

    types = {p["name"]: p["type"] for p in rf.parts}
    motor_pins: dict[str, dict] = {}
    py_out: dict[str, tuple[str, int]] = {}
    sonars = [p["name"] for p in rf.parts if p["type"] == "hcsr04"]
    first_sonar = sonars[0] if sonars else None
    kernel_nets: list[tuple[str, str]] = []
    driven: dict[str, list] = {}   # a board input pin -> the net that drives it
    for net in rf.nets:
        src, dst = kport(net[0], net), kport(net[1], net)
        if dst.split(".")[0] in pins and ".pin" in dst:
            if dst in driven:
                raise ScenarioError(f"{here}: net {list(net)!r}: {dst} is driven twice (also by net "
                                    f"{list(driven[dst])!r})")
            driven[dst] = net
        sname, sport = src.split(".", 1) if "." in src else (src, "")
        dname, dport = dst.split(".", 1) if "." in dst else (dst, "")
        if types.get(dname) == "motors":     # a motor pin: the kernel's motors.in, its role from the port
            motor_pins.setdefault(dname, {})[dport] = int(sport[3:])
            kernel_nets.append((src, f"{dname}.in"))
        elif types.get(sname) in PY_PART_TYPES:
            py_out[sname] = (dname, int(dport[3:]))
            kind = pins[dname].kind
            if PART_TYPES[types[sname]].ports[sport] == "analog" and kind in ANALOG_BASE and \
                    not ANALOG_BASE[kind] <= py_out[sname][1] < NUM_PINS[kind]:
                raise ScenarioError(f"{here}: net {list(net)!r}: {net[1]} is not an analog input of the {kind} "
                                    f"(A0..A{NUM_PINS[kind] - ANALOG_BASE[kind] - 1})")
        else:
            kernel_nets.append((src, dst))
    networked = next((n.split(".")[0] for n, m in rf.nets if m == "network"), None)
    for n in sn.get("parts", {}):
        if types.get(n) != "hcsr04":
            raise ScenarioError(f"scenario {scn.name!r}: sensor.parts.{n}: the robot ({here}) has no hcsr04 part "
                                f"named {n!r} (its hcsr04 parts: "
                                f"{', '.join(q for q, t in types.items() if t == 'hcsr04') or 'none'})")
    for p in rf.parts:
        name, typ, prm = p["name"], p["type"], p["params"]
        w = f"{here}: part {name!r} ({typ})"
        if typ == "spike_line":
            d.parts.append({"name": name, "type": "spike_line",
                            "min_pulse_ns": int(prm.get("min_pulse_ns", scn.links["spike_line"]["min_pulse_ns"])),
                            "trace": bool(prm.get("trace", True))})
        elif typ == "uart":
            up = prm["direction"] == "up"
            d.parts.append({"name": name, "type": "uart", "label": prm.get("label") or
                            ("romeo->huzzah32" if up else "huzzah32->romeo"), "drop": u["drop"], "flip": u["flip"],
                            "seed": s_uart_up if up else s_uart_down, "direction": prm["direction"]})
        elif typ == "motors":
            mp = motor_pins.get(name, {})
            d.parts.append({"name": name, "type": "motors",
                            "pins": (mp["left_dir"], mp["left_pwm"], mp["right_dir"], mp["right_pwm"]),
                            "forward_levels": (prm.get("left_forward_level", 1), prm.get("right_forward_level", 1)),
                            "trace": prm.get("trace", True)})
        elif typ == "world":
            feeders = [m for m, wd in ((a.split(".")[0], b) for a, b in rf.nets) if wd == f"{name}.motors"]
            if not feeders:
                raise ScenarioError(f"{w}: no motors part drives it (a net [\"motors.out\", \"{name}.motors\"])")
            mp = motor_pins[feeders[0]]
            d.parts.append({"name": name, "type": "world", "arena": scn.arena, "x": float(r["x"]), "y": float(r["y"]),
                            "heading": math.radians(float(r["heading_deg"])), "wheel_base_m": r["wheel_base_m"],
                            "max_wheel_speed_mps": r["max_wheel_speed_mps"], "radius_m": r["radius_m"],
                            "sensor_offset_m": r["sensor_offset_m"],
                            "pins": (mp["left_dir"], mp["left_pwm"], mp["right_dir"], mp["right_pwm"]),
                            "forward_levels": next(q["forward_levels"] for q in d.parts if q["name"] == feeders[0])})
        elif typ == "hcsr04":
            # scenario [sensor] < the robot file's part < the scenario's [sensor.parts.NAME]
            over = sn.get("parts", {}).get(name, {})
            if not isinstance(over, dict):
                raise ScenarioError(f"scenario {scn.name!r}: sensor.parts.{name} must be a table")
            v = {k: sn[k] for k in HCSR04_PARAMS}
            v.update({k: prm[k] for k in HCSR04_PARAMS if k in prm})
            pose = {"x": prm.get("x", r["sensor_offset_m"]), "y": prm.get("y", 0.0),
                    "heading_deg": prm.get("heading_deg", 0.0)}
            spec = PART_TYPES["hcsr04"].params
            for k, val in over.items():
                if k not in spec:
                    raise ScenarioError(f"scenario {scn.name!r}: sensor.parts.{name}: unknown key {k!r} "
                                        f"(known: {', '.join(spec)})")
                _check_param(f"scenario {scn.name!r}: sensor.parts.{name}", k, val, spec[k])
                (pose if k in pose else v)[k] = val
            if sn["source"] == "arena":
                source: dict = {"type": "world", "world": next((q for q, t in types.items() if t == "world"), "world"),
                                "cone_half_deg": v["cone_half_deg"], "rays": v["rays"],
                                "max_incidence_deg": v["max_incidence_deg"], "max_range_m": v["max_range_m"],
                                "mount": (float(pose["x"]), float(pose["y"]), math.radians(float(pose["heading_deg"])))}
            elif sn["source"] == "profile":
                source = {"type": "steps", "points": scn.profile_points()}
            else:
                source = {"type": "none"}
            d.parts.append({"name": name, "type": "hcsr04", "temperature_c": v["temperature_c"],
                            "noise_std_us": v["noise_std_us"], "echo_delay_us": v["echo_delay_us"],
                            "max_range_m": v["max_range_m"],
                            "seed": s_sensor if name == first_sonar else part_seed(scn.seed, name), "source": source,
                            # which sonar pinged, in its SENSOR trace records: the first none (today's records)
                            "trace_index": sonars.index(name)})
        else:   # a Python model (rtod_emu.parts)
            from . import parts as pyparts

            board, pin = py_out[name]
            world = next((q for q, t in types.items() if t == "world"), None)
            if world is None:
                raise ScenarioError(f"{w}: it needs a world part (the arena it senses)")
            d.parts.append({"name": name, "type": "python", "listen": [],
                            "model": pyparts.make(typ, name, dict(prm, board=board, pin=pin, world=world,
                                                                  seed=part_seed(scn.seed, name)))})
    d.nets = kernel_nets
    d.vcd = {sig: kport(tap, None) for sig, tap in rf.vcd.items()}
    d.events = [(0.0, "wifi_up", networked)] if networked else []
    up_uart = next((p["name"] for p in rf.parts if p["type"] == "uart" and p["params"]["direction"] == "up"), None)
    for t, ev in scn.events:
        link = EVENTS[ev][0]
        if link == "wifi" and networked:
            d.events.append((float(t), ev, networked))
        elif link == "uart_up":
            if up_uart is None:
                raise ScenarioError(f"scenario {scn.name!r}: event {ev!r}: the robot ({here}) has no uart part "
                                    "with direction = \"up\"")
            d.events.append((float(t), ev, up_uart))
    return d
