"""Small validation helpers shared by the models (pure, no state)."""
from __future__ import annotations

import math


def check_prob(name: str, value: float) -> float:
    """A probability in [0, 1]; ValueError otherwise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in [0, 1], got {value!r}") from None
    if not (0.0 <= v <= 1.0) or math.isnan(v):
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")
    return v


def check_nonneg(name: str, value, integer: bool = False):
    """A finite number >= 0 (an int when `integer`); ValueError otherwise."""
    if integer:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        if value < 0:
            raise ValueError(f"{name} must be >= 0, got {value!r}")
        return value
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number >= 0, got {value!r}") from None
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


def check_pos(name: str, value) -> float:
    """A finite number > 0; ValueError otherwise."""
    v = check_nonneg(name, value)
    if v <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v
