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
report them.
"""
from __future__ import annotations

import bisect
from operator import itemgetter
from typing import NamedTuple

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
    if t_ns < TIMER0_START_NS + TIMER0_PERIOD_NS:
        return 0
    k = (t_ns - TIMER0_START_NS) // TIMER0_PERIOD_NS
    return k + (3 * k) // 125


def instant_of_millis(ms: int) -> int:
    """The instant millis() first reads >= ms (the timer0 overflow that gets it there)."""
    if ms <= 0:
        return 0
    k = max(1, (ms * 125) // 128 - 1)
    while k + (3 * k) // 125 < ms:
        k += 1
    while k > 1 and (k - 1) + (3 * (k - 1)) // 125 >= ms:
        k -= 1
    return TIMER0_START_NS + k * TIMER0_PERIOD_NS


class _Blocked:
    """The loop's ping windows (TRIG fall .. pulseIn's return): a check due
    inside one happens when pulseIn returns."""

    def __init__(self, windows: list[tuple[int, int]]):
        self.w = sorted(windows)
        self.starts = [a for a, _ in self.w]

    def check_at(self, t: int) -> int:
        i = bisect.bisect_right(self.starts, t) - 1
        if i >= 0 and self.w[i][0] <= t < self.w[i][1]:
            return self.w[i][1]
        return t


# ------------------------------------------------------------ derivations
def maxhits(obs: list[tuple], max_error_us: int | None = None) -> list[Decision]:
    """From (t_ns, point, m, first, hits) observations (Board.take_observations):
    every push after the first of a count compares |m - first| with MAX_ERROR_US."""
    tol = firmware_config.get("romeo_ble", "MAX_ERROR_US") if max_error_us is None else max_error_us
    out = []
    append, new = out.append, tuple.__new__   # a Decision without its __new__'s Python frame
    k = -1
    for o in obs:
        if o[1] != OBS_MAXHITS:
            continue
        k += 1   # the push's number among the pushes
        t, _, m, first, hits = o
        if hits == 0:
            continue   # the first reading of a count is compared with nothing
        diff = abs(int(m) - int(first))
        append(new(Decision, (int(t), "maxhits", k, diff <= tol, float(abs(tol - diff)))))
    return out


def no_echo(pings: list[tuple[int, int]]) -> list[Decision]:
    """From (TRIG fall, echo end) per ping: pulseIn's timeout against the echo's end."""
    timeout = firmware_config.get("romeo_ble", "PULSEIN_TIMEOUT_US") * NS_PER_US
    new = tuple.__new__
    return [new(Decision, (int(fall + (took if took < timeout else timeout)), "no_echo_timeout", k,
                           took <= timeout, abs(timeout - took) / NS_PER_US))
            for k, (fall, took) in enumerate((fall, end - fall) for fall, end in pings)]


def _race(kind: str, events: list[int], threshold_ms: int, stamp_delay_ns: int, blocked: _Blocked,
          since0: int | None) -> list[Decision]:
    """A polled elapsed-time decision against the event that restarts it:
    after each event (stamped in millis() at event + stamp_delay), the check
    that finds threshold_ms run out races the next event."""
    out = []
    append, new = out.append, tuple.__new__
    prev = since0
    for k, t in enumerate(events):
        stamp = t + stamp_delay_ns
        if prev is not None:
            due = blocked.check_at(instant_of_millis(millis_at(prev) + threshold_ms))
            append(new(Decision, (int(due if due < stamp else stamp), kind, k, due <= stamp,
                                  abs(stamp - due) / NS_PER_US)))
        prev = stamp
    return out


def turn_timeout(spikes: list[int], blocked: _Blocked) -> list[Decision]:
    return _race("turn_timeout", sorted(spikes), firmware_config.get("romeo_ble", "TURN_TIMEOUT_MS"),
                 SPIKE_STAMP_DELAY_NS, blocked, None)


def failsafe(heartbeats: list[int], blocked: _Blocked) -> list[Decision]:
    # the silence clock starts at power-on (last_heard_ms = 0)
    return _race("failsafe_silence", [blocked.check_at(t) for t in sorted(heartbeats)],
                 firmware_config.get("romeo_ble", "HOST_SILENCE_STOP_MS"), 0, blocked, 0)


def derive(obs: list[tuple], pings: list[tuple[int, int]], spikes: list[int], heartbeats: list[int]) -> list[Decision]:
    """All four kinds, in time order."""
    timeout = firmware_config.get("romeo_ble", "PULSEIN_TIMEOUT_US") * NS_PER_US
    blocked = _Blocked([(f, min(e, f + timeout)) for f, e in pings])
    ds = maxhits(obs) + no_echo(pings) + turn_timeout(spikes, blocked) + failsafe(heartbeats, blocked)
    # by (t_ns, kind id, index): the kinds are concatenated in KIND_ID order,
    # each in index order, so a stable sort by the instant alone gives it
    # (and (kind, index) is unique: no further tie)
    ds.sort(key=_T_NS)
    return ds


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
    return derive(obs, pings, spikes, hb)


# ------------------------------------------------------------ reporting
def summary(ds: list[Decision]) -> dict:
    """Per kind: count, outcomes, the smallest margin and how many were
    closer than the tier tolerance; overall the smallest margin and its decision."""
    tols = {kind: tolerance_us(kind) for kind in KINDS}
    of = {kind: [] for kind in KINDS}
    for d in ds:
        of[d[1]].append(d)   # one pass: each decision to its kind's list (an unknown kind: KeyError)
    per = {}
    for kind in KINDS:
        margins = list(map(_MARGIN, of[kind]))
        tol = tols[kind]
        low = min(margins, default=None)
        per[kind] = {"count": len(margins), "outcome_true": sum(map(_OUTCOME, of[kind])),
                     "min_margin_us": None if low is None else round(low, 3),
                     "tolerance_us": tol, "marginal": len([m for m in margins if m <= tol])}
    low = min(ds, key=_MARGIN, default=None)
    return {"min_decision_margin_us": None if low is None else round(low.margin_us, 3),
            "min_decision": None if low is None else low.as_dict(),
            "marginal": [d.as_dict() for d in ds if d[4] <= tols[d[1]]],
            "by_kind": per}


_T_NS, _OUTCOME, _MARGIN = itemgetter(0), itemgetter(3), itemgetter(4)   # Decision's fields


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
