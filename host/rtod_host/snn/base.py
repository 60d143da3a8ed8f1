"""The one interface every SNN backend implements.

Tick semantics (spynnaker-if-curr-exp.md): during host tick T the runner calls
`inject()` for each injector spike of tick T, then `step()`, which computes
tick T and returns the output spikes stamped T. An injected spike crosses the
1-tick synapse delay, so it first acts on the neuron in the update of tick
T + delay.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class Recording:
    """What a backend recorded, one row per tick (neo-like, plain arrays).

    times_ms: tick stamps (int) of the v / gsyn rows;
    v: membrane potential in mV *before* each tick's update;
    gsyn_exc: excitatory synaptic current in nA *after* each tick's input;
    spikes_ms: output spike stamps (int ms), in order;
    input_spikes_ms: the ticks at which the injector fired.
    """

    times_ms: np.ndarray
    v: np.ndarray
    gsyn_exc: np.ndarray
    spikes_ms: np.ndarray
    input_spikes_ms: np.ndarray

    def to_neo(self, dt_ms: float = 1.0, name: str = "output"):
        """The recording as a neo Block laid out like PyNN's
        `population.get_data()`: one Segment with AnalogSignals "v" (mV) and
        "gsyn_exc" (nA, one channel each) and the output SpikeTrain, plus the
        injector's spikes as a second SpikeTrain annotated source="injector".
        Needs neo (installed with PyNN)."""
        import neo
        import quantities as pq

        t_stop = (float(self.times_ms[-1]) + dt_ms) if len(self.times_ms) else 0.0
        t_stop = max([t_stop] + [float(x) + dt_ms for x in self.spikes_ms] +
                     [float(x) + dt_ms for x in self.input_spikes_ms])
        t0 = float(self.times_ms[0]) if len(self.times_ms) else 0.0
        seg = neo.Segment(name=name)
        if len(self.times_ms):
            for sig_name, data, unit in (("v", self.v, pq.mV), ("gsyn_exc", self.gsyn_exc, pq.nA)):
                seg.analogsignals.append(neo.AnalogSignal(
                    np.asarray(data, dtype=float).reshape(-1, 1), units=unit, t_start=t0 * pq.ms,
                    sampling_period=dt_ms * pq.ms, name=sig_name))
        seg.spiketrains.append(neo.SpikeTrain(np.asarray(self.spikes_ms, dtype=float) * pq.ms,
                                              t_stop=t_stop * pq.ms, t_start=0 * pq.ms, source="output"))
        seg.spiketrains.append(neo.SpikeTrain(np.asarray(self.input_spikes_ms, dtype=float) * pq.ms,
                                              t_stop=t_stop * pq.ms, t_start=0 * pq.ms, source="injector"))
        block = neo.Block(name=name)
        block.segments.append(seg)
        return block


class Backend(Protocol):
    name: str

    @property
    def t_ms(self) -> int:
        """Index of the next tick to compute (ticks completed so far)."""

    def inject(self) -> None:
        """One injector spike during the current tick."""

    def step(self) -> list[int]:
        """Compute the current tick; return ids of output neurons that spiked."""

    def recording(self) -> Recording: ...

    def close(self) -> None: ...
