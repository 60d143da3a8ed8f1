"""Recorder of `rtod_host.pynn`: what PyNN's get_data() needs from the engine.

Samples follow sPyNNaker: at tick k (time k * dt) `v` is the membrane
potential before the update of tick k and `gsyn_exc` / `gsyn_inh` the
synaptic state after tick k's input; spikes are stamped with the tick whose
update crossed threshold (source spikes with the tick they were emitted or
injected in). A signal has one sample per sampling interval from the start
of the recording up to and including the current time (the state the next
tick starts from), as PyNN's other backends give it.
"""
from __future__ import annotations

import numpy as np
from pyNN import recording

from . import simulator
from .engine import tick_times


class Recorder(recording.Recorder):
    _simulator = simulator

    def record(self, variables, ids, sampling_interval=None, locations=None):
        # record("all"): every recordable variable, as sPyNNaker takes it
        # (PyNN 0.13 would iterate the letters of "all")
        if isinstance(variables, str) and variables == "all":
            variables = list(self.population.celltype.recordable)
        return super().record(variables, ids, sampling_interval, locations)

    def _group(self):
        st = simulator.state
        if st.engine is None:
            st.build()
        return self.population._group

    def _local(self, ids) -> np.ndarray:
        first = int(self.population.first_id)
        return np.asarray([int(i) for i in ids], dtype=np.int64) - first

    def _start_tick(self) -> int:
        t = float(self._recording_start_time.rescale("ms").magnitude) if hasattr(
            self._recording_start_time, "rescale") else float(self._recording_start_time)
        return int(round(t / simulator.state.dt))

    def _record(self, variable, new_ids, sampling_interval=None):
        if sampling_interval is not None:
            dt = simulator.state.dt
            steps = sampling_interval / dt
            if sampling_interval <= 0 or abs(steps - round(steps)) > 1e-9:
                raise ValueError(f"population {self.population.label!r}: sampling_interval {sampling_interval} ms "
                                 f"must be a whole number of time steps ({dt} ms)")
            self.sampling_interval = sampling_interval
        self._sync()

    def _sync(self) -> None:
        """Tell the engine group which neurons to record (again at each build)."""
        g = self.population._group
        if g is None:
            return
        st = simulator.state
        step = int(round((self.sampling_interval or st.dt) / st.dt))
        g.record_spikes = False
        for var in list(g.signals):
            g.signals[var].set_indices([], step)
        for variable, ids in self.recorded.items():
            if variable.name == "spikes":
                g.record_spikes = bool(ids)
            elif variable.name in g.signals:
                g.signals[variable.name].set_indices(self._local(ids), step)

    def _get_spiketimes(self, ids, clear=False):
        g = self._group()
        local, ticks = g.spike_arrays(self._start_tick())
        first = int(self.population.first_id)
        want = np.zeros(self.population.size, dtype=bool)
        want[self._local(ids)] = True
        keep = want[local]
        id_array = local[keep] + first
        times = tick_times(ticks[keep], simulator.state.dt)
        if clear:
            g.spike_log = []
        return id_array, times

    def _get_all_signals(self, variable, ids, clear=False):
        g = self._group()
        st = simulator.state
        local = self._local(ids)
        log = g.signals[variable.name]
        final = (st.tick, g.current(st.tick)[variable.name]) if g.is_neuron else None
        values, _ticks = log.matrix(local, self._start_tick(), final)
        if clear:
            log.clear()
        return values, None

    def _local_count(self, variable, filter_ids=None):
        g = self._group()
        ids = sorted(self.filter_recorded(variable, filter_ids))
        local, _ticks = g.spike_arrays(self._start_tick())
        counts = np.bincount(local, minlength=self.population.size)
        first = int(self.population.first_id)
        return {int(i): int(counts[int(i) - first]) for i in ids}

    def _clear_simulator(self):
        g = self.population._group
        if g is not None:
            g.clear_recording()

    def _reset(self):
        self.recorded.clear()
        self._sync()
