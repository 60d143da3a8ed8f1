"""The two-neuron network, described once in PyNN terms.

    injector (live SpikeSourceArray / SpikeInjector)
        --StaticSynapse(weight_nA, delay_ms), excitatory-->
    output (IF_curr_exp with `cell`)

Loaded from TOML (`default_network.toml` beside this file documents every
key), then overridden from a dict (CLI `--param name=value`). Validation
accepts every parameter set PyNN's IF_curr_exp accepts and that fits the
chip's number formats; it rejects unknown keys and impossible values with a
message that names the key.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

DEFAULT_TOML = Path(__file__).with_name("default_network.toml")

# system.md table (not PyNN's defaults: tau_m, tau_refrac and v_thresh differ)
DEFAULT_CELL: dict[str, float] = {
    "cm": 1.0,  # nF
    "tau_m": 100.0,  # ms
    "tau_refrac": 0.0,  # ms
    "tau_syn_E": 5.0,  # ms
    "tau_syn_I": 5.0,  # ms
    "v_rest": -65.0,  # mV
    "v_reset": -65.0,  # mV
    "v_thresh": -59.5,  # mV
    "i_offset": 0.0,  # nA
}
CELL_KEYS = tuple(DEFAULT_CELL)
TOP_KEYS = ("weight_nA", "delay_ms", "dt_ms", "weight_shift")
_S1615_LIMIT = 65536.0  # |value| < 2**16 for s16.15


class NetworkError(ValueError):
    """An invalid network description (unknown key, bad value)."""


@dataclass(frozen=True)
class NetworkSpec:
    cell: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_CELL))
    weight_nA: float = 1.0
    delay_ms: float = 1.0
    dt_ms: float = 1.0
    # ring-buffer left shift sPyNNaker picks for this network (max weight
    # 1.0 nA, one synapse, 30 spikes/s assumed): weights quantise to
    # 2**-(15 - shift) nA. Only the fixed-point model uses it.
    weight_shift: int = 1

    def __post_init__(self) -> None:
        validate(self)

    @property
    def delay_ticks(self) -> int:
        return int(round(self.delay_ms / self.dt_ms))

    def with_overrides(self, overrides: Mapping[str, Any] | None) -> "NetworkSpec":
        if not overrides:
            return self
        cell = dict(self.cell)
        top: dict[str, Any] = {}
        for key, value in overrides.items():
            name = key[5:] if key.startswith("cell.") else key
            if name in CELL_KEYS:
                cell[name] = _number(name, value)
            elif name in TOP_KEYS:
                top[name] = _int(name, value) if name == "weight_shift" else _number(name, value)
            else:
                raise NetworkError(f"unknown network parameter {key!r}; known: {', '.join(CELL_KEYS + TOP_KEYS)}")
        return replace(self, cell=cell, **top)

    def as_dict(self) -> dict[str, Any]:
        return {"cell": dict(self.cell), "weight_nA": self.weight_nA, "delay_ms": self.delay_ms,
                "dt_ms": self.dt_ms, "weight_shift": self.weight_shift}


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise NetworkError(f"{name}: expected a number, got {value!r}")
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise NetworkError(f"{name}: expected a number, got {value!r}") from None
    if not isinstance(value, (int, float)):
        raise NetworkError(f"{name}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise NetworkError(f"{name}: must be finite, got {value!r}")
    return value


def _int(name: str, value: Any) -> int:
    v = _number(name, value)
    if v != int(v):
        raise NetworkError(f"{name}: expected an integer, got {value!r}")
    return int(v)


def validate(spec: NetworkSpec) -> None:
    cell = spec.cell
    unknown = sorted(set(cell) - set(CELL_KEYS))
    if unknown:
        raise NetworkError(f"unknown IF_curr_exp parameter(s) {unknown}; known: {', '.join(CELL_KEYS)}")
    missing = [k for k in CELL_KEYS if k not in cell]
    if missing:
        raise NetworkError(f"missing IF_curr_exp parameter(s) {missing}")
    for k in CELL_KEYS:
        cell[k] = _number(k, cell[k])
    for k in ("cm", "tau_m", "tau_syn_E", "tau_syn_I"):
        if cell[k] <= 0:
            raise NetworkError(f"{k} must be > 0, got {cell[k]}")
    if cell["tau_refrac"] < 0:
        raise NetworkError(f"tau_refrac must be >= 0, got {cell['tau_refrac']}")
    # PyNN IF_curr_exp puts no order on v_rest / v_reset / v_thresh; neither do we.
    for k in CELL_KEYS:
        if abs(cell[k]) >= _S1615_LIMIT:
            raise NetworkError(f"{k} = {cell[k]} does not fit the chip's s16.15 format (|x| < 65536)")
    dt = _number("dt_ms", spec.dt_ms)
    if not dt > 0:
        raise NetworkError(f"dt_ms must be > 0, got {spec.dt_ms}")
    if dt * 32768 != int(dt * 32768):
        raise NetworkError(f"dt_ms = {dt} is not exactly representable in s16.15")
    for k in ("tau_syn_E", "tau_syn_I"):
        # the chip computes decay = expulr(-kdivk(dt, tau)); kdivk = 0 would give
        # e**0 = 2**32, which the u0.32 result cannot hold (the chip gets decay 0)
        if cell[k] >= 32768 * dt:
            raise NetworkError(f"{k} = {cell[k]} ms is too long for dt = {dt} ms on the chip (need < {32768 * dt})")
    delay = _number("delay_ms", spec.delay_ms)
    if delay < dt:
        raise NetworkError(f"delay_ms must be >= dt_ms ({dt}), got {delay}")
    ticks = delay / dt
    if abs(ticks - round(ticks)) > 1e-9:
        raise NetworkError(f"delay_ms = {delay} is not a multiple of dt_ms = {dt}")
    w = _number("weight_nA", spec.weight_nA)
    if w < 0:
        raise NetworkError(f"weight_nA must be >= 0 (excitatory synapse), got {w}")
    if isinstance(spec.weight_shift, bool) or not isinstance(spec.weight_shift, int) or not 0 <= spec.weight_shift <= 15:
        raise NetworkError(f"weight_shift must be an integer 0..15, got {spec.weight_shift!r}")
    if w * (1 << (15 - spec.weight_shift)) > 0xFFFF + 0.5:
        raise NetworkError(
            f"weight_nA = {w} does not fit the 16-bit synaptic weight with weight_shift "
            f"{spec.weight_shift} (max {0xFFFF / (1 << (15 - spec.weight_shift)):.4f} nA)")


def spec_from_mapping(data: Mapping[str, Any], base: NetworkSpec | None = None, source: str = "network") -> NetworkSpec:
    """Build a spec from a TOML-like mapping: top-level keys + a [cell] table."""
    base = base or NetworkSpec()
    overrides: dict[str, Any] = {}
    for key, value in data.items():
        if key == "cell":
            if not isinstance(value, Mapping):
                raise NetworkError(f"{source}: [cell] must be a table")
            for ck, cv in value.items():
                if ck not in CELL_KEYS:
                    raise NetworkError(f"{source}: unknown key cell.{ck}; known: {', '.join(CELL_KEYS)}")
                overrides["cell." + ck] = cv
        elif key in TOP_KEYS:
            overrides[key] = value
        else:
            raise NetworkError(f"{source}: unknown key {key!r}; known: cell, {', '.join(TOP_KEYS)}")
    try:
        return base.with_overrides(overrides)
    except NetworkError as e:
        raise NetworkError(f"{source}: {e}") from None


def load_network_toml(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> NetworkSpec:
    """Default network (default_network.toml), or the TOML file at `path`
    (keys missing there keep their defaults), then `overrides`. A PyNN
    script (`.py`) is rtod_host.snn.registry.load_network's: the spec does
    not import the PyNN runner."""
    p = Path(path) if path is not None else DEFAULT_TOML
    try:
        with open(p, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise NetworkError(f"network file not found: {p}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise NetworkError(f"{p}: not valid TOML: {e}") from None
    except OSError as e:
        raise NetworkError(f"cannot read network file {p}: {e.strerror or e}") from None
    spec = spec_from_mapping(data, source=str(p))
    if overrides:
        spec = spec.with_overrides(overrides)
    return spec


def parse_param(text: str) -> tuple[str, float]:
    """`name=value` (CLI flag) -> (name, float). Unknown names are caught later."""
    if "=" not in text:
        raise NetworkError(f"--param expects name=value, got {text!r}")
    name, value = text.split("=", 1)
    name = name.strip()
    return name, _number(name, value.strip())
