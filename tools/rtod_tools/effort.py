"""How much of its randomized search a test runs (seeded loops, hypothesis).

`make test` runs a fixed share of each search: the first cases of every
seeded loop (the same cases every run: the loops are seeded, so a failure
still names its seed and case) and fewer hypothesis examples; that is the
suite's time budget (docs/ci.md). `RTOD_TEST_EFFORT=full` runs every search
at its full size, e.g. after a change to a C++ port of a Python model
(emu/kernel) or before a release:

    RTOD_TEST_EFFORT=full python -m pytest emu/tests/test_kernel_world.py
"""
from __future__ import annotations

import os

#: the share of a search `make test` runs
CI_SHARE = 0.25
LEVELS = ("ci", "full")


def level() -> str:
    """`ci` (the default) or `full` (RTOD_TEST_EFFORT)."""
    v = os.environ.get("RTOD_TEST_EFFORT", "") or "ci"
    if v not in LEVELS:
        raise ValueError(f"RTOD_TEST_EFFORT={v!r}: one of {', '.join(LEVELS)}")
    return v


def cases(n: int) -> int:
    """How many of a search's `n` cases run: all of them at `full`, else
    CI_SHARE of them (at least one)."""
    return n if level() == "full" else max(1, round(n * CI_SHARE))
