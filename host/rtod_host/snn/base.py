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
