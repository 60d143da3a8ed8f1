"""ToF -> ISI rate coding and the live spike injector's schedule.

    ISI [s] = (min(tof_us, 5883) / 5883)^2 + 0.001

so the ISI spans [1 ms, 1001 ms]. The injector fires at host tick T when
`T - last >= ISI`, checked once per 1 ms tick (the SNN's resolution).

Exactness. Comparing floats would get edge cases wrong (in binary floating
point `1.001 * 1000 == 1000.9999999999999`, so a float test would fire the
ToF-5883 injector one tick early or late depending on how it is written).
The comparison is done in exact integers instead:

    T - last >= 1 + 1000 * x^2 / 5883^2        (all in ms, x = clamped ToF)
    <=>  (T - last - 1) * 5883^2 >= 1000 * x^2

which is equivalent to `T - last >= isi_ticks(x)` with
`isi_ticks(x) = 1 + ceil(1000 * x^2 / 5883^2)`, the smallest whole number of
ticks not shorter than the ISI. The ToF may be an int (as on the wire) or a
float (taken at its exact binary value through `fractions.Fraction`).

`last` before the first spike is the injector's start tick (`start_ms`,
default 0): the first spike comes one ISI after the start, exactly as if a
spike had been injected at the start tick (which it was not).
"""
from __future__ import annotations

import math
import numbers
from fractions import Fraction

from rtod_link.protocol import TOF_MAX_US

TOF_FULL_SCALE_US = TOF_MAX_US  # 5883 us ~ 100 cm: ISI 1.001 s
_FS2 = TOF_FULL_SCALE_US * TOF_FULL_SCALE_US


def _clamped_tof(tof_us) -> Fraction:
    if isinstance(tof_us, bool) or not isinstance(tof_us, numbers.Real):
        raise ValueError(f"ToF must be a real number of microseconds, got {tof_us!r}")
    if isinstance(tof_us, float) and not math.isfinite(tof_us):
        raise ValueError(f"ToF must be finite, got {tof_us!r}")
    x = Fraction(tof_us)
    if x < 0:
        raise ValueError(f"ToF must not be negative, got {tof_us!r} us")
    return min(x, Fraction(TOF_FULL_SCALE_US))


def isi_exact_s(tof_us) -> Fraction:
    """The ISI in seconds as an exact rational."""
    x = _clamped_tof(tof_us)
    return x * x / _FS2 + Fraction(1, 1000)


def isi_s(tof_us) -> float:
    """ISI in seconds for a ToF in microseconds (clamped to 5883 us).

    Raises ValueError for negative, non-finite or non-numeric input."""
    return float(isi_exact_s(tof_us))


def isi_ticks(tof_us) -> int:
    """Smallest number of 1 ms ticks that is >= the ISI: the injector fires
    every `isi_ticks` ticks while the ToF stays the same."""
    if type(tof_us) is int and tof_us >= 0:   # the wire's u16: the same ceiling in integers, no Fraction
        x = min(tof_us, TOF_FULL_SCALE_US)
        return 1 - (-1000 * x * x // _FS2)
    x = _clamped_tof(tof_us)
    r = 1000 * x * x / _FS2  # ISI - 1 ms, in ms, exact
    return 1 + math.ceil(r)


class Injector:
    """The live spike injector's schedule (one source neuron).

    - starts with ToF 5883 us (no measurement yet: ISI 1.001 s);
    - `set_tof(x)` changes the ISI; it takes effect at the next `tick()`
      call (the host drains the link before ticking, so a ToF processed
      before tick T is used by tick T). `last` is not changed by a new ToF:
      a shorter ISI can fire at once if `T - last` already exceeds it.
    - `tick(T)` returns True (one spike) when `T - last >= ISI`, then
      `last = T`. At most one spike per tick (ISI >= 1 ms).
    - before the first spike `last = start_ms`.
    Ticks must be non-decreasing; calling tick() twice for the same T
    cannot fire twice.
    """

    def __init__(self, start_ms: int = 0, tof_us=TOF_FULL_SCALE_US):
        self.start_ms = int(start_ms)
        self.last_ms = self.start_ms
        self.spikes = 0
        self.tof_us = tof_us
        self._ticks = isi_ticks(tof_us)
        self._prev_tick: int | None = None

    @property
    def isi_ticks(self) -> int:
        return self._ticks

    @property
    def isi_s(self) -> float:
        return isi_s(self.tof_us)

    def set_tof(self, tof_us) -> None:
        """New ToF (us); raises ValueError for invalid values (the wire's
        u16 values are always valid; > 5883 clamps)."""
        self._ticks = isi_ticks(tof_us)
        self.tof_us = tof_us

    def tick(self, now_ms: int) -> bool:
        now_ms = int(now_ms)
        if self._prev_tick is not None and now_ms < self._prev_tick:
            raise ValueError(f"injector ticks must not go backwards ({now_ms} after {self._prev_tick})")
        self._prev_tick = now_ms
        if now_ms - self.last_ms >= self._ticks:
            self.last_ms = now_ms
            self.spikes += 1
            return True
        return False

    def passed(self, now_ms: int) -> None:
        """Ticks up to now_ms ran without this injector firing (a scheduler
        that ran them in bulk, having checked next_spike_ms): the same
        state as tick() for each of them."""
        now_ms = int(now_ms)
        if now_ms >= self.next_spike_ms():
            raise ValueError(f"injector would fire by tick {self.next_spike_ms()}, not idle up to {now_ms}")
        self._prev_tick = now_ms

    def fire_through(self, now_ms: int) -> range:
        """Ticks up to now_ms ran with the ToF unchanged (a scheduler that
        ran them in bulk, the injections included: HostStack.run_scheduled):
        the same state as tick() for each of them. Returns the ticks at
        which it fired (next_spike_ms(), then every isi_ticks)."""
        now_ms = int(now_ms)
        fired = range(self.next_spike_ms(), now_ms + 1, self._ticks)
        if fired:
            self.last_ms = fired[-1]
            self.spikes += len(fired)
        self._prev_tick = now_ms
        return fired

    def adopt_followed(self, last_ms: int, fired: int, tof_us, prev_tick: int | None) -> None:
        """The state after ticks that the lockstep emulator's kernel ran
        for it (cosim.py `_adopt_host`): its last firing, how many times it
        fired, its last ToF (None: unchanged), the last tick run (None: none
        ran), as set_tof() and tick() / fire_through() would leave it."""
        if tof_us is not None:
            self.set_tof(tof_us)
        self.last_ms = int(last_ms)
        self.spikes += int(fired)
        if prev_tick is not None:
            self._prev_tick = int(prev_tick)

    def next_spike_ms(self) -> int:
        """Tick of the next spike if the ToF does not change."""
        t = self.last_ms + self._ticks
        if self._prev_tick is not None and t <= self._prev_tick:
            t = self._prev_tick + 1
        return t

    def schedule(self, now_ms: int) -> tuple[int, int]:
        """The next spikes as tick offsets from now_ms: (first, period),
        first = next_spike_ms() - now_ms (at least 0), period = isi_ticks
        (a backend's bulk run: HostStack.run_scheduled)."""
        return max(0, self.next_spike_ms() - now_ms), self._ticks


class SonarInjectors:
    """One Injector per sonar of a multi-sonar robot (the network replicated
    per sensor: injector neuron i is sonar i's rate code), behind the one
    Injector's interface, so a scheduler that asks `next_spike_ms()` and
    calls `passed()` sees them as one source:

    - `set_tof(x, sonar)` sets sonar `sonar`'s ToF (every sonar starts at
      5883 us, no measurement yet);
    - `tick(T)` ticks each; True when any fired, and `fired` lists the sonars
      that did (in index order);
    - `next_spike_ms()` is the earliest of theirs.
    """

    def __init__(self, sonars: int, start_ms: int = 0):
        if sonars < 1:
            raise ValueError(f"a robot has at least one sonar, got {sonars}")
        self.start_ms = int(start_ms)
        self.sonars = [Injector(start_ms=start_ms) for _ in range(int(sonars))]
        self.fired: list[int] = []

    @property
    def isi_ticks(self) -> list[int]:
        return [s.isi_ticks for s in self.sonars]

    @property
    def spikes(self) -> int:
        return sum(s.spikes for s in self.sonars)

    def set_tof(self, tof_us, sonar: int = 0) -> None:
        if not 0 <= sonar < len(self.sonars):
            raise ValueError(f"sonar {sonar} outside 0..{len(self.sonars) - 1}")
        self.sonars[sonar].set_tof(tof_us)

    def tick(self, now_ms: int) -> bool:
        self.fired = [i for i, s in enumerate(self.sonars) if s.tick(now_ms)]
        return bool(self.fired)

    def passed(self, now_ms: int) -> None:
        for s in self.sonars:
            s.passed(now_ms)

    def fire_through(self, now_ms: int) -> list[int]:
        """Injector.fire_through for each sonar; returns the ticks at which
        any fired (in order, each once: tick() is True once per tick)."""
        fired = [r for r in (s.fire_through(now_ms) for s in self.sonars) if r]
        if len(fired) <= 1:
            return list(fired[0]) if fired else []
        return sorted(set().union(*fired))

    def next_spike_ms(self) -> int:
        return min(s.next_spike_ms() for s in self.sonars)

    def adopt_followed(self, per_sonar: list, fired_last: list[int] | None, prev_tick: int | None) -> None:
        """Injector.adopt_followed of each sonar ((last_ms, fired, tof_us)
        each), and `fired` as tick() left it at the last tick it ran
        (fired_last; None: no tick() ran)."""
        for s, (last, fired, tof) in zip(self.sonars, per_sonar):
            s.adopt_followed(last, fired, tof, prev_tick)
        if fired_last is not None:
            self.fired = list(fired_last)

    def schedule(self, now_ms: int) -> list[tuple[int, int]]:
        """Injector.schedule of each sonar."""
        return [s.schedule(now_ms) for s in self.sonars]
