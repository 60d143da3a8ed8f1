"""argparse value types that reject what would crash or hang a command
later (nan, inf, 1e308 s, a negative duration) with argparse's own one-line
error (exit 2, no traceback)."""
from __future__ import annotations

import argparse
import math

# longest virtual run a command accepts: a week, as a scenario's duration_s
MAX_SECONDS = 7 * 86400.0


def bounded_float(lo: float, hi: float, lo_open: bool = False, what: str = "a number"):
    """A float in [lo, hi] (lo excluded with lo_open), finite."""
    def parse(s: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {s!r}") from None
        if not math.isfinite(v) or (v <= lo if lo_open else v < lo) or v > hi:
            raise argparse.ArgumentTypeError(
                f"expected {what} {'>' if lo_open else '>='} {lo:g} and <= {hi:g}, got {s!r}")
        return v
    return parse


seconds = bounded_float(0.0, MAX_SECONDS, lo_open=True, what="seconds")
nonneg_us = bounded_float(0.0, 3600e6, what="microseconds")
