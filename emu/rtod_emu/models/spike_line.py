"""Wired spike line: HUZZAH32 output pin -> Romeo external-interrupt pin.

Pure unit: edges the source board drove (``(t_ns, level)``) go in, the edges to
drive onto the receiver's input pin come out, at the same instants.  A pulse
(rise..fall) shorter than ``min_pulse_ns`` is lost: the ATmega328P's INT0/INT1
edge detector samples the pin on the I/O clock, so a level must last across a
clock edge to be seen; the rig requires two cycles of 16 MHz (125 ns) (rig
choice: the datasheet guarantees detection of pulses longer than one clock
period for edge modes, two cycles adds the synchroniser's margin).

Because the fall of a rise may come in a later call, a rise whose width is not
known yet is *held*: it is released (at its own time) as soon as the fall
arrives and the pulse is long enough, or as soon as the source's clock shows the
line has been HIGH for ``min_pulse_ns``.  While a rise is held the receiver must
not be run past it: ``horizon_ns(src_now_ns)`` tells how far it may go.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

from ._util import check_nonneg

__all__ = ["SpikeLine", "SpikeLineCounters"]


@dataclass
class SpikeLineCounters:
    pulses: int = 0       # valid pulses (rise delivered)
    lost_short: int = 0   # pulses shorter than min_pulse_ns, neither edge delivered
    held: int = 0         # rises delivered after having been held across a call
    edges_in: int = 0     # level changes seen from the source
    redundant: int = 0    # "edges" that did not change the level (ignored)


class SpikeLine:
    def __init__(self, min_pulse_ns: int = 125, name: str = "spike_line"):
        self.name = name
        self.min_pulse_ns = check_nonneg(f"{name}: min_pulse_ns", min_pulse_ns, integer=True)
        self.counters = SpikeLineCounters()
        self._src_level = 0          # last level the source drove
        self._out_level = 0          # last level delivered to the receiver
        self._pending_rise: int | None = None   # rise not yet decided
        self._pending_was_held = False
        self._last_t = None

    @property
    def level(self) -> int:
        """Level currently delivered to the receiver (LOW at start)."""
        return self._out_level

    @property
    def pending_rise_ns(self) -> int | None:
        return self._pending_rise

    def horizon_ns(self, src_now_ns: int) -> int:
        """Latest instant up to which the receiver's input is final.

        ``src_now_ns`` when nothing is held, else the held rise's time (the
        receiver must not run past it before the rise is decided)."""
        if self._pending_rise is not None:
            return min(src_now_ns, self._pending_rise)
        return src_now_ns

    def carry(self, edges: Iterable[tuple[int, int]], src_now_ns: int) -> list[tuple[int, int]]:
        """Edges the source drove up to ``src_now_ns`` -> edges for the receiver."""
        out: list[tuple[int, int]] = []
        c = self.counters
        for t, level in edges:
            t = int(t)
            level = 1 if level else 0
            if self._last_t is not None and t < self._last_t:
                raise ValueError(f"{self.name}: edges must be in time order ({t} < {self._last_t})")
            self._last_t = t
            if level == self._src_level:
                c.redundant += 1
                continue
            c.edges_in += 1
            self._src_level = level
            if level == 1:
                self._pending_rise = t
                self._pending_was_held = False
                continue
            # fall
            if self._pending_rise is not None:
                rise = self._pending_rise
                self._pending_rise = None
                if t - rise < self.min_pulse_ns:
                    c.lost_short += 1
                    self._pending_was_held = False
                    continue
                self._release(rise, out)
            if self._out_level == 1:
                out.append((t, 0))
                self._out_level = 0
        if self._pending_rise is not None:
            if src_now_ns >= self._pending_rise + self.min_pulse_ns:
                rise = self._pending_rise
                self._pending_rise = None
                self._release(rise, out)
            else:
                self._pending_was_held = True
        return out

    def _release(self, rise: int, out: list) -> None:
        self.counters.pulses += 1
        if self._pending_was_held:
            self.counters.held += 1
            self._pending_was_held = False
        out.append((rise, 1))
        self._out_level = 1
