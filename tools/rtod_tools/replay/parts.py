"""The replay sources: Python parts (docs/emulator.md, "Parts and nets") that
drive a board's inputs from a recording instead of a model.

`EchoReplay` takes the HC-SR04's place on the Romeo's TRIG/ECHO pins. The
Romeo pings when its firmware decides, so the recorded echoes are replayed
per ping: the n-th measurement the replayed firmware triggers gets the n-th
recorded echo, timed from this run's TRIG fall with the recorded delay and
width. The sensor's own rules stay (a TRIG HIGH shorter than 10 us, or a
trigger while an echo is in progress, starts no measurement), and every
accepted trigger is checked against the recorded TRIG instant: a firmware
that pings at other times shows in `counters` (and in the SENSOR records,
which this part writes as the HC-SR04 does). A trigger within the
tolerance of the recorded one gets its echo at the recorded instant (a
bench recording knows its TRIG instants to a few us only; anchoring the
echoes there keeps the replayed pings from drifting by that error ping
after ping), any other one relative to itself. An emulator recording's
tolerance is 0: the same firmware triggers at the same ns. A ping beyond
the recording (or one a bench recording lost) gets no echo (the module's
38 ms), counted.

`PinReplay` drives recorded edges onto one pin (the spike line at the
Romeo's interrupt pin, when the recording's pulses replace the HUZZAH32's).
"""
from __future__ import annotations

import struct

from rtod_link.trace import Kind

NO_ECHO_NS = 38_000_000      # the HC-SR04 model's timeout pulse (emu/rtod_emu/models/hcsr04.py)
ECHO_DELAY_NS = 460_000      # its TRIG-fall -> ECHO-rise delay (rig choice, same file)
MIN_TRIGGER_NS = 10_000      # shortest TRIG HIGH the module accepts


class EchoReplay:
    """Recorded echoes onto `board`.pin`echo_pin`, one per accepted trigger
    (see the module docstring). `pings`: rtod_tools.replay.recording.Ping,
    by index; `trig_tolerance_ns`: how far a trigger may lie from the
    recorded one before it counts as moved."""

    def __init__(self, pings, board: str = "romeo", echo_pin: int = 9, trig_tolerance_ns: int = 0):
        self.by_index = {p.index: p for p in pings}
        self.board = board
        self.echo_pin = int(echo_pin)
        self.tol = int(trig_tolerance_ns)
        self._level = 0
        self._rise: int | None = None
        self._busy_until = -1
        self._n = 0
        self._drives: list[tuple[str, int, int, int]] = []
        self.records: list[tuple[int, int, bytes]] = []   # SENSOR records, as the HC-SR04 part traces them
        self.counters = {"pings": 0, "replayed": 0, "unrecorded": 0, "trig_moved": 0, "max_trig_offset_ns": 0,
                         "ignored_short_trigger": 0, "ignored_busy": 0}

    # ---- the part's interface (emu/kernel/robot.cpp PyObjectPart)
    def on_pin(self, board: str, pin: int, t_ns: int, level: int) -> None:
        level = 1 if level else 0
        if level == self._level:
            return
        self._level = level
        if level:
            self._rise = t_ns
            return
        rise, self._rise = self._rise, None
        c = self.counters
        if rise is None or t_ns - rise < MIN_TRIGGER_NS:
            c["ignored_short_trigger"] += 1
            return
        if t_ns < self._busy_until:
            c["ignored_busy"] += 1
            return
        i = self._n
        self._n += 1
        c["pings"] += 1
        p = self.by_index.get(i)
        if p is None:
            c["unrecorded"] += 1
            rise_t, width = t_ns + ECHO_DELAY_NS, NO_ECHO_NS
        else:
            c["replayed"] += 1
            width = p.width_ns
            off = abs(t_ns - p.trig_fall_ns)
            if off > c["max_trig_offset_ns"]:
                c["max_trig_offset_ns"] = off
            if off > self.tol:
                c["trig_moved"] += 1
                rise_t = t_ns + p.delay_ns
            else:   # within the tolerance: at the recorded instant (module docstring)
                rise_t = max(t_ns + 1, p.trig_fall_ns + p.delay_ns)
        fall_t = rise_t + width
        self._busy_until = fall_t
        self._drives.append((self.board, self.echo_pin, rise_t, 1))
        self._drives.append((self.board, self.echo_pin, fall_t, 0))
        self.records.append((fall_t, int(Kind.SENSOR),
                             struct.pack("<IB", (width // 1000) & 0xFFFFFFFF, 1 if width >= NO_ECHO_NS else 0)))

    def take_drives(self):
        out, self._drives = self._drives, []
        return out

    def next_activity(self):
        return None


class PinReplay:
    """Recorded edges [(t_ns, level)] onto `board`.pin`pin`: all handed to
    the board at the first call (its input queue applies them at their
    instants, and its idle-pass fast-forward sees them coming)."""

    def __init__(self, edges, board: str, pin: int):
        self._drives = [(board, int(pin), int(t), 1 if v else 0) for t, v in sorted(edges)]
        self.counters = {"edges": len(self._drives)}

    def on_pin(self, board, pin, t_ns, level) -> None:   # listens to nothing
        pass

    def take_drives(self):
        out, self._drives = self._drives, []
        return out

    def next_activity(self):
        return None
