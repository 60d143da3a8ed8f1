"""Scenarios are data: a TOML file (or the same dict built in Python).

A scenario says what the world looks like (an arena of boxes or a synthetic
distance profile), where the robot starts, which firmware image runs, the
link and sensor fault settings, how the host is configured, how long to run
and the seed. `emu/rtod_emu/scenarios/*.toml` ship the four published
experiments (system.md E1-E4); see README "How to add a scenario".
"""
from __future__ import annotations

import copy
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .images import ROMEO_CORES

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
ROBOTS_DIR = Path(__file__).resolve().parent / "robots"   # the shipped robot files (robot_file.py)

FIRMWARE_IMAGES = ("romeo_ble", "romeo_ble_test", "romeo_multi")
SYNTH_MODES = {"sensor": 0, "fixed": 1, "triangle": 2, "ramp": 3}


class ScenarioError(ValueError):
    pass


# Scripted link faults (events = [[t_s, name], ...]): the name -> (link, up).
# wifi: the HUZZAH32's radio (both directions); uplink / downlink: one
# direction of the UDP link only (robot -> host / host -> robot, in the
# lockstep network); uart_up: the Romeo -> HUZZAH32 wire.
EVENTS = {"wifi_down": ("wifi", False), "wifi_up": ("wifi", True),
          "uplink_down": ("uplink", False), "uplink_up": ("uplink", True),
          "downlink_down": ("downlink", False), "downlink_up": ("downlink", True),
          "uart_cut": ("uart_up", False), "uart_restore": ("uart_up", True)}


# Every key a scenario may hold, with its default. Nested tables are dicts.
# Upper bounds of values that would otherwise blow up time or memory (rig
# choices, far above any experiment: a week of virtual time, 1024 rays per
# ping, the default being 7). An absurd latency needs none: the run still
# ends at its duration (test_kernel_robot).
MAX_DURATION_S = 7 * 86400.0
MAX_RAYS = 1024
# Physical bounds (issue 22: absurd values are clear errors, not a model
# working on 1e300 m): a robot and its world within 1 km, wheels at most
# 10 m/s, a robot's own dimensions between 1 cm and 10 m, delays within a
# minute, seeds that fit the rig's 64-bit generators.
MAX_POS_M = 1000.0
MAX_SPEED_MPS = 10.0
MIN_SIZE_M, MAX_SIZE_M = 0.01, 10.0
MAX_DELAY_MS = 60_000.0
MAX_SEED = 2 ** 63 - 1

DEFAULTS: dict[str, Any] = {
    "name": "unnamed",
    "description": "",
    "duration_s": 10.0,
    "seed": 1,
    "firmware": "romeo_ble",
    # where the Romeo's firmware runs: the rig's native core, or its AVR ELF on simavr (rtod_emu.simavr)
    "romeo_core": "native",
    "robot": {"x": 0.0, "y": 0.0, "heading_deg": 0.0,
              "wheel_base_m": 0.15, "max_wheel_speed_mps": 0.15, "radius_m": 0.09,
              "sensor_offset_m": 0.10,
              # the robot file (rtod_emu/robots/NAME.toml, or a path): boards, parts, nets (robot_file.py)
              "model": "romeo_huzzah32"},
    # world: either an arena (boxes) or a synthetic distance profile
    "arena": {"walled": None, "boxes": []},
    "sensor": {"source": "arena",          # arena | profile | none
               "profile": [],               # [[t_s, cm or "none"], ...] steps
               "temperature_c": 20.0, "noise_std_us": 0.0, "echo_delay_us": 460.0,
               "cone_half_deg": 15.0, "rays": 7, "max_incidence_deg": 60.0,
               "max_range_m": 4.0,
               # per-HC-SR04 overrides by part name: [sensor.parts.NAME] (docs/emulator.md, Parts and nets)
               "parts": {}},
    # test-build synthetic ToF (the original bench method), sent by the host at start
    "synth": {"mode": "sensor", "a": 0, "b": 0, "step": 0, "at_s": 0.0},
    "telemetry": 0,
    "links": {
        "udp": {"latency_ms": 3.0, "jitter_ms": 1.0, "loss": 0.0, "duplicate": 0.0,
                "reorder": 0.0, "corrupt": 0.0,
                # one direction's loss instead of `loss` (absent: `loss`): robot -> host, host -> robot
                "up_loss": None, "down_loss": None,
                # realistic WiFi (models/wifi.py, docs/emulator-models.md 3a), all off by default:
                # heavy-tailed extra delay, Gilbert-Elliott bursts, scheduled stalls, replayed delays
                "tail": "none", "tail_ms": 0.0, "tail_shape": 1.0, "tail_prob": 1.0, "tail_max_ms": 1000.0,
                "burst_good_ms": 0.0, "burst_bad_ms": 0.0, "burst_loss": 1.0,
                "stalls": [], "stall_mode": "hold", "delay_csv": ""},
        "uart": {"drop": 0.0, "flip": 0.0},
        "spike_line": {"min_pulse_ns": 125},
    },
    "host": {"backend": "reference", "mode": "fixed", "network": None, "params": {}},
    # authenticated datagrams: the bridge image built with the rig's test key
    # (huzzah32_auth) and the host given the same key (docs/protocol.md)
    "link": {"authenticated": False},
    # optional script of injected events: [[t_s, EVENT], ...], EVENT one of EVENTS
    "events": [],
    # skip idle loop() passes and idle quanta (exact; false: step and run everything)
    "fast_forward": True,
}


def _merge(base: dict, over: dict, path: str = "") -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        where = f"{path}{k}"
        if k not in base:
            raise ScenarioError(f"unknown scenario key {where!r} (known here: {', '.join(sorted(base))})")
        if isinstance(base[k], dict) and k not in ("params", "parts"):
            if not isinstance(v, dict):
                raise ScenarioError(f"scenario key {where!r} must be a table")
            out[k] = _merge(base[k], v, where + ".")
        else:
            out[k] = copy.deepcopy(v)
    return out


@dataclass
class Scenario:
    data: dict = field(default_factory=lambda: copy.deepcopy(DEFAULTS))
    source: str = "<dict>"

    # ---- construction
    @classmethod
    def from_dict(cls, d: dict, source: str = "<dict>") -> "Scenario":
        s = cls(_merge(DEFAULTS, d), source)
        s.validate()
        return s

    @classmethod
    def load(cls, name_or_path: str | Path) -> "Scenario":
        """A path to a TOML file (or a JSON one written by `save`), or the
        name of a shipped scenario (e4_arena)."""
        p = Path(name_or_path)
        if not p.suffix and not p.exists():
            p = SCENARIO_DIR / f"{name_or_path}.toml"
        if not p.is_file():
            raise ScenarioError(f"scenario {name_or_path!r} not found; shipped: {', '.join(shipped())}")
        try:
            text = p.read_text(encoding="utf-8")
            d = json.loads(text) if p.suffix.lower() == ".json" else tomllib.loads(text)
        except (tomllib.TOMLDecodeError, UnicodeDecodeError, json.JSONDecodeError) as e:
            kind = "JSON" if p.suffix.lower() == ".json" else "TOML"
            raise ScenarioError(f"{p}: not a valid {kind} file: {e}") from None
        except OSError as e:
            raise ScenarioError(f"{p}: {e.strerror or e}") from None
        return cls.from_dict(d, str(p))

    def with_overrides(self, **over) -> "Scenario":
        return Scenario.from_dict(_merge(self.data, over), self.source)

    # ---- access
    def __getattr__(self, k):
        try:
            return self.__dict__["data"][k]
        except KeyError:
            raise AttributeError(k) from None

    def validate(self) -> None:
        """Types first (from DEFAULTS), then ranges and cross-checks; every
        problem is a ScenarioError naming the key."""
        d = self.data
        _check_types(DEFAULTS, d, "")
        num = _num
        num("duration_s", d["duration_s"], lo=0.0, lo_open=True, hi=MAX_DURATION_S)
        if d["firmware"] not in FIRMWARE_IMAGES:
            # a sketch folder: a user's variant of the Romeo sketch (rtod_emu.sketch)
            from .sketch import SketchError, sketch_folder

            p = Path(d["firmware"]).expanduser()
            if not p.is_absolute() and self.source != "<dict>":
                p = Path(self.source).parent / p
            try:
                d["firmware"] = str(sketch_folder(p))
            except SketchError as e:
                raise ScenarioError(f"firmware must be one of {FIRMWARE_IMAGES} or a sketch folder, "
                                    f"got {d['firmware']!r}: {e}") from None
            if d["romeo_core"] == "simavr":
                raise ScenarioError("romeo_core = \"simavr\" runs a shipped image's AVR ELF: firmware must be one "
                                    f"of {FIRMWARE_IMAGES}, not a sketch folder")
        if d["romeo_core"] not in ROMEO_CORES:
            raise ScenarioError(f"romeo_core must be one of {ROMEO_CORES}, got {d['romeo_core']!r}")
        sy = d["synth"]
        if sy["mode"] not in SYNTH_MODES:
            raise ScenarioError(f"synth.mode must be one of {sorted(SYNTH_MODES)}, got {sy['mode']!r}")
        if sy["mode"] != "sensor" and d["firmware"] != "romeo_ble_test":
            raise ScenarioError("synthetic ToF needs the test build: set firmware = \"romeo_ble_test\"")
        for k in ("a", "b", "step"):
            if not (isinstance(sy[k], int) and not isinstance(sy[k], bool) and 0 <= sy[k] <= 0xFFFF):
                raise ScenarioError(f"synth.{k} must be an integer ToF in us, 0..65535, got {sy[k]!r}")
        num("synth.at_s", sy["at_s"], lo=0.0, hi=MAX_DURATION_S)
        if not (isinstance(d["telemetry"], int) and 0 <= d["telemetry"] <= 0xFF):
            raise ScenarioError(f"telemetry must be a mask 0..255 (0x01 spikes, 0x02 motor, 0x04 sent, "
                                f"0x08 raw echoes), "
                                f"got {d['telemetry']!r}")
        r = d["robot"]
        for k in ("x", "y"):
            num(f"robot.{k}", r[k], lo=-MAX_POS_M, hi=MAX_POS_M)
        num("robot.heading_deg", r["heading_deg"], lo=-36000.0, hi=36000.0)
        num("robot.sensor_offset_m", r["sensor_offset_m"], lo=-MAX_SIZE_M, hi=MAX_SIZE_M)
        for k in ("wheel_base_m", "radius_m"):
            num(f"robot.{k}", r[k], lo=MIN_SIZE_M, hi=MAX_SIZE_M)
        num("robot.max_wheel_speed_mps", r["max_wheel_speed_mps"], lo=0.0, hi=MAX_SPEED_MPS)
        self._check_robot_model()
        a = d["arena"]
        if a["walled"] is not None:
            if not isinstance(a["walled"], dict):
                raise ScenarioError("arena.walled must be a table with width, height (and thickness)")
            _keys("arena.walled", a["walled"], required=("width", "height"), optional=("thickness",))
            for k, v in a["walled"].items():
                num(f"arena.walled.{k}", v, lo=0.0, lo_open=True, hi=MAX_POS_M)
            w = a["walled"]
            if not (0.0 < r["x"] < w["width"] and 0.0 < r["y"] < w["height"]):
                raise ScenarioError(f"robot start ({r['x']}, {r['y']}) is outside the walled arena "
                                    f"0..{w['width']} x 0..{w['height']} m")
        if not isinstance(a["boxes"], list):
            raise ScenarioError("arena.boxes must be a list of [[arena.boxes]] tables")
        for i, b in enumerate(a["boxes"]):
            where = f"arena.boxes[{i}]"
            if not isinstance(b, dict):
                raise ScenarioError(f"{where} must be a table (cx, cy, w, h, angle_deg, name)")
            _keys(where, b, required=("cx", "cy", "w", "h"), optional=("angle_deg", "name"))
            for k in ("cx", "cy"):
                num(f"{where}.{k}", b[k], lo=-MAX_POS_M, hi=MAX_POS_M)
            if "angle_deg" in b:
                num(f"{where}.angle_deg", b["angle_deg"], lo=-36000.0, hi=36000.0)
            for k in ("w", "h"):
                num(f"{where}.{k}", b[k], lo=0.0, lo_open=True, hi=MAX_POS_M)
            if "name" in b and not isinstance(b["name"], str):
                raise ScenarioError(f"{where}.name must be a string")
        sn = d["sensor"]
        if sn["source"] not in ("arena", "profile", "none"):
            raise ScenarioError(f"sensor.source must be arena, profile or none, got {sn['source']!r}")
        for k, hi in (("noise_std_us", 1e6), ("echo_delay_us", 1e6), ("cone_half_deg", 90.0),
                      ("max_incidence_deg", 90.0)):
            num(f"sensor.{k}", sn[k], lo=0.0, hi=hi)
        num("sensor.temperature_c", sn["temperature_c"], lo=-60.0, hi=80.0)
        num("sensor.max_range_m", sn["max_range_m"], lo=0.02, lo_open=True, hi=MAX_POS_M)
        if not (isinstance(sn["rays"], int) and not isinstance(sn["rays"], bool) and 1 <= sn["rays"] <= MAX_RAYS):
            raise ScenarioError(f"sensor.rays must be an integer 1..{MAX_RAYS}, got {sn['rays']!r}")
        for i, pt in enumerate(sn["profile"]):
            if not (isinstance(pt, list) and len(pt) == 2):
                raise ScenarioError(f"sensor.profile[{i}] must be [t_s, cm or \"none\"], got {pt!r}")
            num(f"sensor.profile[{i}] time", pt[0], lo=0.0, hi=MAX_DURATION_S)
            if pt[1] not in ("none", None):
                num(f"sensor.profile[{i}] distance (cm)", pt[1], lo=0.0, hi=MAX_POS_M * 100)
        if sn["source"] == "profile" and not sn["profile"]:
            raise ScenarioError("sensor.source = \"profile\" needs a sensor.profile list")
        udp = d["links"]["udp"]
        for k in ("latency_ms", "jitter_ms"):
            num(f"links.udp.{k}", udp[k], lo=0.0, hi=MAX_DELAY_MS)
        if udp["jitter_ms"] > udp["latency_ms"]:
            raise ScenarioError("links.udp needs latency_ms >= jitter_ms (for delays spread wider than "
                                "the latency, add a tail: links.udp.tail = \"lognormal\" or \"pareto\")")
        for k in ("loss", "duplicate", "reorder", "corrupt", "tail_prob", "burst_loss"):
            num(f"links.udp.{k}", udp[k], lo=0.0, hi=1.0)
        for k in ("up_loss", "down_loss"):
            if udp[k] is not None:
                num(f"links.udp.{k}", udp[k], lo=0.0, hi=1.0)
        for k in ("tail_ms", "tail_max_ms"):
            num(f"links.udp.{k}", udp[k], lo=0.0, hi=MAX_DELAY_MS)
        num("links.udp.tail_shape", udp["tail_shape"], lo=0.0, hi=1000.0)
        for k in ("burst_good_ms", "burst_bad_ms"):
            num(f"links.udp.{k}", udp[k], lo=0.0, hi=MAX_DURATION_S * 1000)
        self.wifi_kwargs()          # the WiFi effects' own checks (and the delay CSV is readable)
        for k in ("drop", "flip"):
            num(f"links.uart.{k}", d["links"]["uart"][k], lo=0.0, hi=1.0)
        mp = d["links"]["spike_line"]["min_pulse_ns"]
        if not (isinstance(mp, int) and not isinstance(mp, bool) and mp >= 0):
            raise ScenarioError(f"links.spike_line.min_pulse_ns must be an integer >= 0, got {mp!r}")
        for i, ev in enumerate(d["events"]):
            if not (isinstance(ev, list) and len(ev) == 2 and isinstance(ev[1], str) and ev[1] in EVENTS):
                raise ScenarioError(f"events[{i}] must be [t_s, EVENT] with EVENT one of {', '.join(EVENTS)}, "
                                    f"got {ev!r}")
            num(f"events[{i}] time", ev[0], lo=0.0, hi=MAX_DURATION_S)
        h = d["host"]
        if h["mode"] not in ("fixed", "float64"):
            raise ScenarioError(f"host.mode must be fixed or float64, got {h['mode']!r}")
        if h["network"] is not None and not isinstance(h["network"], str):
            raise ScenarioError("host.network must be the path of a network TOML file or of a PyNN network "
                                "script (.py, with host.backend = \"pynn-rtod\")")
        if not isinstance(h["params"], dict):
            raise ScenarioError("host.params must be a table of IF_curr_exp parameters")
        if not isinstance(d["seed"], int) or isinstance(d["seed"], bool) or not 0 <= d["seed"] <= MAX_SEED:
            raise ScenarioError(f"seed must be an integer 0..2^63-1, got {d['seed']!r}")

    def start_commands(self) -> list[tuple[int, str, tuple]]:
        """What the host sends when the scenario starts, on every target:
        (host tick, RobotLink method, args): the telemetry mask at synth.at_s,
        then the synthetic ToF profile 10 ms later (UDP jitter must not
        reorder them: the bridge drops the older one as stale)."""
        out = []
        sy = self.data["synth"]
        at = int(sy["at_s"] * 1000)
        if self.data["telemetry"]:
            out.append((at, "send_telemetry", (int(self.data["telemetry"]),)))
        if sy["mode"] != "sensor":
            out.append((at + 10, "send_synth", (SYNTH_MODES[sy["mode"]], int(sy["a"]), int(sy["b"]),
                                                int(sy["step"]))))
        return out

    def save(self, path: str | Path) -> Path:
        """The whole scenario (defaults filled in) as a JSON file that
        `Scenario.load` reads back: how a scenario with overrides travels to
        another process (`rtod emu`)."""
        p = Path(path)
        p.write_text(json.dumps(self.data, indent=1) + "\n")
        return p

    def wifi_kwargs(self) -> dict:
        """The keyword-only UdpNetwork arguments for the realistic WiFi
        effects of [links.udp] (empty when none is set); a relative
        delay_csv is relative to the scenario file's folder."""
        from .models.wifi import udp_wifi_kwargs

        base = Path(self.source).parent if self.source != "<dict>" else None
        try:
            return udp_wifi_kwargs(self.data["links"]["udp"], base)
        except ValueError as e:
            raise ScenarioError(f"links.udp.{e}") from None

    def link_windows(self, link: str) -> list[tuple[float, float]]:
        """The [t0, t1) windows (s) in which `link` (EVENTS) is down, from
        the events script; an open one runs to infinity."""
        out, down = [], None
        for t, name in sorted(self.data["events"], key=lambda e: e[0]):
            lk, up = EVENTS[name]
            if lk != link:
                continue
            if not up and down is None:
                down = float(t)
            elif up and down is not None:
                out.append((down, float(t)))
                down = None
        if down is not None:
            out.append((down, math.inf))
        return out

    def _check_robot_model(self) -> None:
        """[robot] model names a shipped robot or a file (made absolute, as
        firmware is); the file itself is read and checked when the robot is
        built (robot_file.build)."""
        r = self.data["robot"]
        base = Path(self.source).parent if self.source != "<dict>" else None
        path = robot_model_file(r["model"], base)
        if path.parent != ROBOTS_DIR:
            r["model"] = str(path)
        self._apply_robot_defaults(path)
        if not isinstance(self.data["sensor"]["parts"], dict):
            raise ScenarioError("sensor.parts must be a table of [sensor.parts.NAME] tables (an HC-SR04 part's "
                                "overrides)")

    def _apply_robot_defaults(self, path: Path) -> None:
        """A robot file's [defaults]: the scenario keys its robot implies
        (the three-sonar robot: firmware = "romeo_multi", its network
        replicated per sensor on backend pynn-rtod), taken where the
        scenario leaves the rig's default (docs/emulator.md, "Parts and
        nets"). Only the table is read here; robot_file checks the rest."""
        try:
            defaults = tomllib.loads(path.read_text(encoding="utf-8")).get("defaults", {})
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            return   # robot_file.load names the problem when the robot is built
        if not isinstance(defaults, dict):
            raise ScenarioError(f"robot file {path}: [defaults] must be a table")
        d = self.data
        for k, v in defaults.items():
            if k == "firmware":
                if not (isinstance(v, str) and v in FIRMWARE_IMAGES):
                    raise ScenarioError(f"robot file {path}: defaults.firmware must be one of {FIRMWARE_IMAGES}")
                if d["firmware"] == DEFAULTS["firmware"]:
                    d["firmware"] = v
                elif d["firmware"] != v:
                    raise ScenarioError(f"robot file {path} runs firmware {v!r}; the scenario sets firmware = "
                                        f"{d['firmware']!r}")
            elif k == "host":
                if not (isinstance(v, dict) and set(v) <= {"backend", "network"}
                        and all(isinstance(x, str) for x in v.values())):
                    raise ScenarioError(f"robot file {path}: defaults.host takes backend and network (strings)")
                if d["host"]["network"] is None and "network" in v:
                    d["host"]["network"] = v["network"]
                    d["host"]["backend"] = v.get("backend", d["host"]["backend"])
            else:
                raise ScenarioError(f"robot file {path}: defaults: unknown key {k!r} (known: firmware, host)")

    def robot_model_path(self) -> Path:
        """The robot file this scenario runs on."""
        return robot_model_file(self.data["robot"]["model"])

    def bridge_image(self) -> str:
        """The HUZZAH32 firmware image of this scenario."""
        return "huzzah32_auth" if self.data["link"]["authenticated"] else "huzzah32"

    def profile_points(self) -> list[tuple[float, float | None]]:
        pts = []
        for t, cm in self.data["sensor"]["profile"]:
            pts.append((float(t), None if cm in ("none", None) else float(cm)))
        return pts


def shipped_robots() -> list[str]:
    return sorted(p.stem for p in ROBOTS_DIR.glob("*.toml"))


def robot_model_file(model, base: Path | None = None) -> Path:
    """The file of `[robot] model`: a shipped robot's name, or a path
    (relative to `base`, the scenario's folder)."""
    if not isinstance(model, str) or not model:
        raise ScenarioError(f"robot.model must be a robot name or the path of a .toml file, got {model!r}")
    if "/" not in model and not model.endswith(".toml"):
        p = ROBOTS_DIR / f"{model}.toml"
        if not p.is_file():
            raise ScenarioError(f"robot.model {model!r}: no such robot; shipped: {', '.join(shipped_robots())} "
                                "(or give the path of a .toml file)")
        return p
    p = Path(model).expanduser()
    if not p.is_absolute() and base is not None:
        p = base / p
    if not p.is_file():
        raise ScenarioError(f"robot.model {model!r}: no such file ({p})")
    return p.resolve()


def _num(name: str, v, lo: float | None = None, hi: float | None = None, lo_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(f"{name} must be a number, got {v!r}")
    if not math.isfinite(v):
        raise ScenarioError(f"{name} must be finite, got {v!r}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ScenarioError(f"{name} must be {'>' if lo_open else '>='} {lo:g}, got {v!r}")
    if hi is not None and v > hi:
        raise ScenarioError(f"{name} must be <= {hi:g}, got {v!r}")
    return float(v)


def _keys(where: str, d: dict, required=(), optional=()) -> None:
    missing = [k for k in required if k not in d]
    if missing:
        raise ScenarioError(f"{where} is missing {', '.join(missing)}")
    unknown = [k for k in d if k not in required and k not in optional]
    if unknown:
        raise ScenarioError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(required + optional)})")


def _check_types(defaults: dict, d: dict, path: str) -> None:
    """Each value must have the type of its default (int where a float is
    expected is fine; bool never counts as a number)."""
    for k, dv in defaults.items():
        v = d[k]
        where = f"{path}{k}"
        if dv is None or k in ("params", "walled", "boxes", "parts"):
            continue            # optional tables / free-form: checked in validate()
        if isinstance(dv, dict):
            if not isinstance(v, dict):
                raise ScenarioError(f"{where} must be a table")
            _check_types(dv, v, where + ".")
        elif isinstance(dv, bool):
            if not isinstance(v, bool):
                raise ScenarioError(f"{where} must be true or false, got {v!r}")
        elif isinstance(dv, (int, float)):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ScenarioError(f"{where} must be a number, got {v!r}")
        elif isinstance(dv, str):
            if not isinstance(v, str):
                raise ScenarioError(f"{where} must be a string, got {v!r}")
        elif isinstance(dv, list):
            if not isinstance(v, list):
                raise ScenarioError(f"{where} must be a list, got {v!r}")


def shipped() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
