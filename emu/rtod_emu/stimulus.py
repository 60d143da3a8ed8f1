"""Inputs for `rtod sketch run`: what the world does to the board, and when.

A stimulus is a small TOML file (``--stimulus FILE``) and/or command-line
options, all with times in seconds of virtual time::

    [[pin]]                  # a level from `at` on (drive_pin)
    pin = 2
    at = 1.0
    level = 0

    [[pulse]]                # `level` for `width_us`, `count` times every `every` s
    pin = 7
    at = 0.5
    width_us = 580
    level = 1                # default 1
    every = 0.1              # default: once
    count = 10               # default 1 (with every: until the run ends when 0)

    [[analog]]               # analogRead() gives `value` from `at` on
    pin = 14                 # A0 = 14 on the ROMEO
    at = 0.0
    value = 512

    [[serial]]               # bytes on a UART from `at` (or once the sketch began it: at = "begin")
    at = 1.0
    text = "H"               # or: bytes = [0x48, 0x0a]
    port = 0

    [wifi]                   # HUZZAH32: the access point's link
    link = "up"              # at power-on: "up" or "down" (default: the rig's, up)
    [[wifi.event]]
    at = 2.0
    link = "down"

    [[i2c]]                  # an I2C peer: a register map (reads auto-increment)
    address = 0x68
    registers = [0x12, 0x34]        # from register 0
    [i2c.at]                        # or / and: register -> bytes
    0x3B = [0x01, 0x02]

Options (repeatable): ``--pin PIN=LEVEL@T``, ``--pulse PIN@T:WIDTH_US``,
``--analog PIN=VALUE[@T]``, ``--serial-at T:TEXT``, ``--wifi up|down``,
``--i2c FILE.toml`` (a file with ``[[i2c]]`` tables). Bad input is a
StimulusError with one line saying what is wrong.
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["Stimulus", "StimulusError", "load", "from_options", "merge"]

S = 1_000_000_000


class StimulusError(ValueError):
    """A stimulus that cannot be applied (the message says which entry)."""


@dataclass
class Stimulus:
    edges: list[tuple[int, int, int]] = field(default_factory=list)        # (t_ns, pin, level)
    analog: list[tuple[int, int, int]] = field(default_factory=list)       # (t_ns, pin, value)
    serial: list[tuple[int | None, int, bytes]] = field(default_factory=list)   # (t_ns or None = at begin, port, data)
    wifi_start: bool | None = None
    wifi: list[tuple[int, bool]] = field(default_factory=list)             # (t_ns, up)
    i2c: list[tuple[int, bytes]] = field(default_factory=list)             # (address, register map)

    def instants(self) -> list[int]:
        """The instants the run loop must stop at to apply something."""
        return sorted({t for t, _, _ in self.analog} | {t for t, _, _ in self.serial if t is not None}
                      | {t for t, _ in self.wifi})

    def is_empty(self) -> bool:
        return not (self.edges or self.analog or self.serial or self.wifi or self.i2c or self.wifi_start is not None)


def _t(v: Any, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0:
        raise StimulusError(f"{what}: `at` must be a time in seconds >= 0, not {v!r}")
    return int(round(v * S))


def _int(d: dict, key: str, what: str, lo: int, hi: int, default: int | None = None) -> int:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise StimulusError(f"{what}: `{key}` must be an integer {lo}..{hi}, not {v!r}")
    return v


def _bytes(v: Any, what: str) -> bytes:
    if isinstance(v, str):
        return v.encode()
    if isinstance(v, list) and all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= 255 for x in v):
        return bytes(v)
    raise StimulusError(f"{what}: bytes are a string or a list of 0..255, not {v!r}")


def _i2c(entries: Any, where: str) -> list[tuple[int, bytes]]:
    if not isinstance(entries, list):
        raise StimulusError(f"{where}: [[i2c]] must be tables")
    out = []
    for i, e in enumerate(entries):
        what = f"{where}: i2c[{i}]"
        if not isinstance(e, dict):
            raise StimulusError(f"{what}: must be a table")
        addr = _int(e, "address", what, 0x08, 0x77)
        regs = bytearray(_bytes(e.get("registers", []), what))
        for k, v in (e.get("at") or {}).items():
            try:
                reg = int(k, 0)
            except ValueError:
                raise StimulusError(f"{what}: register {k!r} is not a number") from None
            if not 0 <= reg <= 255:
                raise StimulusError(f"{what}: register {k!r} is not 0..255")
            data = _bytes(v, f"{what} register {k}")
            if len(regs) < reg + len(data):
                regs.extend(b"\0" * (reg + len(data) - len(regs)))
            regs[reg:reg + len(data)] = data
        out.append((addr, bytes(regs)))
    return out


def parse(doc: dict, where: str, seconds: float | None = None) -> Stimulus:
    st = Stimulus()
    known = {"pin", "pulse", "analog", "serial", "wifi", "i2c"}
    extra = set(doc) - known
    if extra:
        raise StimulusError(f"{where}: unknown section(s) {', '.join(sorted(extra))} (one of {', '.join(sorted(known))})")
    for i, e in enumerate(doc.get("pin", [])):
        what = f"{where}: pin[{i}]"
        st.edges.append((_t(e.get("at", 0), what), _int(e, "pin", what, 0, 39), _int(e, "level", what, 0, 1)))
    for i, e in enumerate(doc.get("pulse", [])):
        what = f"{where}: pulse[{i}]"
        pin, t0 = _int(e, "pin", what, 0, 39), _t(e.get("at", 0), what)
        level = _int(e, "level", what, 0, 1, 1)
        width = e.get("width_us")
        if isinstance(width, bool) or not isinstance(width, (int, float)) or width <= 0:
            raise StimulusError(f"{what}: `width_us` must be > 0")
        every = e.get("every")
        count = _int(e, "count", what, 0, 10_000_000, 1 if every is None else 0)
        if every is not None:
            period = _t(every, what)
            if period <= width * 1000:
                raise StimulusError(f"{what}: `every` must be longer than the pulse")
            if count == 0:
                if seconds is None:
                    raise StimulusError(f"{what}: `count` = 0 (until the end) needs the run's length")
                count = max(0, int((seconds * S - t0) // period) + 1)
        else:
            period = 0
        for k in range(count):
            t = t0 + k * period
            st.edges += [(t, pin, level), (t + int(round(width * 1000)), pin, 1 - level)]
    for i, e in enumerate(doc.get("analog", [])):
        what = f"{where}: analog[{i}]"
        st.analog.append((_t(e.get("at", 0), what), _int(e, "pin", what, 0, 39), _int(e, "value", what, 0, 4095)))
    for i, e in enumerate(doc.get("serial", [])):
        what = f"{where}: serial[{i}]"
        at = e.get("at", "begin")
        t = None if at == "begin" else _t(at, what)
        data = _bytes(e["text"] if "text" in e else e.get("bytes", []), what)
        st.serial.append((t, _int(e, "port", what, 0, 2, 0), data))
    w = doc.get("wifi")
    if w is not None:
        if not isinstance(w, dict):
            raise StimulusError(f"{where}: [wifi] must be a table")
        if "link" in w:
            st.wifi_start = _link(w["link"], f"{where}: wifi")
        for i, e in enumerate(w.get("event", [])):
            what = f"{where}: wifi.event[{i}]"
            st.wifi.append((_t(e.get("at", 0), what), _link(e.get("link"), what)))
    st.i2c += _i2c(doc.get("i2c", []), where)
    return st


def _link(v: Any, what: str) -> bool:
    if v not in ("up", "down"):
        raise StimulusError(f"{what}: `link` is \"up\" or \"down\", not {v!r}")
    return v == "up"


def _toml(path: str | Path) -> dict:
    p = Path(path)
    try:
        return tomllib.loads(p.read_text())
    except OSError as e:
        raise StimulusError(f"{path}: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise StimulusError(f"{path}: not TOML: {e}") from None


def load(path: str | Path, seconds: float | None = None) -> Stimulus:
    return parse(_toml(path), str(path), seconds)


def merge(*parts: Stimulus) -> Stimulus:
    out = Stimulus()
    for p in parts:
        out.edges += p.edges
        out.analog += p.analog
        out.serial += p.serial
        out.wifi += p.wifi
        out.i2c += p.i2c
        if p.wifi_start is not None:
            out.wifi_start = p.wifi_start
    return out


_PIN = re.compile(r"^(\d+)=([01])@([0-9.]+)$")
_PULSE = re.compile(r"^(\d+)@([0-9.]+):([0-9.]+)$")
_ANALOG = re.compile(r"^(\d+)=(\d+)(?:@([0-9.]+))?$")
_SERIAL = re.compile(r"^([0-9.]+|begin):(.*)$", re.S)


def _unescape(text: str) -> bytes:
    return text.replace("\\n", "\n").replace("\\r", "\r").replace("\\t", "\t").encode()


def from_options(pins=(), pulses=(), analogs=(), serials=(), wifi: str | None = None, i2c_files=(),
                 seconds: float | None = None) -> Stimulus:
    doc: dict[str, Any] = {"pin": [], "pulse": [], "analog": [], "serial": []}
    for s in pins:
        m = _PIN.match(s)
        if not m:
            raise StimulusError(f"--pin {s!r}: expected PIN=LEVEL@SECONDS, e.g. 2=0@1.5")
        doc["pin"].append({"pin": int(m[1]), "level": int(m[2]), "at": float(m[3])})
    for s in pulses:
        m = _PULSE.match(s)
        if not m:
            raise StimulusError(f"--pulse {s!r}: expected PIN@SECONDS:WIDTH_US, e.g. 7@0.5:580")
        doc["pulse"].append({"pin": int(m[1]), "at": float(m[2]), "width_us": float(m[3])})
    for s in analogs:
        m = _ANALOG.match(s)
        if not m:
            raise StimulusError(f"--analog {s!r}: expected PIN=VALUE[@SECONDS], e.g. 14=512@1")
        doc["analog"].append({"pin": int(m[1]), "value": int(m[2]), "at": float(m[3] or 0)})
    for s in serials:
        m = _SERIAL.match(s)
        if not m:
            raise StimulusError(f"--serial-at {s!r}: expected SECONDS:TEXT, e.g. 1.5:H")
        doc["serial"].append({"at": m[1] if m[1] == "begin" else float(m[1]), "bytes": list(_unescape(m[2]))})
    if wifi is not None:
        doc["wifi"] = {"link": wifi}
    st = parse(doc, "options", seconds)
    for f in i2c_files:
        d = _toml(f)
        st.i2c += _i2c(d.get("i2c", []), str(f))
    return st


class Applier:
    """Applies a stimulus to a board as its run advances (sketch.run_sketch)."""

    def __init__(self, board, st: Stimulus, huzzah32: bool):
        self.b, self.st = board, st
        for addr, regs in st.i2c:
            if huzzah32:
                raise StimulusError("an I2C peer needs the ROMEO (the HUZZAH32 has no Wire model)")
            board.i2c_attach(addr, regs)
        if st.wifi_start is not None:
            if not huzzah32:
                raise StimulusError("--wifi / [wifi] need the HUZZAH32")
            board.wifi_set_link(st.wifi_start)
        if st.wifi and not huzzah32:
            raise StimulusError("wifi events need the HUZZAH32")
        for t, pin, level in sorted(st.edges):
            board.drive_pin(pin, t, level)
        self.pending = sorted([(t, 0, (pin, v)) for t, pin, v in st.analog]
                              + [(t, 1, (port, data)) for t, port, data in st.serial if t is not None]
                              + [(t, 2, (up,)) for t, up in st.wifi], key=lambda x: (x[0], x[1]))
        self.at_begin = [(port, data) for t, port, data in st.serial if t is None]
        for t, kind, args in list(self.pending):   # analog values at 0 apply before power-on
            if t == 0 and kind == 0:
                board.drive_analog(*args)
                self.pending.remove((t, kind, args))

    def next_stop(self, limit: int) -> int:
        return min([limit] + [t for t, _, _ in self.pending[:1]])

    def _uart(self, port: int, data: bytes) -> bool:
        baud = self.b.uart_baud(port)
        if not baud:
            return False
        byte_ns = (10 * S + baud // 2) // baud
        self.b.uart_inject_bytes(port, self.b.now_ns + byte_ns, data, byte_ns)
        return True

    def apply_due(self) -> None:
        now = self.b.now_ns
        while self.pending and self.pending[0][0] <= now:
            t, kind, args = self.pending.pop(0)
            if kind == 0:
                self.b.drive_analog(*args)
            elif kind == 1:
                if not self._uart(*args):   # the port is not begun yet: the bytes wait for it
                    self.at_begin.append(args)
            else:
                self.b.wifi_set_link(args[0])
        if self.at_begin:
            self.at_begin = [a for a in self.at_begin if not self._uart(*a)]
