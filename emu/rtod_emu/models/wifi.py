"""Realistic WiFi pieces for the in-process UDP network (`UdpNetwork`).

Four optional effects on top of the base model (latency +- uniform jitter,
independent loss), each off by default, so a network built without them
draws exactly what it always drew (docs/emulator-models.md, section 3a):

- `TailDelay`: a heavy-tailed extra delay, log-normal or Pareto, on a
  fraction of the datagrams (ESP32 pings show a median of a few ms and a
  99th percentile 5-10x higher; the sources are in the docs).
- `BurstLoss`: Gilbert-Elliott loss. A two-state chain in *time* (good /
  bad, exponential sojourns), shared by both directions (one radio
  channel); in the bad state a datagram is lost with `loss_bad`. Good-state
  loss is the network's own independent `loss`.
- stalls: scheduled intervals [start, start + duration) in which the radio
  passes nothing: a datagram sent during one is held until it ends
  (`hold`: the MAC queues and retries, then flushes) or lost (`drop`).
- `DelayTrace`: measured one-way delays replayed as the link's delay
  instead of latency +- jitter (CSV, `load_delay_csv`).

Randomness: every effect draws from its own `random.Random` seeded from the
network's seed and a label, a fixed number of draws per datagram (one
uniform per draw, inverse-CDF sampling), never from the base stream, so
switching an effect on or changing its parameters leaves the base model's
outcomes (jitter, loss, duplicates...) of every datagram unchanged.
"""
from __future__ import annotations

import bisect
import csv
import math
import random
from dataclasses import dataclass
from pathlib import Path
from statistics import NormalDist

from ._util import check_nonneg, check_pos, check_prob

__all__ = ["TailDelay", "BurstLoss", "GilbertElliott", "DelayTrace", "load_delay_csv",
           "STALL_MODES", "TAIL_KINDS", "check_stalls", "udp_wifi_kwargs"]

NS_PER_MS = 1_000_000
TAIL_KINDS = ("none", "lognormal", "pareto")
STALL_MODES = ("hold", "drop")
_UNIT = NormalDist()


def uniform_open(rng: random.Random) -> float:
    """One uniform draw in the open interval (0, 1) (safe for inverse CDFs)."""
    return (rng.getrandbits(53) + 0.5) / 9007199254740992.0


@dataclass(frozen=True)
class TailDelay:
    """Extra delay with probability `prob`: log-normal with median `scale_ns`
    and sigma `shape`, or Pareto with minimum `scale_ns` and index `shape`
    (alpha; <= 2 has infinite variance); capped at `max_ns`."""
    kind: str = "lognormal"
    scale_ns: int = 1_000_000
    shape: float = 1.0
    prob: float = 1.0
    max_ns: int = 1_000 * NS_PER_MS

    def __post_init__(self):
        if self.kind not in TAIL_KINDS[1:]:
            raise ValueError(f"tail must be one of {TAIL_KINDS}, got {self.kind!r}")
        check_pos("tail_ms", self.scale_ns)
        check_pos("tail_shape", self.shape)
        check_prob("tail_prob", self.prob)
        check_nonneg("tail_max_ms", self.max_ns)

    def sample_ns(self, u_pick: float, u_value: float) -> int:
        """The extra delay for two uniforms in (0, 1)."""
        if u_pick >= self.prob:
            return 0
        if self.kind == "lognormal":
            x = self.scale_ns * math.exp(self.shape * _UNIT.inv_cdf(u_value))
        else:
            x = self.scale_ns / (1.0 - u_value) ** (1.0 / self.shape)
        return int(min(x, self.max_ns))


@dataclass(frozen=True)
class BurstLoss:
    """Gilbert-Elliott parameters: mean sojourn in the good and in the bad
    state (ns), loss probability in the bad state."""
    good_mean_ns: int
    bad_mean_ns: int
    loss_bad: float = 1.0

    def __post_init__(self):
        check_pos("burst_good_ms", self.good_mean_ns)
        check_pos("burst_bad_ms", self.bad_mean_ns)
        check_prob("burst_loss", self.loss_bad)

    @property
    def bad_fraction(self) -> float:
        return self.bad_mean_ns / (self.good_mean_ns + self.bad_mean_ns)


class GilbertElliott:
    """The chain itself, in virtual time: starts good at t = 0; sojourns are
    exponential (rounded to >= 1 ns), drawn lazily from its own stream, so the
    state at an instant depends only on the seed and the instant, never on how
    much traffic asked. Queries may go back in time by up to `keep_ns`."""

    def __init__(self, p: BurstLoss, seed, keep_ns: int = 1_000 * NS_PER_MS):
        self.p = p
        self._rng = random.Random(f"gilbert-elliott:{seed}")
        self._bounds = [0]          # state i (i % 2: 0 good, 1 bad) starts at _bounds[i - _first]
        self._first = 0             # index of _bounds[0]
        self.keep_ns = keep_ns
        self.bad_periods = 0

    def _extend(self) -> None:
        i = self._first + len(self._bounds) - 1        # state that starts at the last bound
        mean = self.p.bad_mean_ns if i % 2 else self.p.good_mean_ns
        d = max(1, round(-mean * math.log(uniform_open(self._rng))))
        self._bounds.append(self._bounds[-1] + d)
        if (i + 1) % 2:
            self.bad_periods += 1

    def is_bad(self, t_ns: int) -> bool:
        while self._bounds[-1] <= t_ns:
            self._extend()
        # forget states that ended long before this query (queries come in
        # near time order: sends within one scheduler quantum)
        cut = bisect.bisect_right(self._bounds, t_ns - self.keep_ns) - 1
        if cut > 0:
            del self._bounds[:cut]
            self._first += cut
        j = bisect.bisect_right(self._bounds, t_ns) - 1
        if j < 0:
            raise ValueError(f"GilbertElliott: instant {t_ns} ns is older than the kept history")
        return bool((self._first + j) % 2)


class DelayTrace:
    """Measured one-way delays, replayed. With `times_ns` (a `t_s` column)
    the delay of a datagram sent at t is the last sample at or before t
    (sample and hold, the trace repeating with its own period); without,
    datagram n gets sample n (repeating). `source` names the file."""

    def __init__(self, delays_ns, times_ns=None, source: str = "<trace>"):
        self.delays_ns = [check_nonneg(f"{source}: delay", int(d), integer=True) for d in delays_ns]
        if not self.delays_ns:
            raise ValueError(f"{source}: no delays")
        self.source = source
        self.times_ns = None
        if times_ns is not None:
            ts = [int(t) for t in times_ns]
            if len(ts) != len(self.delays_ns):
                raise ValueError(f"{source}: {len(ts)} times for {len(self.delays_ns)} delays")
            if any(b <= a for a, b in zip(ts, ts[1:])):
                raise ValueError(f"{source}: t_s must increase strictly")
            self.times_ns = [t - ts[0] for t in ts]
            # one more mean step after the last sample, so the repeat keeps the spacing
            step = self.times_ns[-1] // (len(ts) - 1) if len(ts) > 1 else NS_PER_MS
            self.period_ns = self.times_ns[-1] + max(1, step)

    @property
    def min_ns(self) -> int:
        return min(self.delays_ns)

    def delay_ns(self, t_ns: int, index: int) -> int:
        if self.times_ns is None:
            return self.delays_ns[index % len(self.delays_ns)]
        j = bisect.bisect_right(self.times_ns, t_ns % self.period_ns) - 1
        return self.delays_ns[max(0, j)]


def load_delay_csv(path: str | Path) -> DelayTrace:
    """A CSV with a header: `delay_ms` (one-way delay per datagram, in order)
    and optionally `t_s` (the instant of each sample: replay by time).
    Other columns are ignored; `#` lines are comments. ValueError (naming
    the file and the line) for anything else."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{p}: cannot read it: {getattr(e, 'strerror', None) or e}") from None
    lines = [(n, ln) for n, ln in enumerate(text.splitlines(), 1) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"{p}: empty (want a header with delay_ms, then one delay per line)")
    rows = list(csv.reader([ln for _, ln in lines]))
    header = [h.strip() for h in rows[0]]
    if "delay_ms" not in header:
        raise ValueError(f"{p}: no delay_ms column in the header {header!r}")
    i_d = header.index("delay_ms")
    i_t = header.index("t_s") if "t_s" in header else None
    delays, times = [], []
    for (n, _), row in zip(lines[1:], rows[1:]):
        try:
            d = float(row[i_d])
            t = float(row[i_t]) if i_t is not None else None
        except (IndexError, ValueError):
            raise ValueError(f"{p}:{n}: not a number in {row!r}") from None
        if not math.isfinite(d) or d < 0 or (t is not None and not math.isfinite(t)):
            raise ValueError(f"{p}:{n}: delay_ms must be a finite number >= 0, got {row!r}")
        delays.append(round(d * NS_PER_MS))
        if t is not None:
            times.append(round(t * 1e9))
    if not delays:
        raise ValueError(f"{p}: a header but no delays")
    return DelayTrace(delays, times if i_t is not None else None, source=str(p))


def check_stalls(stalls) -> list[tuple[int, int]]:
    """[(start_ns, duration_ns)] sorted by start; ValueError otherwise."""
    out = []
    for i, s in enumerate(stalls):
        try:
            start, dur = s
        except (TypeError, ValueError):
            raise ValueError(f"stalls[{i}] must be (start, duration), got {s!r}") from None
        start = check_nonneg(f"stalls[{i}] start", start, integer=True)
        dur = check_nonneg(f"stalls[{i}] duration", dur, integer=True)
        if dur <= 0:
            raise ValueError(f"stalls[{i}] duration must be > 0, got {dur!r}")
        out.append((start, dur))
    return sorted(out)


def udp_wifi_kwargs(u: dict, base_dir: Path | None = None) -> dict:
    """A scenario's [links.udp] table -> the keyword-only arguments of
    `UdpNetwork` for the realistic WiFi effects (empty when none is set, so
    the network is built exactly as before). ValueError names the key."""
    kw: dict = {}
    tail = u.get("tail", "none")
    if tail not in TAIL_KINDS:
        raise ValueError(f"tail must be one of {', '.join(TAIL_KINDS)}, got {tail!r}")
    if tail != "none":
        for k in ("tail_ms", "tail_shape"):
            if not (isinstance(u.get(k), (int, float)) and u[k] > 0):
                raise ValueError(f"{k} must be > 0 with tail = {tail!r}, got {u.get(k)!r}")
        kw["tail"] = TailDelay(tail, round(u["tail_ms"] * NS_PER_MS), float(u["tail_shape"]),
                               float(u.get("tail_prob", 1.0)), round(u.get("tail_max_ms", 1000.0) * NS_PER_MS))
    if u.get("burst_bad_ms", 0):
        if not u.get("burst_good_ms", 0) > 0:
            raise ValueError("burst_good_ms must be > 0 when burst_bad_ms is set (mean time between bursts)")
        kw["burst"] = BurstLoss(round(u["burst_good_ms"] * NS_PER_MS), round(u["burst_bad_ms"] * NS_PER_MS),
                                float(u.get("burst_loss", 1.0)))
    stalls = u.get("stalls", [])
    if stalls:
        conv = []
        for i, s in enumerate(stalls):
            if not (isinstance(s, (list, tuple)) and len(s) == 2 and
                    all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in s)):
                raise ValueError(f"stalls[{i}] must be [t_s, duration_ms], got {s!r}")
            if s[0] < 0 or s[1] <= 0:
                raise ValueError(f"stalls[{i}] needs t_s >= 0 and duration_ms > 0, got {s!r}")
            conv.append((round(s[0] * 1e9), round(s[1] * NS_PER_MS)))
        kw["stalls"] = conv
    mode = u.get("stall_mode", "hold")
    if mode not in STALL_MODES:
        raise ValueError(f"stall_mode must be one of {', '.join(STALL_MODES)}, got {mode!r}")
    if stalls and mode != "hold":
        kw["stall_mode"] = mode
    csv_path = u.get("delay_csv", "")
    if csv_path:
        p = Path(csv_path).expanduser()
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        try:
            kw["delay_trace"] = load_delay_csv(p)
        except ValueError as e:
            raise ValueError(f"delay_csv: {e}") from None
    return kw
