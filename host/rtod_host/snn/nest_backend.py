"""Backend `nest`: the same network through pyNN.nest (NEST's iaf_psc_exp).

Facts it designs around (spynnaker-if-curr-exp.md):
- setup(timestep=1.0, min_delay=1.0, spike_precision="on_grid") (else NEST
  rejects tau_refrac = 0);
- stepped use (run(dt) per tick, updating the SpikeSourceArray) silently drops
  a new spike time earlier than now + 3 ms, so live injection needs NEST to
  run LAG_TICKS = 3 ticks *behind* the host: a spike injected during host
  tick T is given to NEST as source time T + 3 in NEST's clock, which is host
  tick T in host coordinates, and PyNN has then only simulated up to host
  tick T - 3. PyNN runs the NEST kernel one min_delay (1 ms) past its own
  clock, so the spike recorder already holds one tick more. Consequence:
  `step()` during host tick T returns the output spikes of host tick T - 2
  (OUTPUT_LAG_TICKS; they are stamped T - 2 in the recording): the nest
  backend answers 2 ticks late. `recording()` (and `finish()`) run NEST the last 3 ticks, so recorded
  data covers every host tick. `run_train` sets the whole train before one
  run and has no lag;
- `spike_buffer_shrink_limit = 0` keeps the per-step cost flat;
- FromListConnector([(0, 0)]) (OneToOneConnector fails with numpy >= 2.1).

Stamps: NEST stamps a spike with the end of the step in which V crossed
threshold and records V at grid times; in NEST a source spike at s (delay 1)
first changes V at s + 2. So NEST's step ending at X is the tick X - 1 of
sPyNNaker's convention (the tick whose update produced the value): output
stamps are reported as NEST time - 1 ms, recorded v at NEST time X is the v
"before the update of tick X" as in sPyNNaker, gsyn_exc at NEST time X is the
not recorded (PyNN's NEST IF_curr_exp offers only v and spikes; the
Recording holds NaN there).
Differences from sPyNNaker that remain (docs/snn.md): NEST integrates the
synaptic current's decay within the step exactly and has no (tau/dt)(1 - e^-dt/tau)
= 0.9063 input scaling, it computes in float64, and its spike handling differs
by the tick shift above.
"""
from __future__ import annotations

import os
import warnings
from typing import Iterable

import numpy as np

from .base import Recording
from .network import NetworkSpec

LAG_TICKS = 3  # input: NEST (PyNN clock) runs this far behind the host
OUTPUT_LAG_TICKS = LAG_TICKS - 1  # step() of tick T reports tick T - 2


class NestUnavailable(RuntimeError):
    pass


def _import_nest():
    # NEST prints its banner on stdout at import unless PYNEST_QUIET is set;
    # stdout belongs to the commands' --json output
    os.environ.setdefault("PYNEST_QUIET", "1")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import pyNN.nest as sim
            import nest
    except Exception as e:  # ImportError, or NEST failing to start
        raise NestUnavailable(
            "backend 'nest' needs PyNN 0.13 and NEST (pip install 'PyNN==0.13.0' nest-simulator, "
            f"or the project's 'nest' extra): {type(e).__name__}: {e}") from e
    return sim, nest


class NestBackend:
    """base.Backend on pyNN.nest; one instance per process at a time (NEST
    has one kernel; creating a new backend resets it)."""

    name = "nest"

    def __init__(self, spec: NetworkSpec | None = None, record: bool = True, quiet: bool = True):
        self.spec = spec or NetworkSpec()
        sim, nest = _import_nest()
        self._sim, self._nest = sim, nest
        if self.spec.dt_ms != 1.0:
            raise ValueError("the nest backend is set up for dt = 1 ms (the rig's time step)")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if quiet:
                try:
                    nest.set_verbosity("M_ERROR")
                except Exception:
                    pass
            sim.setup(timestep=1.0, min_delay=1.0, spike_precision="on_grid")
            nest.SetKernelStatus({"spike_buffer_shrink_limit": 0.0})
            self._src = sim.Population(1, sim.SpikeSourceArray(spike_times=[]), label="injector")
            self._out = sim.Population(1, sim.IF_curr_exp(**self.spec.cell), label="output")
            self._out.initialize(v=self.spec.cell["v_rest"])
            sim.Projection(self._src, self._out, sim.FromListConnector([(0, 0)]),
                           synapse_type=sim.StaticSynapse(weight=self.spec.weight_nA, delay=self.spec.delay_ms),
                           receptor_type="excitatory")
            self.record = record
            if record:
                self._out.record(["v"])  # PyNN-NEST offers only spikes and v for IF_curr_exp
            self._sr = nest.Create("spike_recorder")
            nest.Connect(self._out.node_collection, self._sr)
        self._t = 0  # host tick
        self._nest_t = 0  # NEST ms simulated so far
        self._pending: list[float] = []  # source spike times not yet reached by NEST
        self._inputs: list[int] = []
        self._spikes: list[int] = []
        self._n_seen = 0
        self._closed = False

    # NEST coordinates: host tick X <-> NEST time X + LAG_TICKS
    @property
    def t_ms(self) -> int:
        return self._t

    def inject(self) -> None:
        s = float(self._t + LAG_TICKS)
        self._pending.append(s)
        self._inputs.append(self._t)
        self._src.set(spike_times=[x for x in self._pending if x >= self._nest_t])

    def _advance(self, ms: int) -> list[int]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._sim.run(float(ms))
        self._nest_t += ms
        self._pending = [x for x in self._pending if x >= self._nest_t]
        n = self._sr.get("n_events")
        new: list[int] = []
        if n > self._n_seen:
            times = self._sr.get("events")["times"][self._n_seen:]
            self._n_seen = n
            for x in np.asarray(times, dtype=np.float64):
                tick = int(round(x)) - 1 - LAG_TICKS
                new.append(tick)
            self._spikes.extend(new)
        return new

    def step(self) -> list[int]:
        """Advance one host tick; returns [0] if the output spiked at host tick
        T - OUTPUT_LAG_TICKS, T being the tick just computed (module doc)."""
        self._t += 1
        new = self._advance(1)
        return [0] * len(new)

    def finish(self) -> None:
        """Run NEST the LAG_TICKS it is behind, so every host tick is computed."""
        behind = self._t + LAG_TICKS - self._nest_t
        if behind > 0 and not self._closed:
            self._advance(behind)

    def recording(self) -> Recording:
        self.finish()
        n = self._t
        times = np.arange(n, dtype=np.int64)
        v = np.full(n, np.nan)
        g = np.full(n, np.nan)
        if self.record and n:
            seg = self._out.get_data(clear=False).segments[0]
            for sig in seg.analogsignals:
                t = np.rint(np.asarray(sig.times, dtype=np.float64)).astype(np.int64) - LAG_TICKS
                vals = np.asarray(sig, dtype=np.float64)[:, 0]
                keep = (t >= 0) & (t < n)
                if sig.name == "v":
                    v[t[keep]] = vals[keep]
                elif sig.name == "gsyn_exc":
                    # NEST's I_syn at time X holds the input applied at the end of step X-1
                    t2 = t - 1
                    k2 = (t2 >= 0) & (t2 < n)
                    g[t2[k2]] = vals[k2]
        spikes = np.asarray(sorted(s for s in self._spikes if s < n), dtype=np.int64)
        return Recording(times_ms=times, v=v, gsyn_exc=g, spikes_ms=spikes,
                         input_spikes_ms=np.asarray(self._inputs, dtype=np.int64))

    def run_train(self, input_spike_ticks: Iterable[int], duration_ms: int) -> Recording:
        """Whole train at once (no stepping, no lag) from the current tick."""
        ticks = sorted(int(t) for t in input_spike_ticks if 0 <= int(t) < duration_ms)
        base = self._t
        for t in ticks:
            self._pending.append(float(base + t + LAG_TICKS))
            self._inputs.append(base + t)
        self._src.set(spike_times=[x for x in self._pending if x >= self._nest_t])
        self._t += int(duration_ms)
        return self.recording()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._sim.end()
            except Exception:
                pass
