"""Independent reference neurons, each fed by its own injector: the
two-neuron network replicated per sonar (a PyNN script such as
pynn/networks/tri_sonar.py, SONARS injector neurons each connected one to
one to an IF_curr_exp neuron) on the reference backend's arithmetic.

`ReferenceBank(n, spec, mode)` holds n ReferenceBackend neurons (neuron j
is injector j's target and output j). Per tick it does what the replica
does with such a network (rtod_host.pynn.hosted checks the built network is
exactly that): `inject_neurons(js)` puts one spike of each injector neuron
in js into its neuron's ring (slot t + delay), `step()` computes the tick
for every neuron in index order and returns the ones that spiked.

Its bulk paths are ReferenceBackend's, per neuron: `run_idle(n, inject)`
and `first_spike(n, inject)` with `inject` one (first, period) per neuron
(each injector's schedule, HostStack.run_scheduled), or one (first, period)
for the neurons `inject()` feeds, or None; with the emulator's native loop
(`set_accelerator`, emu/kernel/neuron.cpp) all neurons in one call.

Recording (what the replica's backend records, hosted.ScriptBackend): V
and gsyn_exc of neuron 0 per tick, one stamp per output spike, one stamp
per tick with any injection.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .base import Recording
from .network import NetworkSpec
from .reference import NO_INJECTIONS, ReferenceBackend, _extend_ticks

class ReferenceBank:
    """n independent reference neurons (the network replicated per sonar)."""

    name = "reference-bank"

    def __init__(self, n: int, spec: NetworkSpec | None = None, mode: str = "fixed", record: bool = True,
                 inject_default: Sequence[int] = (0,)):
        if n < 1:
            raise ValueError(f"a bank has at least one neuron, got {n}")
        self.n = int(n)
        self.mode = mode
        self.record = record
        # neuron 0 records its V and I (the replica's probe); the others record nothing
        self.neurons = [ReferenceBackend(spec, mode=mode, record=record and j == 0) for j in range(self.n)]
        self.inject_default = [int(j) for j in inject_default]
        if len(set(self.inject_default)) != len(self.inject_default) or \
                not all(0 <= j < self.n for j in self.inject_default):
            raise ValueError(f"inject_default {list(inject_default)}: distinct neurons of 0..{self.n - 1}")
        self._accel = None
        self._spikes: list[int] = []
        self._inputs: list[int] = []
        self._consts = self.neurons[0]._native[0]
        # per neuron: its native state's getter and setter, its ring (the native loop's arguments)
        self._get = [b._native[1] for b in self.neurons]
        self._put = [b._native[2] for b in self.neurons]
        self._rings = [b._ring for b in self.neurons]

    # ------------------------------------------------------------------ state
    @property
    def t_ms(self) -> int:
        return self.neurons[0].t_ms

    def set_raw_states(self, t: int, V, I, rt) -> None:
        """Start from a given state: the tick t and per neuron V, I_exc and
        refractory count in the mode's own representation."""
        for j, b in enumerate(self.neurons):
            b._put_state(int(t), V[j], I[j], int(rt[j]))

    def set_accelerator(self, fn) -> None:
        """The native tick loop (rtod_emu._kernel.fixed_neuron_run /
        float_neuron_run for the mode); None: pure Python."""
        self._accel = fn

    # ------------------------------------------------------------------ ticks
    def inject(self) -> None:
        self.inject_neurons(self.inject_default)

    def inject_neurons(self, neurons) -> None:
        """One spike of each of these injector neurons during the current tick."""
        t = self.t_ms
        for j in neurons:
            self.neurons[j].inject()
        if self.record:
            self._inputs.append(t)

    def step(self) -> list[int]:
        t = self.t_ms
        out = [j for j, b in enumerate(self.neurons) if b.step()]
        if out and self.record:
            self._spikes.extend([t] * len(out))
        return out

    def _schedules(self, inject) -> list[tuple[int, int]]:
        """One (first, period) per neuron (NO_INJECTIONS: none)."""
        if inject is None:
            return [NO_INJECTIONS] * self.n
        if isinstance(inject, tuple):   # one (first, period): the neurons inject() feeds
            out = [NO_INJECTIONS] * self.n
            for j in self.inject_default:
                out[j] = inject
            return out
        if len(inject) != self.n:
            raise ValueError(f"{len(inject)} schedules for {self.n} neurons")
        return inject

    def run_idle(self, n: int, inject=None):
        """n ticks with no input but the injectors' schedules (`inject`, see
        the module's doc); stops after the first tick in which a neuron
        spikes: (its offset, the neurons that spiked) or None."""
        sch = self._schedules(inject)
        accel = self._accel
        if accel is not None and n > 0:
            return self._run_native(accel, n, sch)
        for i in range(n):
            fire = [j for j, (f, p) in enumerate(sch) if f >= 0 and i >= f and (i - f) % p == 0]
            if fire:
                self.inject_neurons(fire)
            out = self.step()
            if out:
                return (i, out)
        return None

    def _run_native(self, accel, n: int, sch):
        t0 = self.t_ms
        # the recording as raw bytes into neuron 0's arrays (ReferenceBackend's _run_native)
        states, hit, fired, v_rec, g_rec = accel(self._consts, [get() for get in self._get], self._rings, n,
                                                 self.record, sch, True)
        for put, state in zip(self._put, states):
            put(state)
        t = states[0][0]
        if self.record:
            b0 = self.neurons[0]
            _extend_ticks(b0._times, t0, t)
            b0._v.frombytes(v_rec)
            b0._g.frombytes(g_rec)
            # one stamp per tick with any injection (as inject_neurons records)
            ran = t - t0
            trains = [range(t0 + f, t, p) for f, p in sch if 0 <= f < ran]   # each non-empty
            if len(trains) == 1:
                self._inputs.extend(trains[0])
            elif trains:
                self._inputs.extend(sorted(set().union(*trains)))
            if hit >= 0:
                self._spikes.extend([t - 1] * len(fired))
            # neuron 0's own injections and spikes, as its inject() and step() record them tick by tick
            f0, p0 = sch[0]
            if 0 <= f0 < ran:
                b0._inputs.extend(range(t0 + f0, t, p0))
            if hit >= 0 and 0 in fired:
                b0._spikes.append(t - 1)
        return None if hit < 0 else (hit, list(fired))

    def adopt_followed(self, states: list, rings: list, t0: int, v_raw: bytes, g_raw: bytes, out_t, inj_t,
                       inj_0) -> None:
        """The neurons after ticks t0 .. their t - 1 that the lockstep
        emulator's kernel ran for them (ReferenceBackend.adopt_followed, per
        neuron): their states and rings, neuron 0's V and I per tick (raw
        bytes) and its own injections (inj_0) and spikes, and the bank's
        recording: a stamp per output spike (out_t: [(tick, neuron)]) and per
        tick with any injection (inj_t)."""
        for put, ring, state in zip(self._put, self._rings, states):
            put(state)
            ring[:] = rings.pop(0)
        if self.record:
            b0 = self.neurons[0]
            _extend_ticks(b0._times, t0, states[0][0])
            b0._v.frombytes(v_raw)
            b0._g.frombytes(g_raw)
            b0._inputs.extend(inj_0)
            b0._spikes.extend(T for T, j in out_t if j == 0)
            self._spikes.extend(T for T, _ in out_t)
            self._inputs.extend(inj_t)

    def __deepcopy__(self, memo):
        """Neurons of their own in the same state (ReferenceBackend.__deepcopy__)."""
        import copy

        new = ReferenceBank.__new__(ReferenceBank)
        new.__dict__.update(self.__dict__)
        new.neurons = [copy.deepcopy(b, memo) for b in self.neurons]
        new.inject_default = list(self.inject_default)
        new._spikes, new._inputs = list(self._spikes), list(self._inputs)
        new._get = [b._native[1] for b in new.neurons]
        new._put = [b._native[2] for b in new.neurons]
        new._rings = [b._ring for b in new.neurons]
        memo[id(self)] = new
        return new

    def first_spike(self, n: int, inject=None) -> int | None:
        """The offset of the first of the next n ticks in which a neuron
        spikes when they run as run_idle(n, inject) would run them, or None;
        the neurons, their rings and the recording are left as they are."""
        if n <= 0:
            return None
        sch = self._schedules(inject)
        nb = self.neurons
        if self._accel is not None:
            hit = self._accel(self._consts, [get() for get in self._get], [list(r) for r in self._rings], n, False,
                              sch)[1]
            return None if hit < 0 else hit
        saved = [(b._native[1](), list(b._ring), [len(x) for x in (b._times, b._v, b._g, b._spikes, b._inputs)])
                 for b in nb]
        mine = (len(self._spikes), len(self._inputs))
        hit = self.run_idle(n, inject)
        for b, (s, ring, lens) in zip(nb, saved):
            b._native[2](s)
            b._ring[:] = ring
            for x, k in zip((b._times, b._v, b._g, b._spikes, b._inputs), lens):
                del x[k:]
        del self._spikes[mine[0]:]
        del self._inputs[mine[1]:]
        return None if hit is None else hit[0]

    def spikes_ahead(self, n: int, inject, limit: int) -> list[tuple[int, int]] | None:
        """The first `limit` output spikes of the next n ticks when they run
        as run_idle would run them, the injectors on their schedules
        throughout (first_spike continued past each spiking tick): (tick
        offset, neuron), a tick's neurons in index order (as step() and
        run_idle list them); None without the native tick loop. Nothing
        changes (the scheduler's prediction of the host's SPIKE sends,
        HostStack.outputs_ahead)."""
        if self._accel is None:
            return None
        sch = [tuple(s) for s in self._schedules(inject)]
        states = [get() for get in self._get]
        rings = [list(r) for r in self._rings]   # the call advances them in place
        out: list[tuple[int, int]] = []
        off = 0
        while off < n and len(out) < limit:
            states, hit, fired, _, _ = self._accel(self._consts, states, rings, n - off, False, sch)
            if hit < 0:
                break
            out.extend((off + hit, int(j)) for j in fired)
            ran = hit + 1
            off += ran
            # each schedule's next injection, counted from the new start
            sch = [(f - ran if f >= ran else -(ran - f) % p, p) if f >= 0 else (f, p) for f, p in sch]
        del out[limit:]
        return out

    def quiet(self) -> bool:
        """No neuron can spike before its next input (ReferenceBackend.quiet)."""
        return all(b.quiet() for b in self.neurons)

    # ------------------------------------------------------------------ results
    def recording(self) -> Recording:
        r = self.neurons[0].recording()
        return Recording(times_ms=r.times_ms, v=r.v, gsyn_exc=r.gsyn_exc,
                         spikes_ms=np.asarray(self._spikes, dtype=np.int64),
                         input_spikes_ms=np.asarray(self._inputs, dtype=np.int64))


__all__ = ["ReferenceBank"]
