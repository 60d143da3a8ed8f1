"""Decision margins: the Romeo firmware's decisions that a few microseconds can flip.

Four decisions of the Romeo's firmware turn on a comparison that a small
timing difference between two tiers (or two boards) can tip:

| kind | the firmware | deciding quantity vs threshold | outcome True |
|---|---|---|---|
| `maxhits` | `MaxHits::push`: a reading counts as a hit when `|m - first| <= MAX_ERROR_US` | `|m - first|` (us, the firmware's own readings) vs 120 us | a hit |
| `no_echo_timeout` | `pulseIn(ECHO, HIGH, PULSEIN_TIMEOUT_US)` returns 0 (far) when the echo has not ended 8000 us after the call | TRIG fall -> echo end vs 8000 us | the echo was read |
| `turn_timeout` | `Drive::update`: forward again when `millis() - last_spike_ms >= TURN_TIMEOUT_MS`, unless the next spike's ISR came first | the next spike's ISR vs the first loop check at which the 500 ms had run out | timed out (forward) before the spike |
| `failsafe_silence` | `Drive::update`: motors stop when `millis() - last_heard_ms >= HOST_SILENCE_STOP_MS` | the next heartbeat's handling vs the first check at which the 1000 ms had run out | stopped before the heartbeat |

Each is a `Decision(t_ns, kind, index, outcome, margin_us)`: `margin_us`
>= 0 is how far the deciding quantity was from its threshold (0 = on it),
`index` its number among the decisions of its kind (ping k, spike k,
heartbeat k), which aligns two tiers' decisions.

Where the inputs come from (docs/fidelity.md, "Decision margins"):

* **maxhits** needs the firmware's own readings, which nothing outside the
  chip sees. The native build reports them through an observation hook
  (firmware/romeo_ble/observe.h, `RTOD_OBSERVE`: the reading, the filter's
  `first` and `hits` before each push; it charges no time and expands to
  nothing on the AVR). On simavr, `MaxHits::push` is kept out of line on the
  AVR and a probe at its entry reads the same three from the ELF: `m` in
  r22:r23, `this` in r24:r25, `hits_` and `first_` at this+3 and this+4
  (`Board.take_observations()` gives both tiers' in one form).
* the three **time decisions** are derived from what both tiers show
  outside the chip -- TRIG falls and echo ends, spike-line edges at the
  Romeo's pin, heartbeat frames into its UART -- with the AVR's millis()
  clock (timer0 overflows every 1.024 ms from `TIMER0_START_NS`; millis()
  = k + floor(3k/125) after k of them, the AVR core's and the native core's
  arithmetic) and the loop's blocking: a check that falls inside a ping
  (the loop waits in pulseIn) happens when pulseIn returns. They hold to a
  loop pass (~30 us) and the ISR's stamp delay; the same derivation serves
  both tiers, so their margins compare like for like.

`from_log` works on a conformance log (rtod_emu.conformance), `from_trace`
on an event trace (a closed-loop run); `summary` and `first_difference`
report them. The derivations run on numpy columns (`Decisions`: a long
run's tens of thousands of decisions are summarized and filtered without
a Decision object each; `from_trace_columns` is what the lockstep rig reads).
"""
from __future__ import annotations

from itertools import chain
from operator import itemgetter
from typing import NamedTuple

import numpy as np

from . import firmware_config
from .tolerances import TOLERANCES

NS_PER_US = 1000

OBS_MAXHITS = 1                 # firmware/romeo_ble/observe.h RTOD_OBS_MAXHITS
KINDS = ("maxhits", "no_echo_timeout", "turn_timeout", "failsafe_silence")
KIND_ID = {k: i + 1 for i, k in enumerate(KINDS)}     # the DECISION trace record's first byte
# the measured tier tolerance a decision is judged against (rtod_emu.tolerances.TOLERANCES keys):
# a decision closer than this to its threshold may fall either way on the other tier
TOLERANCE_KEY = {"maxhits": "tof_diff_us_max_abs", "no_echo_timeout": "tof_diff_us_max_abs",
                 "turn_timeout": "timeout_diff_us_median", "failsafe_silence": "timeout_diff_us_median"}
# DECISION trace records: only decisions this close to their threshold (the
# summary counts all of them)
TRACE_MARGIN_US = 50.0

TIMER0_START_NS = 170_625       # timer0's start after power-on, measured on the ELF (emu/core timer0_start)
TIMER0_PERIOD_NS = 1_024_000
SPIKE_STAMP_DELAY_NS = 13_500   # spike edge -> onSpike()'s millis(): INT0 entry 12.3 us + the call (fidelity.md)
NO_ECHO_NS = 38_000_000         # HC-SR04: ECHO high ~38 ms without an echo


def tolerance_us(kind: str) -> float:
    return float(TOLERANCES[TOLERANCE_KEY[kind]])


class Decision(NamedTuple):
    """One decision (a tuple: a long run makes tens of thousands, and a
    tuple is built several times faster than a frozen dataclass)."""

    t_ns: int
    kind: str
    index: int
    outcome: bool
    margin_us: float

    def as_dict(self) -> dict:
        return {"kind": self.kind, "index": self.index, "t_s": round(self.t_ns / 1e9, 6),
                "outcome": self.outcome, "margin_us": round(self.margin_us, 3)}

    def trace_data(self) -> bytes:
        """The DECISION trace record: kind id, outcome, margin in ns (u32, saturated)."""
        ns = min(int(round(self.margin_us * NS_PER_US)), 0xFFFFFFFF)
        return bytes([KIND_ID[self.kind], 1 if self.outcome else 0]) + ns.to_bytes(4, "little")


# ------------------------------------------------------------ the AVR's clock
def millis_at(t_ns: int) -> int:
    """millis() at t_ns (timer0 overflows taken by then)."""
    return int(_millis_at(np.array([t_ns], np.int64))[0])


def instant_of_millis(ms: int) -> int:
    """The instant millis() first reads >= ms (the timer0 overflow that gets it there)."""
    return int(_instant_of_millis(np.array([ms], np.int64))[0])


def _millis_at(t_ns: np.ndarray) -> np.ndarray:
    """millis_at of each instant (int64 ns)."""
    k = (t_ns - TIMER0_START_NS) // TIMER0_PERIOD_NS
    return np.where(t_ns < TIMER0_START_NS + TIMER0_PERIOD_NS, 0, k + (3 * k) // 125)


def _instant_of_millis(ms: np.ndarray) -> np.ndarray:
    """instant_of_millis of each: the first overflow k >= 1 with k + 3k/125 >= ms
    (millis() never falls, so from a guess up to it, then down while the one before reaches it)."""
    k = np.maximum(1, (ms * 125) // 128 - 1)
    while True:
        low = k + (3 * k) // 125 < ms
        if not low.any():
            break
        k = k + low
    while True:
        j = k - 1
        high = (k > 1) & (j + (3 * j) // 125 >= ms)
        if not high.any():
            break
        k = k - high
    return np.where(ms <= 0, 0, TIMER0_START_NS + k * TIMER0_PERIOD_NS)


class _Blocked:
    """The loop's ping windows (TRIG fall .. pulseIn's return): a check due
    inside one happens when pulseIn returns."""

    def __init__(self, windows: list[tuple[int, int]]):
        w = sorted(windows)
        self.starts = np.array([a for a, _ in w], np.int64)
        self.ends = np.array([b for _, b in w], np.int64)

    def check_at(self, t: int) -> int:
        return int(self.checks_at(np.array([t], np.int64))[0])

    def checks_at(self, t: np.ndarray) -> np.ndarray:
        """check_at of each instant: the end of the last window starting at
        or before it, if it is still open."""
        if not len(self.starts):
            return t
        i = np.searchsorted(self.starts, t, "right") - 1
        end = self.ends[np.maximum(i, 0)]
        return np.where((i >= 0) & (t < end), end, t)


# ------------------------------------------------------------ derivations
def maxhits(obs: list[tuple], max_error_us: int | None = None) -> list[Decision]:
    """From (t_ns, point, m, first, hits) observations (Board.take_observations):
    every push after the first of a count compares |m - first| with MAX_ERROR_US."""
    return _maxhits(obs, max_error_us).list()


def _maxhits(obs: list[tuple], max_error_us: int | None = None) -> "Decisions":
    tol = firmware_config.get("romeo_ble", "MAX_ERROR_US") if max_error_us is None else max_error_us
    if not obs:
        return Decisions.empty()
    o = np.fromiter(chain.from_iterable(obs), np.int64, 5 * len(obs)).reshape(-1, 5)
    o = o[o[:, 1] == OBS_MAXHITS]
    index = np.flatnonzero(o[:, 4] != 0)   # the push's number; the first reading of a count is compared with nothing
    o = o[index]
    diff = np.abs(o[:, 2] - o[:, 3])
    return Decisions(o[:, 0], np.full(len(o), KIND_ID["maxhits"], np.int8), index,
                     diff <= tol, np.abs(tol - diff).astype(np.float64))


def no_echo(pings: list[tuple[int, int]]) -> list[Decision]:
    """From (TRIG fall, echo end) per ping: pulseIn's timeout against the echo's end."""
    return _no_echo(pings).list()


def _no_echo(pings: list[tuple[int, int]]) -> "Decisions":
    timeout = firmware_config.get("romeo_ble", "PULSEIN_TIMEOUT_US") * NS_PER_US
    if not pings:
        return Decisions.empty()
    p = np.fromiter(chain.from_iterable(pings), np.int64, 2 * len(pings)).reshape(-1, 2)
    took = p[:, 1] - p[:, 0]
    # int64 ns -> float64 is exact (< 2**53), so the division rounds as Python's int / int
    return Decisions(p[:, 0] + np.minimum(took, timeout), np.full(len(p), KIND_ID["no_echo_timeout"], np.int8),
                     np.arange(len(p)), took <= timeout, np.abs(timeout - took) / NS_PER_US)


def _race(kind: str, events: np.ndarray, threshold_ms: int, stamp_delay_ns: int, blocked: _Blocked,
          since0: int | None) -> "Decisions":
    """A polled elapsed-time decision against the event that restarts it:
    after each event (stamped in millis() at event + stamp_delay), the check
    that finds threshold_ms run out races the next event."""
    if not len(events):
        return Decisions.empty()
    stamp = events + stamp_delay_ns
    if since0 is None:   # the first event restarts a clock nothing started: no decision
        prev, stamp, index = stamp[:-1], stamp[1:], np.arange(1, len(stamp))
    else:
        prev, index = np.concatenate([np.array([since0], np.int64), stamp[:-1]]), np.arange(len(stamp))
    due = blocked.checks_at(_instant_of_millis(_millis_at(prev) + threshold_ms))
    # int64 ns -> float64 is exact (< 2**53), so the division rounds as Python's int / int
    return Decisions(np.minimum(due, stamp), np.full(len(stamp), KIND_ID[kind], np.int8), index,
                     due <= stamp, np.abs(stamp - due) / NS_PER_US)


def turn_timeout(spikes: list[int], blocked: _Blocked) -> list[Decision]:
    return _turn_timeout(spikes, blocked).list()


def _turn_timeout(spikes: list[int], blocked: _Blocked) -> "Decisions":
    return _race("turn_timeout", np.sort(np.array(spikes, np.int64)), firmware_config.get("romeo_ble", "TURN_TIMEOUT_MS"),
                 SPIKE_STAMP_DELAY_NS, blocked, None)


def failsafe(heartbeats: list[int], blocked: _Blocked) -> list[Decision]:
    return _failsafe(heartbeats, blocked).list()


def _failsafe(heartbeats: list[int], blocked: _Blocked) -> "Decisions":
    # the silence clock starts at power-on (last_heard_ms = 0)
    return _race("failsafe_silence", blocked.checks_at(np.sort(np.array(heartbeats, np.int64))),
                 firmware_config.get("romeo_ble", "HOST_SILENCE_STOP_MS"), 0, blocked, 0)


def derive(obs: list[tuple], pings: list[tuple[int, int]], spikes: list[int], heartbeats: list[int]) -> list[Decision]:
    """All four kinds, in time order."""
    return derive_columns(obs, pings, spikes, heartbeats).list()


def derive_columns(obs: list[tuple], pings: list[tuple[int, int]], spikes: list[int],
                   heartbeats: list[int]) -> "Decisions":
    """derive's decisions as columns (the list made only when asked)."""
    timeout = firmware_config.get("romeo_ble", "PULSEIN_TIMEOUT_US") * NS_PER_US
    blocked = _Blocked([(f, min(e, f + timeout)) for f, e in pings])
    return Decisions.joined([_maxhits(obs), _no_echo(pings), _turn_timeout(spikes, blocked),
                             _failsafe(heartbeats, blocked)])


def from_log(log) -> list[Decision]:
    """A conformance log (rtod_emu.conformance.Log) -> its decisions."""
    pings = []
    for fall, (rise, end) in zip(log.trig_fall, log.echo):
        pings.append((fall, end if end is not None else rise + NO_ECHO_NS))
    hb = [t for t, label in log.uart_in if label == "CMD_HEARTBEAT"]
    return derive(list(log.observations), pings, list(log.spikes), hb)


def from_trace(records, obs: list[tuple], echo_delay_ns: int) -> list[Decision]:
    """A closed-loop run's trace records (t, kind, data) and the Romeo's
    observations -> its decisions. The TRIG fall of a ping is its SENSOR
    record (at the echo's end) minus the width and the model's echo delay."""
    return from_trace_columns(records, obs, echo_delay_ns).list()


def from_trace_columns(records, obs: list[tuple], echo_delay_ns: int) -> "Decisions":
    """from_trace's decisions as columns (the list made only when asked)."""
    from rtod_link.protocol import MsgType
    from rtod_link.trace import Kind

    pings, spikes, hb = [], [], []
    sensor, pulse, down, beat = int(Kind.SENSOR), int(Kind.SPIKE_PULSE), int(Kind.UART_DOWN), int(MsgType.CMD_HEARTBEAT)
    from_bytes = int.from_bytes
    ping, spike, heard = pings.append, spikes.append, hb.append
    for t, k, d in records:
        if k == sensor:
            ping((t - from_bytes(d[:4], "little") * NS_PER_US - echo_delay_ns, t))
        elif k == pulse:
            spike(t)
        elif k == down and d and d[0] == beat:
            heard(t)
    pings.sort()
    return derive_columns(obs, pings, spikes, hb)


# ------------------------------------------------------------ reporting
class Decisions:
    """Decisions as columns (numpy arrays: t_ns, kind id, index, outcome,
    margin_us), in the order given. A long run's tens of thousands are
    summarized and filtered without making a Decision each; `list()` makes
    them (once)."""

    __slots__ = ("t_ns", "kind", "index", "outcome", "margin_us", "_list")

    def __init__(self, t_ns, kind, index, outcome, margin_us, as_list: list[Decision] | None = None):
        self.t_ns, self.kind, self.index = t_ns, kind, index
        self.outcome, self.margin_us = outcome, margin_us
        self._list = as_list

    @classmethod
    def empty(cls) -> "Decisions":
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int8), np.zeros(0, np.int64),
                   np.zeros(0, bool), np.zeros(0, np.float64))

    @classmethod
    def of(cls, ds: list[Decision]) -> "Decisions":
        """A list's columns (the list itself kept: its own objects are what
        list() and the summary give back)."""
        n = len(ds)
        return cls(np.fromiter(map(_T_NS, ds), np.int64, n),
                   np.fromiter(map(KIND_ID.__getitem__, map(_KIND, ds)), np.int8, n),   # an unknown kind: KeyError
                   np.fromiter(map(_INDEX, ds), np.int64, n), np.fromiter(map(_OUTCOME, ds), bool, n),
                   np.fromiter(map(_MARGIN, ds), np.float64, n), list(ds))

    @classmethod
    def joined(cls, parts: list["Decisions"]) -> "Decisions":
        """Parts in one, by (t_ns, kind id, index) ((kind, index) is unique: a total order)."""
        cols = [np.concatenate([getattr(p, f) for p in parts]) for f in ("t_ns", "kind", "index", "outcome", "margin_us")]
        order = np.lexsort((cols[2], cols[1], cols[0]))
        return cls(*(c[order] for c in cols))

    def __len__(self) -> int:
        return len(self.t_ns)

    def _at(self, idx) -> list[Decision]:
        if self._list is not None:
            return [self._list[i] for i in idx.tolist()]
        new, names = tuple.__new__, _KIND_OF_ID
        return [new(Decision, (t, names[k], i, o, m)) for t, k, i, o, m in
                zip(self.t_ns[idx].tolist(), self.kind[idx].tolist(), self.index[idx].tolist(),
                    self.outcome[idx].tolist(), self.margin_us[idx].tolist())]

    def list(self) -> list[Decision]:
        """The Decisions (a new list each call; the objects made once)."""
        if self._list is None:
            self._list = self._at(np.arange(len(self)))
        return list(self._list)

    def within(self, margin_us: float) -> list[Decision]:
        """The decisions at most margin_us from their thresholds, in order."""
        return self._at(np.flatnonzero(self.margin_us <= margin_us))

    def summary(self) -> dict:
        """summary()'s report."""
        tols = {kind: tolerance_us(kind) for kind in KINDS}
        tol_of = np.array([0.0] + [tols[k] for k in KINDS])[self.kind]
        per = {}
        for kind in KINDS:
            sel = np.flatnonzero(self.kind == KIND_ID[kind])
            margins = self.margin_us[sel]
            low = self._at(sel[[int(np.argmin(margins))]])[0] if len(sel) else None   # the first smallest
            per[kind] = {"count": len(sel), "outcome_true": int(np.count_nonzero(self.outcome[sel])),
                         "min_margin_us": None if low is None else round(low.margin_us, 3),
                         "tolerance_us": tols[kind], "marginal": int(np.count_nonzero(margins <= tols[kind]))}
        low = self._at(np.array([int(np.argmin(self.margin_us))]))[0] if len(self) else None
        return {"min_decision_margin_us": None if low is None else round(low.margin_us, 3),
                "min_decision": None if low is None else low.as_dict(),
                "marginal": [d.as_dict() for d in self._at(np.flatnonzero(self.margin_us <= tol_of))],
                "by_kind": per}


def summary(ds: "list[Decision] | Decisions") -> dict:
    """Per kind: count, outcomes, the smallest margin and how many were
    closer than the tier tolerance; overall the smallest margin and its decision."""
    return (ds if isinstance(ds, Decisions) else Decisions.of(ds)).summary()


_T_NS, _KIND, _INDEX, _OUTCOME, _MARGIN = (itemgetter(i) for i in range(5))   # Decision's fields
_KIND_OF_ID = (None,) + KINDS


def first_difference(a: list[Decision], b: list[Decision], before_ns: int | None = None) -> dict | None:
    """The earliest decision (kind, index) whose outcome differs between two
    tiers' decisions (a: native, b: the other), up to `before_ns`, or None.
    `marginal`: both tiers' margins within the tier tolerance."""
    bi = {(d.kind, d.index): d for d in b}
    for d in sorted(a, key=lambda d: d.t_ns):
        if before_ns is not None and d.t_ns > before_ns:
            break
        e = bi.get((d.kind, d.index))
        if e is None or e.outcome == d.outcome:
            continue
        tol = tolerance_us(d.kind)
        return {"decision": d.kind, "index": d.index, "t_s": round(min(d.t_ns, e.t_ns) / 1e9, 6),
                "outcome_native": d.outcome, "outcome_other": e.outcome,
                "margin_us_native": round(d.margin_us, 3), "margin_us_other": round(e.margin_us, 3),
                "tolerance_us": tol, "marginal": d.margin_us <= tol and e.margin_us <= tol}
    return None
