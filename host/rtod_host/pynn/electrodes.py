"""Current sources of `rtod_host.pynn`: DCSource, ACSource,
StepCurrentSource, NoisyCurrentSource, as sPyNNaker 7.4.1 runs them
(neural_modelling/src/neuron/current_sources, and the Python side that
writes their parameters):

- times become whole time steps with int(t * steps per ms) (truncation);
- the source's current of tick t is added to the input of the update of
  tick t (input = synaptic + i_offset + sources), so it shows in the
  recorded v from tick t + 1;
- DC: amplitude while start <= t < stop;
- AC: while start <= t < stop, offset + amplitude * sin((t - start) * f + phase)
  with f in rad/ms (frequency * 2 pi / 1000, sPyNNaker's ACSource) and phase
  in rad; t - start is taken in ms (ticks x dt). sPyNNaker's C
  (current_source_ac.h) multiplies the tick count, which agrees at dt = 1 ms
  and runs the sine dt times too slowly otherwise: a deliberate departure,
  so that the source has the frequency the script asks for (docs/snn.md). The chip's fixed-point sin (sink) is replaced by
  round-half-even(sin(x) * 2^15) of the accum argument (assumed);
- Step: at most one step per tick: when t >= times[k], the amplitude becomes
  amplitudes[k] and k advances;
- Noisy: mean + stdev * N(0, 1) per neuron and tick while start <= t < stop
  (the chip's generator is not replicated: numpy PCG64 seeded per source).

The values are s16.15 in fixed mode (round-half-even of the parameters).
"""
from __future__ import annotations

import math

import numpy as np
from pyNN import common, errors
from pyNN.parameters import ParameterSpace, Sequence
from pyNN.standardmodels import build_translations, electrodes

from ..snn import fixed as fx
from .simulator import state

UINT32_MAX = 0xFFFFFFFF


def _steps(t_ms: float) -> int:
    spms = 1.0 / state.dt
    return max(0, min(UINT32_MAX, int(float(t_ms) * spms)))


def _targets(cells):
    """cells (Population, PopulationView, Assembly, ID list) -> {population: local indices}."""
    from .populations import Population

    out: dict = {}
    if isinstance(cells, common.Assembly):
        for p in cells.populations:
            for pop, idx in _targets(p).items():
                out.setdefault(pop, []).extend(idx)
        return out
    if isinstance(cells, Population):
        return {cells: list(range(cells.size))}
    if isinstance(cells, common.PopulationView):
        gp = cells.grandparent
        return {gp: [int(i) for i in cells.index_in_grandparent(np.arange(cells.size))]}
    for cell in cells:
        pop = cell.parent
        if hasattr(pop, "grandparent"):
            pop = pop.grandparent
        out.setdefault(pop, []).append(int(cell) - int(pop.first_id))
    return out


class _RigCurrentSource:
    """Shared behaviour: parameters, injection, recording."""

    def __init__(self, **parameters):
        object.__setattr__(self, "_p", {k: (v.value if isinstance(v, Sequence) else v)
                                        for k, v in self.default_parameters.items()})
        object.__setattr__(self, "_injected", {})
        object.__setattr__(self, "_recording", False)
        object.__setattr__(self, "_log", [])
        object.__setattr__(self, "_seed", len(state.current_sources))
        self._check(parameters)
        self._p.update({k: self._plain(v) for k, v in parameters.items()})
        self._compile()
        state.current_sources.append(self)

    @staticmethod
    def _plain(v):
        if isinstance(v, Sequence):
            return np.asarray(v.value, dtype=np.float64)
        if isinstance(v, (list, tuple, np.ndarray)):
            return np.asarray(v, dtype=np.float64)
        return float(v)

    def _check(self, parameters: dict) -> None:
        for k in parameters:
            if k not in self.default_parameters:
                raise errors.NonExistentParameterError(k, type(self).__name__, list(self.default_parameters))

    # ---- PyNN's StandardCurrentSource hooks
    def set_native_parameters(self, parameters):
        parameters.evaluate(simplify=True)
        new = {}
        for k, v in parameters.items():
            if isinstance(v, np.ndarray) and v.dtype == object:
                v = v.flat[0]
            new[k] = self._plain(v)
        self._check(new)
        self._p.update(new)
        self._compile()
        for pop in self._injected:
            state.params_changed(pop)

    def get_native_parameters(self):
        vals = {k: (Sequence(v) if isinstance(v, np.ndarray) else v) for k, v in self._p.items()}
        return ParameterSpace(vals, self.get_schema(), shape=(1,))

    def get_parameters(self):
        """All parameters as plain values (numbers; arrays for times / amplitudes)."""
        return {k: (np.array(v, copy=True) if isinstance(v, np.ndarray) else v) for k, v in self._p.items()}

    def inject_into(self, cells):
        for pop, idx in _targets(cells).items():
            if not pop.celltype.injectable or not hasattr(pop.celltype, "engine_build"):
                raise TypeError(f"cannot inject current into population {pop.label!r} "
                                f"({type(pop.celltype).__name__} is not a neuron)")
            cur = self._injected.setdefault(pop, [])
            cur.extend(i for i in idx if i not in cur)
            state.params_changed(pop)

    def record(self):
        object.__setattr__(self, "_recording", True)

    def _get_data(self):
        n = state.tick + 1
        ticks = np.arange(n)
        if isinstance(self, NoisyCurrentSource):
            vals = np.zeros(n)
            for t, v in self._log:
                if t < n:
                    vals[t] = v
        else:
            vals = np.array([self.nA(int(t)) for t in ticks])
        return ticks * state.dt, vals

    # ---- the engine's side
    def nA(self, tick: int) -> float:
        v = self.value(tick, False, 1)
        return 0.0 if v is None else float(np.asarray(v).reshape(-1)[0])

    def reset(self) -> None:
        self._compile()

    def _compile(self) -> None:
        raise NotImplementedError


class DCSource(_RigCurrentSource, electrodes.DCSource):
    __doc__ = electrodes.DCSource.__doc__
    translations = build_translations(*[(n, n) for n in electrodes.DCSource.default_parameters])

    def _compile(self):
        p = self._p
        object.__setattr__(self, "_c", (_steps(p["start"]), _steps(p["stop"]), fx.encode(p["amplitude"]),
                                        float(p["amplitude"])))

    def value(self, tick, fixed, n):
        start, stop, raw, amp = self._c
        if start <= tick < stop:
            return raw if fixed else amp
        return None


class ACSource(_RigCurrentSource, electrodes.ACSource):
    __doc__ = electrodes.ACSource.__doc__
    translations = build_translations(*[(n, n) for n in electrodes.ACSource.default_parameters])

    def _compile(self):
        p = self._p
        freq = p["frequency"] * 2.0 * math.pi / 1000.0  # rad/ms, sPyNNaker's ACSource._get_frequency
        phase = p["phase"] * math.pi / 180.0
        object.__setattr__(self, "_c", (_steps(p["start"]), _steps(p["stop"]), fx.encode(p["amplitude"]),
                                        fx.encode(p["offset"]), fx.encode(freq), fx.encode(phase),
                                        float(p["amplitude"]), float(p["offset"]), freq, phase))

    def value(self, tick, fixed, n):
        start, stop, amp, off, freq, phase, famp, foff, ffreq, fphase = self._c
        if not (start <= tick < stop):
            return None
        if fixed:
            arg = fx.add(fx.mul_kk(fx.encode((tick - start) * state.dt), freq), phase)
            s = fx.encode(math.sin(arg / fx.ACCUM_ONE))
            return fx.add(off, fx.mul_kk(amp, s))
        return foff + famp * math.sin((tick - start) * state.dt * ffreq + fphase)


class StepCurrentSource(_RigCurrentSource, electrodes.StepCurrentSource):
    __doc__ = electrodes.StepCurrentSource.__doc__
    translations = build_translations(*[(n, n) for n in electrodes.StepCurrentSource.default_parameters])

    def _compile(self):
        p = self._p
        times = np.atleast_1d(np.asarray(p["times"], dtype=np.float64))
        amps = np.atleast_1d(np.asarray(p["amplitudes"], dtype=np.float64))
        if times.size != amps.size:
            raise errors.InvalidParameterValueError(
                f"StepCurrentSource: {times.size} times but {amps.size} amplitudes")
        if times.size and (times < 0).any():
            raise errors.InvalidParameterValueError("StepCurrentSource: times must be >= 0")
        if times.size and (np.diff(times) < 0).any():
            raise errors.InvalidParameterValueError("StepCurrentSource: times must be in increasing order")
        object.__setattr__(self, "_c", ([_steps(t) for t in times], [fx.encode(a) for a in amps],
                                        [float(a) for a in amps]))
        object.__setattr__(self, "_cursor", {True: [0, 0, None], False: [0, 0, None]})

    def value(self, tick, fixed, n):
        times, raws, amps = self._c
        cur = self._cursor[bool(fixed)]
        k, last_tick, last = cur
        if tick < last_tick:  # a new run from an earlier time (reset): replay
            k, last = 0, None
            for t in range(0, tick):
                if k < len(times) and t >= times[k]:
                    last = k
                    k += 1
        elif tick > last_tick + 1:
            for t in range(last_tick + 1, tick):
                if k < len(times) and t >= times[k]:
                    last = k
                    k += 1
        if k < len(times) and tick >= times[k]:
            last = k
            k += 1
        cur[0], cur[1], cur[2] = k, tick, last
        if last is None:
            return None
        return raws[last] if fixed else amps[last]


class NoisyCurrentSource(_RigCurrentSource, electrodes.NoisyCurrentSource):
    __doc__ = electrodes.NoisyCurrentSource.__doc__
    translations = build_translations(*[(n, n) for n in electrodes.NoisyCurrentSource.default_parameters])

    def _compile(self):
        p = self._p
        if abs(float(p["dt"]) - state.dt) > 1e-12 and float(p["dt"]) != 0.0:
            # sPyNNaker 7.4.1 raises the same way (noisy_current_source.py)
            raise NotImplementedError(
                f"NoisyCurrentSource: dt {p['dt']} ms is only supported equal to the time step {state.dt} ms "
                "(as on sPyNNaker)")
        object.__setattr__(self, "_c", (_steps(p["start"]), _steps(p["stop"]), float(p["mean"]),
                                        float(p["stdev"])))
        object.__setattr__(self, "_rng", np.random.Generator(np.random.PCG64([0x4E4F4953, self._seed])))
        object.__setattr__(self, "_log", [])

    def value(self, tick, fixed, n):
        start, stop, mean, sd = self._c
        if not (start <= tick < stop):
            return None
        v = mean + sd * self._rng.standard_normal(n)
        if self._recording:
            self._log.append((tick, float(v[0])))
        if fixed:
            return np.rint(v * fx.ACCUM_ONE).astype(np.int64)
        return v


__all__ = ["DCSource", "ACSource", "StepCurrentSource", "NoisyCurrentSource"]
