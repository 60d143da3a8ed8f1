"""HC-SR04 ultrasonic ranging module.

Pure unit: the TRIG edges the Romeo drove go in, the ECHO edges to drive onto
its ECHO pin come out (possibly in the future of the current quantum: a whole
measurement is decided at the trigger's fall, so the scheduler can queue both
ECHO edges at once).

Timing of one measurement (trigger fall at t0):
* ECHO rises at t0 + ``echo_delay_us`` (460 us, rig choice: the 8-cycle 40 kHz
  burst lasts 200 us and the module's MCU adds its own set-up time; the real
  figure varies between makers and is not in the datasheet);
* ECHO stays HIGH for the round trip 2 d / c, c = 331.3 + 0.606 T m/s (dry air).
  The design's constant 58.83 us/cm corresponds to c = 340 m/s (T ~ 14 C); the
  default 20 C gives c = 343.42 m/s, 58.24 us/cm;
* no object, or an object nearer than ``min_range_m`` / farther than
  ``max_range_m``: ECHO HIGH for ``no_echo_ns`` (38 ms), as the module times out.

The distance is read from ``distance_source(t_ns)`` at the instant the burst
leaves (ECHO rise).  It returns ``Echo(distance_m, incidence_deg)`` (a bare
number is taken as metres) or ``None`` (nothing in range).  Optional seeded
Gaussian noise on the round trip (``noise_std_us``).
"""
from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Callable, Iterable, NamedTuple

from ._util import check_nonneg

__all__ = ["HcSr04", "HcSr04Counters", "Echo", "speed_of_sound", "Ping"]


class Echo(NamedTuple):
    distance_m: float
    incidence_deg: float = 0.0


class Ping(NamedTuple):
    """One accepted measurement (for traces): trigger fall, echo edges, distance (m) or None."""
    trig_fall_ns: int
    echo_rise_ns: int
    echo_fall_ns: int
    distance_m: float | None


def speed_of_sound(temperature_c: float) -> float:
    """m/s in dry air (linear approximation, good to 0.1 % over -20..40 C)."""
    return 331.3 + 0.606 * temperature_c


@dataclass
class HcSr04Counters:
    pings: int = 0                  # valid triggers (measurements started)
    echoes: int = 0                 # measurements with an object in range
    no_echo: int = 0                # measurements that timed out (38 ms)
    ignored_short_trigger: int = 0  # TRIG HIGH shorter than min_trigger_us
    ignored_busy: int = 0           # trigger while a measurement/echo was in progress


class HcSr04:
    def __init__(self, distance_source: Callable[[int], Echo | float | None],
                 temperature_c: float = 20.0, noise_std_us: float = 0.0,
                 echo_delay_us: float = 460.0, no_echo_ns: int = 38_000_000,
                 min_range_m: float = 0.02, max_range_m: float = 4.0,
                 min_trigger_us: float = 10.0, seed: int = 0,
                 tap: Callable[[Ping], None] | None = None, name: str = "hcsr04"):
        if not callable(distance_source):
            raise ValueError(f"{name}: distance_source must be callable (t_ns) -> Echo | None")
        self.name = name
        self.distance_source = distance_source
        self.temperature_c = float(temperature_c)
        if not (-60.0 <= self.temperature_c <= 80.0):
            raise ValueError(f"{name}: temperature_c {temperature_c} outside -60..80 C")
        self.noise_std_us = check_nonneg(f"{name}: noise_std_us", noise_std_us)
        self.echo_delay_ns = int(round(check_nonneg(f"{name}: echo_delay_us", echo_delay_us) * 1000))
        self.no_echo_ns = check_nonneg(f"{name}: no_echo_ns", no_echo_ns, integer=True)
        self.min_range_m = check_nonneg(f"{name}: min_range_m", min_range_m)
        self.max_range_m = check_nonneg(f"{name}: max_range_m", max_range_m)
        if self.max_range_m <= self.min_range_m:
            raise ValueError(f"{name}: max_range_m ({max_range_m}) must exceed min_range_m ({min_range_m})")
        self.min_trigger_ns = int(round(check_nonneg(f"{name}: min_trigger_us", min_trigger_us) * 1000))
        self.seed = seed
        self._rng = random.Random(seed)
        self.tap = tap
        self.counters = HcSr04Counters()
        self._trig_level = 0
        self._trig_rise: int | None = None
        self._busy_until = -1          # echo fall of the current measurement
        self.last_ping: Ping | None = None

    @property
    def speed_mps(self) -> float:
        return speed_of_sound(self.temperature_c)

    def round_trip_ns(self, distance_m: float) -> int:
        """Echo width for an object at ``distance_m`` (no noise), integer ns."""
        return int(round(2.0 * distance_m / self.speed_mps * 1e9))

    def busy(self, t_ns: int) -> bool:
        return t_ns < self._busy_until

    def on_trig_edges(self, edges: Iterable[tuple[int, int]]) -> list[tuple[int, int]]:
        out: list[tuple[int, int]] = []
        c = self.counters
        for t, level in edges:
            t = int(t)
            level = 1 if level else 0
            if level == self._trig_level:
                continue
            self._trig_level = level
            if level == 1:
                self._trig_rise = t
                continue
            rise, self._trig_rise = self._trig_rise, None
            if rise is None or t - rise < self.min_trigger_ns:
                c.ignored_short_trigger += 1
                continue
            if t < self._busy_until:
                c.ignored_busy += 1
                continue
            out += self._measure(t)
        return out

    def _measure(self, t0: int) -> list[tuple[int, int]]:
        c = self.counters
        c.pings += 1
        t_rise = t0 + self.echo_delay_ns
        e = self.distance_source(t_rise)
        d = None
        if e is not None:
            d = float(e) if isinstance(e, (int, float)) else float(e.distance_m)
        if d is None or not (self.min_range_m <= d <= self.max_range_m):
            c.no_echo += 1
            width = self.no_echo_ns
            d = None
        else:
            c.echoes += 1
            width = 2.0 * d / self.speed_mps * 1e9
            if self.noise_std_us > 0:
                width += self._rng.gauss(0.0, self.noise_std_us) * 1000.0
            width = max(1, int(round(width)))
        t_fall = t_rise + width
        self._busy_until = t_fall
        self.last_ping = Ping(t0, t_rise, t_fall, d)
        if self.tap is not None:
            self.tap(self.last_ping)
        return [(t_rise, 1), (t_fall, 0)]
