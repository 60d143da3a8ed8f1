"""Scenarios are data: a TOML file (or the same dict built in Python).

A scenario says what the world looks like (an arena of boxes or a synthetic
distance profile), where the robot starts, which firmware image runs, the
link and sensor fault settings, how the host is configured, how long to run
and the seed. `emu/rtod_emu/scenarios/*.toml` ship the four published
experiments (system.md E1-E4); see README "How to add a scenario".
"""
from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

FIRMWARE_IMAGES = ("romeo_ble", "romeo_ble_test")
SYNTH_MODES = {"sensor": 0, "fixed": 1, "triangle": 2, "ramp": 3}


class ScenarioError(ValueError):
    pass


# Every key a scenario may hold, with its default. Nested tables are dicts.
DEFAULTS: dict[str, Any] = {
    "name": "unnamed",
    "description": "",
    "duration_s": 10.0,
    "seed": 1,
    "firmware": "romeo_ble",
    "robot": {"x": 0.0, "y": 0.0, "heading_deg": 0.0,
              "wheel_base_m": 0.15, "max_wheel_speed_mps": 0.15, "radius_m": 0.09,
              "sensor_offset_m": 0.10},
    # world: either an arena (boxes) or a synthetic distance profile
    "arena": {"walled": None, "boxes": []},
    "sensor": {"source": "arena",          # arena | profile | none
               "profile": [],               # [[t_s, cm or "none"], ...] steps
               "temperature_c": 20.0, "noise_std_us": 0.0, "echo_delay_us": 460.0,
               "cone_half_deg": 15.0, "rays": 7, "max_incidence_deg": 60.0,
               "max_range_m": 4.0},
    # test-build synthetic ToF (the original bench method), sent by the host at start
    "synth": {"mode": "sensor", "a": 0, "b": 0, "step": 0, "at_s": 0.0},
    "telemetry": 0,
    "links": {
        "udp": {"latency_ms": 3.0, "jitter_ms": 1.0, "loss": 0.0, "duplicate": 0.0,
                "reorder": 0.0, "corrupt": 0.0},
        "uart": {"drop": 0.0, "flip": 0.0},
        "spike_line": {"min_pulse_ns": 125},
    },
    "host": {"backend": "reference", "mode": "fixed", "network": None, "params": {}},
    # optional script of injected events: [[t_s, "wifi_down"|"wifi_up"], ...]
    "events": [],
}


def _merge(base: dict, over: dict, path: str = "") -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        where = f"{path}{k}"
        if k not in base:
            raise ScenarioError(f"unknown scenario key {where!r} (known here: {', '.join(sorted(base))})")
        if isinstance(base[k], dict) and k not in ("params",):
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
        """A path to a TOML file, or the name of a shipped scenario (e4_arena)."""
        p = Path(name_or_path)
        if not p.suffix and not p.exists():
            p = SCENARIO_DIR / f"{name_or_path}.toml"
        if not p.is_file():
            raise ScenarioError(f"scenario {name_or_path!r} not found; shipped: {', '.join(shipped())}")
        try:
            d = tomllib.loads(p.read_text())
        except tomllib.TOMLDecodeError as e:
            raise ScenarioError(f"{p}: {e}") from None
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
        d = self.data
        if not (isinstance(d["duration_s"], (int, float)) and d["duration_s"] > 0):
            raise ScenarioError(f"duration_s must be > 0, got {d['duration_s']!r}")
        if d["firmware"] not in FIRMWARE_IMAGES:
            raise ScenarioError(f"firmware must be one of {FIRMWARE_IMAGES}, got {d['firmware']!r}")
        if d["synth"]["mode"] not in SYNTH_MODES:
            raise ScenarioError(f"synth.mode must be one of {sorted(SYNTH_MODES)}")
        if d["synth"]["mode"] != "sensor" and d["firmware"] != "romeo_ble_test":
            raise ScenarioError("synthetic ToF needs the test build: set firmware = \"romeo_ble_test\"")
        if d["sensor"]["source"] not in ("arena", "profile", "none"):
            raise ScenarioError("sensor.source must be arena, profile or none")
        if d["sensor"]["source"] == "profile":
            for pt in d["sensor"]["profile"]:
                if not (isinstance(pt, list) and len(pt) == 2 and isinstance(pt[0], (int, float))):
                    raise ScenarioError(f"sensor.profile entries are [t_s, cm or \"none\"], got {pt!r}")
        udp = d["links"]["udp"]
        if udp["latency_ms"] < 0 or udp["jitter_ms"] < 0 or udp["jitter_ms"] > udp["latency_ms"]:
            raise ScenarioError("links.udp needs latency_ms >= jitter_ms >= 0")
        for k in ("loss", "duplicate", "reorder", "corrupt"):
            if not 0.0 <= udp[k] <= 1.0:
                raise ScenarioError(f"links.udp.{k} must be within [0, 1]")
        for k in ("drop", "flip"):
            if not 0.0 <= d["links"]["uart"][k] <= 1.0:
                raise ScenarioError(f"links.uart.{k} must be within [0, 1]")
        for ev in d["events"]:
            if not (isinstance(ev, list) and len(ev) == 2 and ev[1] in ("wifi_down", "wifi_up")):
                raise ScenarioError(f"events entries are [t_s, \"wifi_down\"|\"wifi_up\"], got {ev!r}")
        if d["host"]["mode"] not in ("fixed", "float64"):
            raise ScenarioError("host.mode must be fixed or float64")

    def profile_points(self) -> list[tuple[float, float | None]]:
        pts = []
        for t, cm in self.data["sensor"]["profile"]:
            pts.append((float(t), None if cm in ("none", None) else float(cm)))
        return pts


def shipped() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
