"""A small stderr progress bar for long runs (off when stderr is not wanted)."""
from __future__ import annotations

import sys
import time


class Progress:
    """Shows `label [#####.....] 12.3/120.0 s sim, 45x real time` on stderr,
    only once the run has lasted `after_s` of wall time."""

    def __init__(self, label: str, enabled: bool = True, after_s: float = 1.0, stream=None,
                 unit: str = "s sim"):
        self.label = label
        self.stream = stream or sys.stderr
        # a bar only makes sense on a terminal; logs get no \r clutter
        self.enabled = enabled and getattr(self.stream, "isatty", lambda: False)()
        self.after_s = after_s
        self.unit = unit
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, done: float, total: float) -> None:
        if not self.enabled:
            return
        wall = time.perf_counter() - self.t0
        if wall < self.after_s and done < total:
            return
        width = 30
        frac = 0.0 if total <= 0 else min(1.0, done / total)
        bar = "#" * int(frac * width) + "." * (width - int(frac * width))
        if self.unit == "s sim":
            speed = f", {done / wall:.0f}x real time" if wall > 0 else ""
            self.stream.write(f"\r{self.label} [{bar}] {done:.1f}/{total:.1f} s sim{speed}")
        else:
            self.stream.write(f"\r{self.label} [{bar}] {done:g}/{total:g} {self.unit}")
        self.shown = True
        if done >= total:
            self.close()

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False
