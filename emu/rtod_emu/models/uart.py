"""UART link model: one direction of a serial line between two boards.

Pure unit: it takes the bytes the sending board's core timed (each with the
instant its stop bit ends, integer ns of virtual time) and returns the bytes the
receiving board sees, also timed at the end of their stop bit, ready for
``uart_inject``.  Buffers and the 10 bit-times per byte are the cores' job; the
channel adds what the wire does:

* seeded faults: a byte dropped (``drop_prob``) or one random bit of it flipped
  (``flip_prob``);
* a baud mismatch beyond ``baud_tolerance`` (2 %): the receiver samples the
  sender's waveform at its own bit rate, exactly like a real 8N1 receiver
  (start-bit detection on a falling edge, samples in the middle of each of its
  own bit cells, stop-bit check).  The result is deterministic garbage; every
  character whose stop bit samples LOW counts as a framing error;
* a receiver that has not called ``begin`` (``dst_baud == 0``): bytes lost,
  counted.

One ``UartChannel`` per direction (e.g. ``romeo->huzzah`` and ``huzzah->romeo``).

A bit-timed UART on plain pins (the ROMEO's SoftwareSerial,
emu/core/libraries/SoftwareSerial) meets the channel through two codecs:
``frame_edges`` turns timed bytes into the RX pin's edges (``Board.drive_pin``)
and ``pin_frames`` turns the TX pin's level events back into timed bytes.
"""
from __future__ import annotations

import bisect
import math
import random
from dataclasses import dataclass
from typing import Callable, Iterable

from ._util import check_nonneg, check_prob

__all__ = ["UartChannel", "UartCounters", "frame_edges", "pin_frames"]

_NS = 1_000_000_000


@dataclass
class UartCounters:
    bytes: int = 0              # bytes offered by the sender
    delivered: int = 0          # characters handed to the receiver
    dropped: int = 0            # lost by the drop fault
    flipped: int = 0            # delivered with one bit flipped
    framing_errors: int = 0     # characters whose stop bit sampled LOW (baud mismatch)
    baud_mismatch: int = 0      # bytes sent while the two bauds disagreed
    lost_no_receiver: int = 0   # bytes sent while the receiver had no baud (no begin)
    cut: int = 0                # lost while the wire was cut (the kernel's uart_cut events; never here)


class UartChannel:
    """One direction of a UART line.

    Parameters
    ----------
    name: label for traces and error messages.
    drop_prob: probability that a received character is lost.
    flip_prob: probability that one (uniformly chosen) bit of a character flips.
    seed: seed of this channel's private ``random.Random``.
    baud_tolerance: relative baud difference the receiver still decodes
        perfectly (2 %: an 8N1 frame's last sample drifts 9.5 x 2 % = 0.19 bit).
    tap: optional ``callable(t_ns, byte)`` called for each delivered character.
    """

    def __init__(self, name: str = "uart", drop_prob: float = 0.0, flip_prob: float = 0.0,
                 seed: int = 0, baud_tolerance: float = 0.02,
                 tap: Callable[[int, int], None] | None = None):
        self.name = name
        self.drop_prob = check_prob(f"{name}: drop_prob", drop_prob)
        self.flip_prob = check_prob(f"{name}: flip_prob", flip_prob)
        self.baud_tolerance = check_prob(f"{name}: baud_tolerance", baud_tolerance)
        self.seed = seed
        self._rng = random.Random(seed)
        self.tap = tap
        self.counters = UartCounters()
        # mismatched-baud waveform state: frames (start_ns, bit_ns, bits) not yet
        # fully sampled by the receiver, and where the receiver hunts from.
        self._frames: list[tuple[float, float, tuple[int, ...]]] = []
        self._starts: list[float] = []
        self._search_from = -math.inf

    # ------------------------------------------------------------------ API
    def mismatched(self, src_baud: int, dst_baud: int) -> bool:
        """True when a receiver at ``dst_baud`` cannot decode ``src_baud``."""
        if dst_baud <= 0 or src_baud <= 0:
            return False
        return abs(src_baud - dst_baud) > self.baud_tolerance * dst_baud

    def carry(self, tx: Iterable[tuple[int, int]], src_baud: int, dst_baud: int,
              now_ns: int | None = None) -> list[tuple[int, int]]:
        """Carry the sender's timed bytes; return what the receiver gets.

        ``tx``: ``[(t_ns, byte), ...]`` in time order, ``t_ns`` = end of stop bit.
        ``src_baud`` / ``dst_baud``: the two ports' configured rates (0 = no
        ``begin`` yet).  ``now_ns`` (optional, mismatch case only): the sender's
        clock; lets the channel finish receiver characters that ran into idle
        line after the last byte (otherwise they wait for the next call).
        """
        tx = [(int(t), int(b) & 0xFF) for t, b in tx]
        for i in range(1, len(tx)):
            if tx[i][0] < tx[i - 1][0]:
                raise ValueError(f"{self.name}: tx bytes must be in time order")
        check_nonneg(f"{self.name}: src_baud", src_baud)
        check_nonneg(f"{self.name}: dst_baud", dst_baud)
        self.counters.bytes += len(tx)
        if dst_baud <= 0:
            self.counters.lost_no_receiver += len(tx)
            self._reset_waveform()
            return []
        if src_baud <= 0:
            # a core always knows its own baud when it sends; treat as lost
            self.counters.lost_no_receiver += len(tx)
            return []

        if not self.mismatched(src_baud, dst_baud):
            received: list[tuple[int, int, bool]] = []
            if self._frames:  # leftovers of an earlier mismatch: line idle after them
                received += self._receive(dst_baud, math.inf)
                self._reset_waveform()
            received += [(t, b, False) for t, b in tx]
        else:
            self.counters.baud_mismatch += len(tx)
            bit_ns = _NS / src_baud
            for t, b in tx:
                start = t - 10 * bit_ns
                bits = (0,) + tuple((b >> i) & 1 for i in range(8)) + (1,)
                self._frames.append((start, bit_ns, bits))
                self._starts.append(start)
            known = self._frames[-1][0] + 10 * self._frames[-1][1] if self._frames else -math.inf
            if now_ns is not None:
                # any byte not reported yet ends after now, so starts after now - 10 bits
                known = max(known, now_ns - 10 * bit_ns)
            received = self._receive(dst_baud, known)
        return self._apply_faults(received)

    def reset_counters(self) -> None:
        self.counters = UartCounters()

    # ------------------------------------------------------------ internals
    def _apply_faults(self, received):
        out = []
        c = self.counters
        for t, b, fe in received:
            if fe:
                c.framing_errors += 1
            r_drop = self._rng.random()
            r_flip = self._rng.random()
            bit = self._rng.randrange(8)
            if r_drop < self.drop_prob:
                c.dropped += 1
                continue
            if r_flip < self.flip_prob:
                b ^= 1 << bit
                c.flipped += 1
            c.delivered += 1
            out.append((t, b))
            if self.tap is not None:
                self.tap(t, b)
        return out

    def _reset_waveform(self):
        self._frames.clear()
        self._starts.clear()
        self._search_from = -math.inf

    def _level(self, t: float) -> int:
        i = bisect.bisect_right(self._starts, t) - 1
        if i < 0:
            return 1
        start, bit_ns, bits = self._frames[i]
        k = int((t - start) // bit_ns)
        return bits[k] if 0 <= k < 10 else 1

    def _next_fall(self, t: float) -> float | None:
        """First HIGH->LOW transition at or after ``t``."""
        i = max(0, bisect.bisect_right(self._starts, t) - 1)
        for start, bit_ns, bits in self._frames[i:]:
            prev = 1
            for k in range(10):
                edge = start + k * bit_ns
                if prev == 1 and bits[k] == 0 and edge >= t:
                    return edge
                prev = bits[k]
        return None

    def _receive(self, dst_baud: int, known_until: float) -> list[tuple[int, int, bool]]:
        """Run an 8N1 receiver at ``dst_baud`` over the stored waveform."""
        bd = _NS / dst_baud
        out = []
        while True:
            s = self._search_from
            ts = s if (s > -math.inf and self._level(s) == 0) else self._next_fall(s)
            if ts is None or ts + 9.5 * bd > known_until:
                break
            if self._level(ts + 0.5 * bd) != 0:      # glitch, not a start bit
                self._search_from = ts + 0.5 * bd
                continue
            byte = 0
            for i in range(8):
                byte |= self._level(ts + (i + 1.5) * bd) << i
            stop_ok = self._level(ts + 9.5 * bd) == 1
            out.append((int(round(ts + 10 * bd)), byte, not stop_ok))
            self._search_from = ts + 9.5 * bd
        # forget frames the receiver is done with
        keep = 0
        while keep < len(self._frames) and \
                self._frames[keep][0] + 10 * self._frames[keep][1] <= self._search_from:
            keep += 1
        if keep:
            del self._frames[:keep]
            del self._starts[:keep]
        return out


def _bit_ns(baud: int) -> int:
    if baud <= 0:
        raise ValueError(f"baud must be > 0, got {baud}")
    return (_NS + baud // 2) // baud


def frame_edges(items: Iterable[tuple[int, int]], baud: int, inverse: bool = False) -> list[tuple[int, int]]:
    """8N1 frames as line edges: ``items`` = ``[(t_ns, byte), ...]`` in time
    order, ``t_ns`` = end of the stop bit (as ``UartChannel.carry`` gives
    them); returns ``[(t_ns, level), ...]``, only the level changes, the line
    idle (HIGH, or LOW with ``inverse``) between frames."""
    bit = _bit_ns(baud)
    inv = 1 if inverse else 0
    out: list[tuple[int, int]] = []
    line = 1
    last_end = -1
    for t, b in items:
        start = int(t) - 10 * bit
        if start < last_end:
            raise ValueError(f"frame_edges: the frame ending at {t} ns overlaps the one before")
        last_end = int(t)
        bits = (0,) + tuple((int(b) >> i) & 1 for i in range(8)) + (1,)
        for k, v in enumerate(bits):
            if v != line:
                out.append((start + k * bit, v ^ inv))
                line = v
    return out


def pin_frames(events: Iterable[tuple[int, int]], baud: int, inverse: bool = False,
               initial: int | None = None) -> list[tuple[int, int, bool]]:
    """Decode a line's level changes ``[(t_ns, level), ...]`` (a TX pin's
    pin events of kind 0) as an 8N1 receiver at ``baud``: a start bit on each
    idle->active edge, data bits sampled mid-cell, the stop bit checked.
    Returns ``[(t_ns, byte, framing_error), ...]`` with ``t_ns`` = end of the
    stop bit; a frame whose stop-bit sample lies past the last event is left
    out (not complete yet). ``initial``: the line's level before the first
    event (default idle)."""
    bit = _bit_ns(baud)
    inv = 1 if inverse else 0
    ev = [(int(t), (int(v) ^ inv) & 1) for t, v in events]
    times = [t for t, _ in ev]
    line0 = 1 if initial is None else (int(initial) ^ inv) & 1

    def level(t: float) -> int:
        i = bisect.bisect_right(times, t) - 1
        return ev[i][1] if i >= 0 else line0

    out: list[tuple[int, int, bool]] = []
    busy_until = -math.inf
    prev = line0
    for t, v in ev:
        if prev == 1 and v == 0 and t >= busy_until:
            if times and t + 9.5 * bit > times[-1] and level(t + 9.5 * bit) == 0:
                break   # the stop bit is not known yet
            byte = 0
            for i in range(8):
                byte |= level(t + (i + 1.5) * bit) << i
            stop_ok = level(t + 9.5 * bit) == 1
            out.append((t + 10 * bit, byte, not stop_ok))
            busy_until = t + 9.5 * bit
        prev = v
    return out
