"""Synthetic distance profiles for the HC-SR04 (the original bench method).

A profile is a plain function ``fn(t_s) -> distance in cm | None`` (None:
nothing in range); ``ProfileSource(fn)`` turns it into an HC-SR04
``distance_source`` (``(t_ns) -> Echo | None``, incidence 0).

Conversions between distance and time of flight in these helpers use the
design's constant 58.83 us/cm (5883 us ~ 100 cm, c = 340 m/s), so a profile
written in ToF reproduces the paper's ToF values when the HC-SR04 model runs at
``temperature_c=14.0`` (c = 339.78 m/s); at the default 20 C the echo is 1 %
shorter, as the real module's would be in a warmer room.
"""
from __future__ import annotations

import bisect
import math
from typing import Callable, Iterable, Sequence

from .hcsr04 import Echo

__all__ = ["US_PER_CM", "cm_to_tof_us", "tof_us_to_cm", "ProfileSource", "constant", "steps",
           "tof_steps", "piecewise_linear", "linear", "tof_triangle", "e2_profile", "square"]

Profile = Callable[[float], "float | None"]

US_PER_CM = 58.83


def cm_to_tof_us(cm: float) -> float:
    return cm * US_PER_CM


def tof_us_to_cm(tof_us: float) -> float:
    return tof_us / US_PER_CM


class ProfileSource:
    """``distance_source`` for HcSr04 from a profile ``fn(t_s) -> cm | None``."""

    def __init__(self, fn: Profile):
        if not callable(fn):
            raise ValueError("ProfileSource needs a callable fn(t_s) -> cm | None")
        self.fn = fn

    def __call__(self, t_ns: int) -> Echo | None:
        cm = self.fn(t_ns / 1e9)
        if cm is None:
            return None
        return Echo(float(cm) / 100.0, 0.0)


def _check_cm(cm, what="distance"):
    if cm is None:
        return None
    v = float(cm)
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{what} must be a finite number of cm >= 0 or None, got {cm!r}")
    return v


def constant(cm: float | None) -> Profile:
    v = _check_cm(cm)
    return lambda t_s: v


def steps(points: Iterable[tuple[float, float | None]], before: float | None = None) -> Profile:
    """Piecewise constant: from each ``t_s`` on, the distance is ``cm`` (None:
    nothing in range, e.g. an object disappearing).  Before the first point:
    ``before``."""
    pts = sorted(((float(t), _check_cm(c)) for t, c in points), key=lambda p: p[0])
    if not pts:
        raise ValueError("steps needs at least one (t_s, cm) point")
    ts = [p[0] for p in pts]
    before = _check_cm(before)

    def fn(t_s: float):
        i = bisect.bisect_right(ts, t_s) - 1
        return before if i < 0 else pts[i][1]
    return fn


def tof_steps(points: Iterable[tuple[float, float | None]], before_us: float | None = None) -> Profile:
    """``steps`` with values given as ToF in us (58.83 us/cm)."""
    conv = lambda us: None if us is None else tof_us_to_cm(us)
    return steps([(t, conv(us)) for t, us in points], before=conv(before_us))


def piecewise_linear(points: Sequence[tuple[float, float]]) -> Profile:
    """Linear interpolation between ``(t_s, cm)`` points, held flat outside."""
    pts = sorted(((float(t), _check_cm(c)) for t, c in points), key=lambda p: p[0])
    if not pts or any(c is None for _, c in pts):
        raise ValueError("piecewise_linear needs (t_s, cm) points with numeric cm")
    ts = [p[0] for p in pts]

    def fn(t_s: float):
        if t_s <= ts[0]:
            return pts[0][1]
        if t_s >= ts[-1]:
            return pts[-1][1]
        i = bisect.bisect_right(ts, t_s) - 1
        (t0, c0), (t1, c1) = pts[i], pts[i + 1]
        return c0 if t1 == t0 else c0 + (c1 - c0) * (t_s - t0) / (t1 - t0)
    return fn


def linear(t0_s: float, cm0: float, t1_s: float, cm1: float) -> Profile:
    """Ramp from cm0 at t0_s to cm1 at t1_s, flat outside."""
    if t1_s < t0_s:
        raise ValueError(f"linear: t1_s ({t1_s}) before t0_s ({t0_s})")
    return piecewise_linear([(t0_s, cm0), (t1_s, cm1)])


def tof_triangle(lo_us: float = 60.0, hi_us: float = 3000.0, up_s: float = 30.0,
                 down_s: float | None = None, start_s: float = 0.0, repeat: bool = False) -> Profile:
    """ToF rising linearly lo_us -> hi_us over up_s, then back over down_s
    (default up_s); held at lo_us before start_s, and after the end unless
    ``repeat``.  Returned in cm (58.83 us/cm)."""
    down_s = up_s if down_s is None else down_s
    if up_s <= 0 or down_s <= 0:
        raise ValueError("tof_triangle: up_s and down_s must be > 0")
    if lo_us < 0 or hi_us < 0:
        raise ValueError("tof_triangle: ToF values must be >= 0")
    period = up_s + down_s

    def fn(t_s: float):
        x = t_s - start_s
        if x < 0:
            return tof_us_to_cm(lo_us)
        if x >= period:
            if not repeat:
                return tof_us_to_cm(lo_us)
            x = math.fmod(x, period)
        us = lo_us + (hi_us - lo_us) * (x / up_s if x < up_s else 1 - (x - up_s) / down_s)
        return tof_us_to_cm(us)
    return fn


def e2_profile(lo_us: float = 60.0, hi_us: float = 3000.0, up_s: float = 30.0,
               down_s: float | None = None,
               jumps: Sequence[tuple[float, float]] = ((3000.0, 5.0), (60.0, 5.0),
                                                       (1500.0, 5.0), (300.0, 5.0)),
               start_s: float = 0.0) -> Profile:
    """Experiment E2: ToF ramp lo -> hi -> lo, then abrupt jumps, each
    ``(tof_us, hold_s)``; the last value is held.  In cm (58.83 us/cm)."""
    down_s = up_s if down_s is None else down_s
    tri = tof_triangle(lo_us, hi_us, up_s, down_s, start_s)
    t = start_s + up_s + down_s
    pts = []
    for us, hold in jumps:
        if hold <= 0:
            raise ValueError("e2_profile: jump hold times must be > 0")
        pts.append((t, us))
        t += hold
    if not pts:
        return tri
    jump_fn = tof_steps(pts)
    t_end_ramp = start_s + up_s + down_s
    return lambda t_s: tri(t_s) if t_s < t_end_ramp else jump_fn(t_s)


def square(cm: float, on_s: float, off_s: float, start_s: float = 0.0,
           cycles: int | None = None) -> Profile:
    """An object at ``cm`` appearing for on_s and disappearing (None) for
    off_s, from start_s, ``cycles`` times (None: forever).  Experiment E3."""
    v = _check_cm(cm)
    if on_s <= 0 or off_s < 0:
        raise ValueError("square: on_s must be > 0 and off_s >= 0")
    period = on_s + off_s

    def fn(t_s: float):
        x = t_s - start_s
        if x < 0:
            return None
        k = int(x // period)
        if cycles is not None and k >= cycles:
            return None
        return v if (x - k * period) < on_s else None
    return fn
