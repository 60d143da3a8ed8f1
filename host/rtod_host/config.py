"""Host configuration: built-in defaults < TOML file < command-line flags.

The keys, their meaning and defaults are documented in default_host.toml
(shipped next to this file; it holds exactly the built-in defaults).
Unknown keys and bad values raise ConfigError with a message naming the key.
"""
from __future__ import annotations

import ipaddress
import math
import socket
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

DEFAULT_TOML = Path(__file__).with_name("default_host.toml")
BACKEND_MODES = ("fixed", "float64")


# length of the link key (the bridge's RTOD_LINK_KEY string, secrets.h.template)
KEY_MIN, KEY_MAX = 16, 64


class ConfigError(ValueError):
    pass


@dataclass(frozen=True)
class HostConfig:
    robot_ip: str = "192.168.4.1"
    robot_port: int = 8888
    accept_any_port: bool = False
    bind_ip: str = "0.0.0.0"
    bind_port: int = 8889
    backend: str = "reference"
    mode: str = "fixed"
    backend_options: dict = field(default_factory=dict)
    network_file: str = ""
    network_overrides: dict = field(default_factory=dict)
    duration_s: float = 0.0
    out_dir: str = ""
    status_every_s: float = 5.0
    spin_us: int = 0
    max_datagrams_per_tick: int = 1000
    key_file: str = ""
    rx_budget_us: int = 300

    @property
    def robot(self) -> tuple[str, int]:
        return (self.robot_ip, self.robot_port)

    @property
    def bind(self) -> tuple[str, int]:
        return (self.bind_ip, self.bind_port)

    def as_toml_dict(self) -> dict:
        return {
            "robot": {"ip": self.robot_ip, "port": self.robot_port, "accept_any_port": self.accept_any_port},
            "bind": {"ip": self.bind_ip, "port": self.bind_port},
            "backend": {"name": self.backend, "mode": self.mode, "options": dict(self.backend_options)},
            "network": {"file": self.network_file, "overrides": dict(self.network_overrides)},
            "run": {"duration_s": self.duration_s, "out_dir": self.out_dir, "status_every_s": self.status_every_s,
                    "spin_us": self.spin_us, "max_datagrams_per_tick": self.max_datagrams_per_tick},
            "link": {"key_file": self.key_file, "rx_budget_us": self.rx_budget_us},
        }

    def link_key(self) -> bytes | None:
        """The datagram key from key_file (its text, without surrounding
        whitespace), or None when no key file is set. ConfigError when the
        file cannot be read or the key is not 16..64 bytes."""
        if not self.key_file:
            return None
        try:
            key = Path(self.key_file).read_bytes().strip()
        except OSError as e:
            raise ConfigError(f"link.key_file: cannot read {self.key_file}: {e.strerror or e}") from None
        if not KEY_MIN <= len(key) <= KEY_MAX:
            raise ConfigError(f"link.key_file: {self.key_file} holds a key of {len(key)} bytes; expected "
                              f"{KEY_MIN}..{KEY_MAX} (the bridge's RTOD_LINK_KEY string)")
        return key


# (section, key) -> (HostConfig field, checker)
def _str(v, where):
    if not isinstance(v, str):
        raise ConfigError(f"{where}: expected a string, got {v!r}")
    return v


def _bool(v, where):
    if not isinstance(v, bool):
        raise ConfigError(f"{where}: expected true or false, got {v!r}")
    return v


def _port(allow_zero):
    def check(v, where):
        if isinstance(v, bool) or not isinstance(v, int) or not (0 if allow_zero else 1) <= v <= 65535:
            lo = 0 if allow_zero else 1
            raise ConfigError(f"{where}: expected a UDP port {lo}..65535, got {v!r}")
        return v
    return check


def _ip(v, where):
    v = _str(v, where).strip()
    try:
        return str(ipaddress.IPv4Address(v))
    except ValueError:
        pass
    try:
        return socket.gethostbyname(v)
    except (OSError, UnicodeError):
        raise ConfigError(f"{where}: {v!r} is not an IPv4 address or a known host name") from None


def _nonneg_float(v, where):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
        raise ConfigError(f"{where}: expected a number >= 0, got {v!r}")
    return float(v)


MAX_DURATION_S = 366 * 86400.0   # a year of real time: anything longer is a typo (1e308 overflowed the runner)


def _duration(v, where):
    v = _nonneg_float(v, where)
    if v > MAX_DURATION_S:
        raise ConfigError(f"{where}: expected at most {MAX_DURATION_S:g} s (0: until Ctrl-C), got {v!r}")
    return v


def _nonneg_int(v, where):
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ConfigError(f"{where}: expected an integer >= 0, got {v!r}")
    return v


def _pos_int(v, where):
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ConfigError(f"{where}: expected an integer >= 1, got {v!r}")
    return v


def _mode(v, where):
    v = _str(v, where)
    if v not in BACKEND_MODES:
        raise ConfigError(f"{where}: expected one of {', '.join(BACKEND_MODES)}, got {v!r}")
    return v


def _backend_name(v, where):
    v = _str(v, where).strip()
    if not v:
        raise ConfigError(f"{where}: must not be empty")
    return v


def _table(v, where):
    if not isinstance(v, dict):
        raise ConfigError(f"{where}: expected a table, got {v!r}")
    return dict(v)


SCHEMA: dict[str, dict[str, tuple[str, Any]]] = {
    "robot": {"ip": ("robot_ip", _ip), "port": ("robot_port", _port(False)),
              "accept_any_port": ("accept_any_port", _bool)},
    "bind": {"ip": ("bind_ip", _ip), "port": ("bind_port", _port(True))},
    "backend": {"name": ("backend", _backend_name), "mode": ("mode", _mode), "options": ("backend_options", _table)},
    "network": {"file": ("network_file", _str), "overrides": ("network_overrides", _table)},
    "run": {"duration_s": ("duration_s", _duration), "out_dir": ("out_dir", _str),
            "status_every_s": ("status_every_s", _nonneg_float), "spin_us": ("spin_us", _nonneg_int),
            "max_datagrams_per_tick": ("max_datagrams_per_tick", _pos_int)},
    "link": {"key_file": ("key_file", _str), "rx_budget_us": ("rx_budget_us", _pos_int)},
}


def from_dict(data: dict, base: HostConfig | None = None, source: str = "config") -> HostConfig:
    cfg = base or HostConfig()
    changes: dict[str, Any] = {}
    for section, body in data.items():
        if section not in SCHEMA:
            raise ConfigError(f"{source}: unknown section [{section}] (known: {', '.join(SCHEMA)})")
        if not isinstance(body, dict):
            raise ConfigError(f"{source}: [{section}] must be a table")
        for key, value in body.items():
            if key not in SCHEMA[section]:
                raise ConfigError(f"{source}: unknown key {section}.{key} (known in [{section}]: "
                                  f"{', '.join(SCHEMA[section])})")
            fname, check = SCHEMA[section][key]
            changes[fname] = check(value, f"{source}: {section}.{key}")
    return replace(cfg, **changes)


def load_file(path: str | Path, base: HostConfig | None = None) -> HostConfig:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ConfigError(f"cannot read config file {p}: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{p}: not a text (UTF-8) TOML file: {e}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: not valid TOML: {e}") from None
    cfg = from_dict(data, base, source=str(p))
    if cfg.network_file and not Path(cfg.network_file).is_absolute():
        # a relative network file is relative to the config file that names it
        if "network" in data and "file" in data["network"]:
            cfg = replace(cfg, network_file=str((p.parent / cfg.network_file)))
    if cfg.key_file and not Path(cfg.key_file).is_absolute() and "key_file" in data.get("link", {}):
        cfg = replace(cfg, key_file=str(p.parent / cfg.key_file))   # relative to the config file too
    return cfg


def parse_addr(text: str, what: str, allow_zero_port: bool = False) -> tuple[str, int]:
    """'IP:PORT' (or 'HOST:PORT') -> (ip, port)."""
    if not isinstance(text, str) or ":" not in text:
        raise ConfigError(f"{what}: expected IP:PORT, got {text!r}")
    host, _, port = text.rpartition(":")
    try:
        p = int(port)
    except ValueError:
        raise ConfigError(f"{what}: bad port in {text!r}") from None
    return _ip(host, what), _port(allow_zero_port)(p, what)


def apply_overrides(cfg: HostConfig, *, robot: str | None = None, bind: str | None = None,
                    backend: str | None = None, mode: str | None = None, network: str | None = None,
                    duration_s: float | None = None, out_dir: str | None = None,
                    status_every_s: float | None = None, accept_any_port: bool | None = None,
                    key_file: str | None = None) -> HostConfig:
    ch: dict[str, Any] = {}
    if robot is not None:
        ch["robot_ip"], ch["robot_port"] = parse_addr(robot, "--robot")
    if bind is not None:
        ch["bind_ip"], ch["bind_port"] = parse_addr(bind, "--bind", allow_zero_port=True)
    if backend is not None:
        ch["backend"] = _backend_name(backend, "--backend")
    if mode is not None:
        ch["mode"] = _mode(mode, "--mode")
    if network is not None:
        ch["network_file"] = _str(network, "--network")
    if duration_s is not None:
        ch["duration_s"] = _duration(duration_s, "--duration")
    if out_dir is not None:
        ch["out_dir"] = _str(out_dir, "--out")
    if status_every_s is not None:
        ch["status_every_s"] = _nonneg_float(status_every_s, "--status-every")
    if accept_any_port is not None:
        ch["accept_any_port"] = bool(accept_any_port)
    if key_file is not None:
        ch["key_file"] = _str(key_file, "--key-file")
    return replace(cfg, **ch)


def load(path: str | Path | None = None, **overrides) -> HostConfig:
    """Defaults, then the TOML file (if any), then the overrides."""
    cfg = HostConfig()
    if path:
        cfg = load_file(path, cfg)
    return apply_overrides(cfg, **overrides)
