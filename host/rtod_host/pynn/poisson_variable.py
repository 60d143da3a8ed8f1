"""sPyNNaker's extra_models.SpikeSourcePoissonVariable: a Poisson source
whose rate follows a schedule per neuron - rates[i][k] from starts[i][k] for
durations[i][k] ms (without durations, until the next start or for ever).

On the chip (spike_source_poisson.c) each neuron holds a list of rate
regimes and loads the next at its start; a regime's rate is 0 outside
[start, start + duration). Here the same: at every tick the rate of neuron i
is that of its latest regime that has started, if that one has not ended.
Times become ticks as for SpikeSourcePoisson (rint(t / dt)); the random
stream is numpy's, as for SpikeSourcePoisson (docs/snn.md)."""
from __future__ import annotations

import numpy as np
from pyNN.standardmodels import StandardCellType, build_translations

from . import engine as E

class SpikeSourcePoissonVariable(StandardCellType):
    """sPyNNaker's variable-rate Poisson source:
    SpikeSourcePoissonVariable(rates, starts, durations=None) with one list
    per neuron (or one list for all). Its schedule is fixed at construction,
    as on sPyNNaker (the parameters are not settable)."""

    default_parameters: dict = {}
    default_initial_values: dict = {}
    recordable = ["spikes"]
    injectable = False
    receptor_types = ()
    units: dict = {}
    translations = build_translations()

    def __init__(self, rates, starts, durations=None):
        super().__init__()
        self.rates, self.starts, self.durations = rates, starts, durations

    def schedule(self, n: int, label: str):
        """Per neuron a list of (rate Hz, start ms, duration ms or None)."""

        def per_neuron(value, name):
            if value is None:
                return [None] * n
            lists = [np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in value]
            nested = len(lists) > 0 and all(np.ndim(v) >= 1 for v in value)
            if not nested:  # one flat list for every neuron
                lists = [np.atleast_1d(np.asarray(value, dtype=np.float64))] * n
            if len(lists) != n:
                raise ValueError(f"population {label!r}: SpikeSourcePoissonVariable {name} has {len(lists)} lists "
                                 f"for {n} neurons")
            return lists

        rates, starts, durs = (per_neuron(self.rates, "rates"), per_neuron(self.starts, "starts"),
                               per_neuron(self.durations, "durations"))
        out = []
        for i in range(n):
            r, s, d = rates[i], starts[i], durs[i]
            if len(s) != len(r) or (d is not None and len(d) != len(r)):
                raise ValueError(f"population {label!r}: neuron {i}: rates, starts and durations must be as long")
            if (r < 0).any() or (s < 0).any() or (d is not None and (d < 0).any()) or not np.isfinite(r).all():
                raise ValueError(f"population {label!r}: neuron {i}: rates, starts and durations must be >= 0")
            if (np.diff(s) < 0).any():
                raise ValueError(f"population {label!r}: neuron {i}: starts must be in increasing order")
            out.append([(float(r[k]), float(s[k]), None if d is None else float(d[k])) for k in range(len(r))])
        return out


class VariablePoissonGroup(E.PoissonGroup):
    """PoissonGroup whose per-neuron rates change at the ticks of a schedule."""

    def set_schedule(self, schedule) -> None:
        self._discard_block()
        self.start = np.zeros(self.n, dtype=np.int64)
        self.stop = np.full(self.n, np.iinfo(np.int64).max, dtype=np.int64)
        self.uniform_window = True
        self._window = (0, int(self.stop[0]))
        # (start tick, end tick or None, lam) per neuron, in start order
        self._regimes = [[(int(np.rint(s / self.dt)), None if d is None else int(np.rint((s + d) / self.dt)),
                           rate * self.dt / 1000.0) for rate, s, d in regs] for regs in schedule]
        self._changes = frozenset(t for regs in self._regimes for s, e, _ in regs for t in (s, e) if t is not None)
        self._next_tick = None  # the rates are those of the tick before this one
        self.lam = np.zeros(self.n)

    def _rates_at(self, tick: int) -> np.ndarray:
        lam = np.zeros(self.n)
        for i, regs in enumerate(self._regimes):
            for s, e, value in reversed(regs):
                if s <= tick:
                    lam[i] = value if e is None or tick < e else 0.0
                    break
        return lam

    def emit(self, tick: int):
        if self._next_tick != tick or tick in self._changes:
            lam = self._rates_at(tick)
            if not np.array_equal(lam, self.lam):
                self._discard_block()
                self.lam = lam
        self._next_tick = tick + 1
        return super().emit(tick)

    def reset(self) -> None:
        super().reset()
        self._next_tick = None
        self.lam = np.zeros(self.n)
