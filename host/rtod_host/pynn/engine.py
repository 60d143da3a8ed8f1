"""The network engine behind `rtod_host.pynn`: populations of neurons and
spike sources, synapse blocks and ring buffers, one tick at a time, as numpy
arrays (one array per state variable and population, so a tick costs a fixed
number of vectorised operations whatever the population size).

The arithmetic is the reference backend's (`rtod_host.snn.reference`,
spynnaker-if-curr-exp.md): the constants come from `rtod_host.snn.fixed`
(`chip_constants` / `ideal_constants`), the s16.15 / u0.32 operations are
fixed.py's `add`, `sub`, `mul_kk`, `mul_ku`, `wrap32` applied to int64 arrays.
Order inside tick t for every neuron:

  1. ring slot t of each receptor -> I += (min(slot, 0xFFFF) << shift) * init >> 32;
  2. sample v (before the update) and gsyn (after step 1);
  3. input = I_exc - I_inh + i_offset (IF_curr_exp), or, for IF_cond_exp,
     g = I >> 10 and input = g_e (E_e - V) - (-(g_i (E_i - V))) + i_offset;
     if refract <= 0: alpha = input * R + v_rest, V = alpha - exp_TC (alpha - V),
     else refract -= 1;
  4. V >= v_thresh -> spike stamped t, V = v_reset, refract = T_refract;
  5. I *= decay (each receptor).

A spike emitted at tick t over a synapse of d ticks is added to ring slot
t + d of the target's receptor. Rings are a power of two > the largest
incoming delay long, so any integer delay works (sPyNNaker reaches delays
beyond 16 ticks with delay-extension cores; the arithmetic is the same).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..snn import fixed as fx

MODES = ("fixed", "float64")
EXC, INH = 0, 1
# sPyNNaker's conductance input type scales weights by 1024 in the ring
# buffer and shifts the synaptic state right by 10 before using it
COND_WEIGHT_SCALE = 1024.0
COND_SHIFT = 10
RING_MAX = 0xFFFF  # a ring-buffer slot saturates at 16 bits
FAST_V = 1 << 29  # see NeuronGroup.set_parameters: the no-wrap fast path
CURR_KEYS = ("tau_m", "cm", "tau_syn_E", "tau_syn_I", "tau_refrac", "v_rest", "v_reset", "v_thresh", "i_offset")
COND_KEYS = CURR_KEYS + ("e_rev_E", "e_rev_I")
TIME_KEYS = ("tau_m", "cm", "tau_syn_E", "tau_syn_I", "tau_refrac")


class EngineError(ValueError):
    """A network the replica cannot run (bad parameter, delay, weight...)."""


def ring_length(max_delay_ticks: int) -> int:
    n = 2
    while n < max_delay_ticks + 1:
        n <<= 1
    return n


def _column(params: dict, key: str, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(params[key], dtype=np.float64), (n,))


def _scalar_or_array(a: np.ndarray):
    """Homogeneous arrays become one Python number (cheaper broadcasting)."""
    if a.size and (a == a.flat[0]).all():
        v = a.flat[0]
        return int(v) if np.issubdtype(a.dtype, np.integer) else float(v)
    return a


def _encode_column(values: np.ndarray, name: str, label: str) -> np.ndarray:
    uniq, inv = np.unique(values, return_inverse=True)
    raws = []
    for u in uniq:
        try:
            raws.append(fx.encode(float(u)))
        except ValueError as e:
            raise EngineError(f"population {label!r}: {name} = {u}: {e}") from None
    return np.asarray(raws, dtype=np.int64)[inv.reshape(-1)]


def check_cell_parameters(params: dict, n: int, label: str, dt: float, keys) -> None:
    for k in keys:
        col = _column(params, k, n)
        if not np.isfinite(col).all():
            raise EngineError(f"population {label!r}: {k} must be finite")
        if (np.abs(col) >= 65536.0).any():
            raise EngineError(f"population {label!r}: {k} does not fit the chip's s16.15 format (|x| < 65536)")
    for k in ("cm", "tau_m", "tau_syn_E", "tau_syn_I"):
        col = _column(params, k, n)
        if (col <= 0).any():
            raise EngineError(f"population {label!r}: {k} must be > 0, got {col[col <= 0][0]}")
        if k.startswith("tau_syn") and (col >= 32768 * dt).any():
            raise EngineError(f"population {label!r}: {k} = {col.max()} ms is too long for the time step "
                              f"{dt} ms on the chip (need < {32768 * dt})")
    col = _column(params, "tau_refrac", n)
    if (col < 0).any():
        raise EngineError(f"population {label!r}: tau_refrac must be >= 0, got {col.min()}")


# --------------------------------------------------------------------------- recording

class SignalLog:
    """Samples of one variable for a set of local indices (sorted), one row
    per sampled tick. When the recorded set changes a new chunk starts."""

    def __init__(self):
        self.idx = np.zeros(0, dtype=np.int64)
        self.step = 1
        self.entries: list[tuple[int, np.ndarray, np.ndarray]] = []  # (tick, idx, values)

    def set_indices(self, idx, step: int) -> None:
        self.idx = np.asarray(sorted(set(int(i) for i in idx)), dtype=np.int64)
        self.step = max(1, int(step))

    def wants(self, tick: int) -> bool:
        return self.idx.size > 0 and tick % self.step == 0

    def add(self, tick: int, values: np.ndarray) -> None:
        self.entries.append((tick, self.idx, np.array(values[self.idx], dtype=np.float64)))

    def matrix(self, local_idx: np.ndarray, start_tick: int, final: tuple[int, np.ndarray] | None):
        """(rows, len(local_idx)) samples from start_tick on (NaN where a
        neuron was not recorded), and the sample ticks."""
        entries = [e for e in self.entries if e[0] >= start_tick]
        if final is not None and final[0] % self.step == 0 and (not entries or entries[-1][0] < final[0]):
            entries = entries + [(final[0], self.idx, np.asarray(final[1], dtype=np.float64)[self.idx])]
        first = start_tick + (-start_tick) % self.step
        if not entries:
            return np.zeros((0, len(local_idx))), np.zeros(0, dtype=np.int64)
        last = entries[-1][0]
        ticks = np.arange(first, last + 1, self.step, dtype=np.int64)
        out = np.full((len(ticks), len(local_idx)), np.nan)
        for tick, idx, vals in entries:
            r = (tick - first) // self.step
            pos = np.searchsorted(idx, local_idx)
            pos = np.minimum(pos, max(len(idx) - 1, 0))
            ok = (idx[pos] == local_idx) if len(idx) else np.zeros(len(local_idx), dtype=bool)
            out[r, ok] = vals[pos[ok]]
        return out, ticks

    def clear(self) -> None:
        self.entries = []


class Group:
    """One population's part of the engine."""

    is_neuron = False

    def __init__(self, n: int, label: str):
        self.n = int(n)
        self.label = label
        self.out_blocks: list[SynapseBlock] = []
        self.record_spikes = False
        self.spike_log: list[tuple[int, np.ndarray]] = []
        self.signals: dict[str, SignalLog] = {}

    def log_spikes(self, tick: int, idx: np.ndarray) -> None:
        if self.record_spikes and idx.size:
            self.spike_log.append((tick, np.unique(idx)))

    def clear_recording(self) -> None:
        self.spike_log = []
        for s in self.signals.values():
            s.clear()

    def spike_arrays(self, start_tick: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(local index, tick) of every logged spike from start_tick on, in time order."""
        rows = [(t, i) for t, i in self.spike_log if t >= start_tick]
        if not rows:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        rows.sort(key=lambda r: r[0])
        idx = np.concatenate([i for _, i in rows])
        ticks = np.concatenate([np.full(len(i), t, dtype=np.int64) for t, i in rows])
        return idx.astype(np.int64), ticks

    # sources override
    def emit(self, tick: int) -> np.ndarray | None:
        return None

    def reset(self) -> None:
        self.clear_recording()


# --------------------------------------------------------------------------- sources

class SpikeArrayGroup(Group):
    """SpikeSourceArray: a spike at t ms fires in tick ceil(floor(t * 1000) /
    (dt * 1000)) (sPyNNaker's conversion to whole time steps in us)."""

    def __init__(self, n: int, label: str, dt: float):
        super().__init__(n, label)
        self.dt = dt
        self.ticks = np.zeros(0, dtype=np.int64)
        self.idx = np.zeros(0, dtype=np.int64)
        self.cursor = 0
        self.now = 0

    def set_spike_times(self, times_per_neuron, now_tick: int) -> None:
        step_us = self.dt * 1000.0
        ticks, idx = [], []
        for i, times in enumerate(times_per_neuron):
            a = np.asarray(getattr(times, "value", times), dtype=np.float64).reshape(-1)
            if a.size == 0:
                continue
            if not np.isfinite(a).all():
                raise EngineError(f"population {self.label!r}: spike_times of neuron {i} must be finite")
            tk = np.ceil(np.floor(a * 1000.0) / step_us).astype(np.int64)
            ticks.append(tk)
            idx.append(np.full(tk.size, i, dtype=np.int64))
        if ticks:
            t = np.concatenate(ticks)
            i = np.concatenate(idx)
            order = np.argsort(t, kind="stable")
            self.ticks, self.idx = t[order], i[order]
        else:
            self.ticks = np.zeros(0, dtype=np.int64)
            self.idx = np.zeros(0, dtype=np.int64)
        self.seek(now_tick)

    def seek(self, tick: int) -> None:
        self.cursor = int(np.searchsorted(self.ticks, tick, side="left"))

    def emit(self, tick: int):
        c = self.cursor
        ticks = self.ticks
        if c >= len(ticks) or ticks[c] != tick:
            if c < len(ticks) and ticks[c] < tick:  # a jump (run after reset / seek)
                self.seek(tick)
                return self.emit(tick) if self.cursor < len(ticks) and ticks[self.cursor] == tick else None
            return None
        e = int(np.searchsorted(ticks, tick, side="right"))
        self.cursor = e
        return self.idx[c:e]

    def reset(self) -> None:
        super().reset()
        self.seek(0)


class PoissonGroup(Group):
    """SpikeSourcePoisson: in every tick inside [start, start + duration) a
    neuron emits a Poisson-distributed number of spikes with mean
    rate * dt / 1000 (several spikes in one tick add up in the targets'
    ring buffers, as on the chip; the recording shows the tick once). The
    numbers come from numpy's PCG64 seeded per population, not from the
    chip's random number generator."""

    def __init__(self, n: int, label: str, dt: float, seed: int):
        super().__init__(n, label)
        self.dt = dt
        self.seed = int(seed)
        self.rng = np.random.Generator(np.random.PCG64(self.seed))
        self.lam = np.zeros(n)
        self.start = np.zeros(n, dtype=np.int64)
        self.stop = np.zeros(n, dtype=np.int64)

    def set_parameters(self, params: dict) -> None:
        n = self.n
        rate = _column(params, "rate", n)
        start = _column(params, "start", n)
        dur = _column(params, "duration", n)
        for name, col in (("rate", rate), ("start", start), ("duration", dur)):
            if not np.isfinite(col).all() or (col < 0).any():
                raise EngineError(f"population {self.label!r}: {name} must be finite and >= 0")
        self.lam = rate * self.dt / 1000.0
        self.start = np.rint(start / self.dt).astype(np.int64)
        self.stop = self.start + np.rint(np.minimum(dur, 1e15) / self.dt).astype(np.int64)
        self.uniform_window = bool((self.start == self.start[0]).all() and (self.stop == self.stop[0]).all())

    def emit(self, tick: int):
        if self.uniform_window:
            if not (self.start[0] <= tick < self.stop[0]):
                return None
            counts = self.rng.poisson(self.lam)
        else:
            active = (self.start <= tick) & (tick < self.stop)
            counts = np.where(active, self.rng.poisson(self.lam), 0)
        idx = np.flatnonzero(counts)
        if idx.size == 0:
            return None
        c = counts[idx]
        return idx if (c == 1).all() else np.repeat(idx, c)

    def reset(self) -> None:
        super().reset()
        self.rng = np.random.Generator(np.random.PCG64(self.seed))


class InjectorGroup(Group):
    """SpikeInjector: fires only when a live connection (or the host stack's
    adapter) injects; see Engine.inject."""


# --------------------------------------------------------------------------- neurons

class NeuronGroup(Group):
    """IF_curr_exp (model "curr") or IF_cond_exp (model "cond")."""

    is_neuron = True

    def __init__(self, n: int, label: str, model: str, mode: str, dt: float):
        super().__init__(n, label)
        if mode not in MODES:
            raise EngineError(f"unknown arithmetic mode {mode!r}; choose from {', '.join(MODES)}")
        self.model = model
        self.mode = mode
        self.dt = dt
        self.fixed = mode == "fixed"
        self.shift = [0, 0]  # ring-buffer left shifts (fixed mode)
        dtype = np.int64 if self.fixed else np.float64
        self.rings = np.zeros((2, 2, n), dtype=dtype)
        self.mask = 1
        self.V = np.zeros(n, dtype=dtype)
        self.Ie = np.zeros(n, dtype=dtype)
        self.Ii = np.zeros(n, dtype=dtype)
        self.rt = np.zeros(n, dtype=np.int64)
        self.probe: Callable | None = None  # called with (tick, V, gsyn_exc) of neuron 0
        for var in ("v", "gsyn_exc", "gsyn_inh"):
            self.signals[var] = SignalLog()

    # ---- parameters and state
    def set_parameters(self, params: dict) -> None:
        n, label = self.n, self.label
        keys = COND_KEYS if self.model == "cond" else CURR_KEYS
        check_cell_parameters(params, n, label, self.dt, keys)
        times = np.stack([_column(params, k, n) for k in TIME_KEYS], axis=1)
        uniq, inv = np.unique(times, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        rows = []
        for row in uniq:
            cell = dict(zip(TIME_KEYS, (float(x) for x in row)))
            if self.fixed:
                cell.update(v_rest=0.0, v_reset=0.0, v_thresh=0.0, i_offset=0.0)
                c = fx.chip_constants(cell, 0.0, self.dt, 1)
                rows.append((c.R_raw, c.exp_TC_raw, c.decay_exc_raw, c.init_exc_raw, c.decay_inh_raw,
                             c.init_inh_raw, c.T_refract))
            else:
                ce = fx.ideal_constants(cell, 0.0, self.dt)
                ci = fx.ideal_constants(dict(cell, tau_syn_E=cell["tau_syn_I"]), 0.0, self.dt)
                rows.append((ce.R, ce.exp_TC, ce.decay, ce.init, ci.decay, ci.init, ce.T_refract))
        table = np.asarray(rows, dtype=np.int64 if self.fixed else np.float64)[inv]
        cols = [_scalar_or_array(table[:, j]) for j in range(7)]
        self.R, self.eTC, self.dec_e, self.init_e, self.dec_i, self.init_i = cols[:6]
        self.T_ref = _scalar_or_array(table[:, 6].astype(np.int64))
        other = ("v_rest", "v_reset", "v_thresh", "i_offset") + (("e_rev_E", "e_rev_I") if self.model == "cond" else ())
        for k in other:
            col = _column(params, k, n)
            val = _encode_column(col, k, label) if self.fixed else np.array(col, dtype=np.float64)
            setattr(self, "_" + k, _scalar_or_array(val))
        self.refractory_possible = bool(np.any(np.asarray(self.T_ref) > 0))
        if self.fixed:
            # |input| <= fast_input and |V| < 2**29 keep every intermediate of the
            # update inside int32 (|alpha| <= 2**29, |alpha - V| < 2**30,
            # exp_TC <= 1.0): then no add/sub can wrap and update() may skip the
            # per-operation 32-bit wrapping (the reference backend's fast path)
            r = int(np.max(np.abs(np.asarray(self.R))))
            vr = int(np.max(np.abs(np.asarray(self._v_rest))))
            self.fast_input = ((FAST_V - vr) << 15) // max(r, 1) if vr < FAST_V else -1

    def set_state(self, v=None, isyn_exc=None, isyn_inh=None, idx=None) -> None:
        """Set state variables (PyNN units: mV, nA or uS) for all neurons or `idx`."""
        sel = slice(None) if idx is None else idx
        # the chip holds a conductance x 1024 (COND_WEIGHT_SCALE); float64 holds it as is
        scale = COND_WEIGHT_SCALE if (self.model == "cond" and self.fixed) else 1.0
        for name, arr, value, k in (("v", self.V, v, 1.0), ("isyn_exc", self.Ie, isyn_exc, scale),
                                    ("isyn_inh", self.Ii, isyn_inh, scale)):
            if value is None:
                continue
            vals = np.broadcast_to(np.asarray(value, dtype=np.float64), arr[sel].shape) * k
            if self.fixed:
                arr[sel] = _encode_column(vals.reshape(-1), name, self.label).reshape(vals.shape)
            else:
                arr[sel] = vals

    def reset_state(self) -> None:
        self.rings[...] = 0
        self.rt[:] = 0
        self.Ie[:] = 0
        self.Ii[:] = 0

    def set_ring_length(self, length: int, now_tick: int) -> None:
        """(Re)size the ring buffers, keeping input already scheduled."""
        old = self.rings
        if old.shape[1] == length:
            return
        new = np.zeros((2, length, self.n), dtype=old.dtype)
        m_old = old.shape[1] - 1
        for dt in range(old.shape[1]):
            new[:, (now_tick + dt) & (length - 1)] = old[:, (now_tick + dt) & m_old]
        self.rings = new
        self.mask = length - 1

    # ---- one tick
    def peek_inputs(self, tick: int):
        """Synaptic state after tick `tick`'s input, without consuming it."""
        k = tick & self.mask
        if self.fixed:
            sh = self.shift
            ie = fx.wrap32(self.Ie + fx.mul_ku(np.minimum(self.rings[EXC, k], RING_MAX) << sh[EXC], self.init_e))
            ii = fx.wrap32(self.Ii + fx.mul_ku(np.minimum(self.rings[INH, k], RING_MAX) << sh[INH], self.init_i))
        else:
            ie = self.Ie + self.rings[EXC, k] * self.init_e
            ii = self.Ii + self.rings[INH, k] * self.init_i
        return ie, ii

    def gsyn(self, ie, ii):
        """The values recorded as gsyn_exc / gsyn_inh, in PyNN units (floats)."""
        if self.fixed:
            if self.model == "cond":
                return (ie >> COND_SHIFT) / fx.ACCUM_ONE, (ii >> COND_SHIFT) / fx.ACCUM_ONE
            return ie / fx.ACCUM_ONE, ii / fx.ACCUM_ONE
        return ie, ii

    def v_float(self, V):
        return V / fx.ACCUM_ONE if self.fixed else V

    def sample(self, tick: int, V, ie, ii) -> None:
        sig = self.signals
        if sig["v"].wants(tick):
            sig["v"].add(tick, self.v_float(V))
        ge = sig["gsyn_exc"].wants(tick)
        gi = sig["gsyn_inh"].wants(tick)
        if ge or gi:
            e, i = self.gsyn(ie, ii)
            if ge:
                sig["gsyn_exc"].add(tick, e)
            if gi:
                sig["gsyn_inh"].add(tick, i)

    def update(self, tick: int) -> np.ndarray:
        k = tick & self.mask
        rings = self.rings
        if self.fixed:
            for r, name in ((EXC, "Ie"), (INH, "Ii")):
                x = rings[r, k]
                if x.any():
                    init = self.init_e if r == EXC else self.init_i
                    inc = fx.mul_ku(np.minimum(x, RING_MAX) << self.shift[r], init)
                    setattr(self, name, fx.wrap32(getattr(self, name) + inc))
                    x[:] = 0
        else:
            for r, name in ((EXC, "Ie"), (INH, "Ii")):
                x = rings[r, k]
                if x.any():
                    init = self.init_e if r == EXC else self.init_i
                    setattr(self, name, getattr(self, name) + x * init)
                    x[:] = 0
        V, Ie, Ii = self.V, self.Ie, self.Ii
        self.sample(tick, V, Ie, Ii)
        if self.probe is not None:
            e, _ = self.gsyn(Ie[:1], Ii[:1])
            self.probe(tick, float(self.v_float(V[:1])[0]), float(e[0]))
        if self.fixed:
            newV = None
            if self.model == "cond":
                exc = fx.mul_kk(Ie >> COND_SHIFT, fx.sub(self._e_rev_E, V))
                inh = fx.wrap32(-fx.mul_kk(Ii >> COND_SHIFT, fx.sub(self._e_rev_I, V)))
                inp = fx.add(fx.sub(exc, inh), self._i_offset)
            else:
                inp = Ie - Ii + self._i_offset  # exact in int64; wrapped below unless inside the fast box
                lim = self.fast_input
                if inp.max() <= lim and inp.min() >= -lim and V.max() < FAST_V and V.min() > -FAST_V:
                    alpha = ((inp * self.R) >> 15) + self._v_rest
                    newV = alpha - ((self.eTC * (alpha - V)) >> 15)
                else:
                    inp = fx.wrap32(inp)
            if newV is None:
                alpha = fx.add(fx.mul_kk(inp, self.R), self._v_rest)
                newV = fx.sub(alpha, fx.mul_kk(self.eTC, fx.sub(alpha, V)))
        else:
            if self.model == "cond":
                exc = Ie * (self._e_rev_E - V)
                inh = -(Ii * (self._e_rev_I - V))
                inp = (exc - inh) + self._i_offset
            else:
                inp = (Ie - Ii) + self._i_offset
            alpha = inp * self.R + self._v_rest
            newV = alpha - self.eTC * (alpha - V)
        if self.refractory_possible:
            active = self.rt <= 0
            newV = np.where(active, newV, V)
            self.rt = np.where(active, self.rt, self.rt - 1)
        fired = np.flatnonzero(newV >= self._v_thresh)
        if fired.size:
            vr = self._v_reset
            newV[fired] = vr if np.isscalar(vr) else vr[fired]
            if self.refractory_possible:
                tr = self.T_ref
                self.rt[fired] = tr if np.isscalar(tr) else tr[fired]
        self.V = newV
        if self.fixed:
            self.Ie = fx.mul_ku(Ie, self.dec_e)
            self.Ii = fx.mul_ku(Ii, self.dec_i) if Ii.any() else Ii
        else:
            self.Ie = Ie * self.dec_e
            self.Ii = Ii * self.dec_i
        return fired

    def current(self, tick: int) -> dict:
        """State at the start of tick `tick` as PyNN recording values (the
        final sample of a recording)."""
        ie, ii = self.peek_inputs(tick)
        e, i = self.gsyn(ie, ii)
        return {"v": self.v_float(self.V), "gsyn_exc": e, "gsyn_inh": i}


# --------------------------------------------------------------------------- synapses

class SynapseBlock:
    """All synapses from one group to one neuron group's receptor, rows by
    presynaptic index (CSR): target index, weight (ring units in fixed mode,
    nA / uS in float64 mode) and delay in ticks. Stored as int32 where the
    values fit (the gather per tick is memory-bound)."""

    def __init__(self, pre: Group, post: NeuronGroup, receptor: int, pre_idx, post_idx, weights, delays):
        self.pre, self.post, self.receptor = pre, post, receptor
        pre_idx = np.asarray(pre_idx, dtype=np.int64)
        order = np.argsort(pre_idx, kind="stable")
        self.indptr = np.zeros(pre.n + 1, dtype=np.int64)
        np.cumsum(np.bincount(pre_idx, minlength=pre.n), out=self.indptr[1:])
        small = len(pre_idx) < 2 ** 31 - 1 and post.n < 2 ** 31 - 1
        self.idx_dtype = np.int32 if small else np.int64
        self.target = np.asarray(post_idx, dtype=self.idx_dtype)[order]
        w = np.asarray(weights)[order]
        self.weight = w.astype(np.int32) if (np.issubdtype(w.dtype, np.integer) and small) else w
        # one weight for the whole block (integer ring units): count the hits instead of summing weights
        self.const_weight = (int(w[0]) if w.size and np.issubdtype(w.dtype, np.integer) and (w == w[0]).all()
                             else None)
        d = np.asarray(delays, dtype=np.int64)[order]
        self.max_delay = int(d.max()) if d.size else 1
        self.const_delay = int(d[0]) if d.size and (d == d[0]).all() else None
        self.delay = d.astype(np.int32) if small else d

    def __len__(self) -> int:
        return len(self.target)

    def rows(self, idx: np.ndarray):
        """Positions of the synapses of presynaptic neurons `idx` (a slice
        for one neuron, else an index array built with one cumsum)."""
        ip = self.indptr
        if idx.size == 1:
            a, b = ip[idx[0]], ip[idx[0] + 1]
            return slice(a, b) if a < b else None
        starts = ip[idx]
        lens = ip[idx + 1] - starts
        nz = lens > 0
        if not nz.all():
            starts, lens = starts[nz], lens[nz]
            if not lens.size:
                return None
        tot = int(lens.sum())
        step = np.ones(tot, dtype=self.idx_dtype)
        step[0] = starts[0]
        if lens.size > 1:
            step[np.cumsum(lens[:-1])] = starts[1:] - (starts[:-1] + lens[:-1] - 1)
        return np.cumsum(step, dtype=self.idx_dtype)

    def deliver(self, idx: np.ndarray, tick: int) -> None:
        sel = self.rows(idx)
        if sel is None:
            return
        tgt = self.target[sel]
        w = self.const_weight if self.const_weight is not None else self.weight[sel]
        post = self.post
        ring = post.rings[self.receptor]
        if self.const_delay is not None:
            _scatter_add(ring[(tick + self.const_delay) & post.mask], tgt, w, post.n)
        else:
            flat = ((tick + self.delay[sel]) & post.mask).astype(np.int64) * post.n + tgt
            _scatter_add(ring.reshape(-1), flat, w, ring.size)


def _scatter_add(target: np.ndarray, idx: np.ndarray, w, size: int) -> None:
    """target[idx] += w (w an array, or one integer for every hit)."""
    dense = idx.size > 64 and idx.size * 4 > size
    if np.isscalar(w):
        if dense:
            target += np.bincount(idx, minlength=size) * w
        else:
            np.add.at(target, idx, w)
    elif dense:
        s = np.bincount(idx, weights=w, minlength=size)
        target += s.astype(target.dtype) if target.dtype != s.dtype else s
    else:
        np.add.at(target, idx, w)


# --------------------------------------------------------------------------- engine

class Engine:
    """Groups (in population order), synapse blocks, the clock."""

    def __init__(self, dt: float, mode: str):
        if mode not in MODES:
            raise EngineError(f"unknown arithmetic mode {mode!r}; choose from {', '.join(MODES)}")
        self.dt = float(dt)
        self.mode = mode
        self.tick = 0
        self.groups: list[Group] = []
        self.blocks: list[SynapseBlock] = []

    def set_blocks(self, blocks: list[SynapseBlock]) -> None:
        for g in self.groups:
            g.out_blocks = []
        self.blocks = blocks
        longest: dict[int, int] = {}
        for b in blocks:
            b.pre.out_blocks.append(b)
            longest[id(b.post)] = max(longest.get(id(b.post), 1), b.max_delay)
        for g in self.groups:
            if g.is_neuron:
                g.set_ring_length(ring_length(longest.get(id(g), 1)), self.tick)

    def propagate(self, group: Group, idx: np.ndarray, tick: int) -> None:
        for b in group.out_blocks:
            b.deliver(idx, tick)

    def inject(self, group: Group, idx: np.ndarray, stamp: int) -> None:
        """Spikes of a source arriving during tick `stamp` (>= tick - 1, so
        that every target slot stamp + delay is still ahead)."""
        idx = np.asarray(idx, dtype=np.int64)
        if idx.size == 0:
            return
        group.log_spikes(stamp, idx)
        self.propagate(group, idx, stamp)

    def step(self) -> list[tuple[Group, np.ndarray]]:
        """Compute one tick; returns (group, local indices) of every group
        that spiked, in group order."""
        t = self.tick
        out = []
        for g in self.groups:
            idx = g.update(t) if g.is_neuron else g.emit(t)
            if idx is not None and idx.size:
                out.append((g, idx))
        for g, idx in out:
            g.log_spikes(t, idx)
            if g.out_blocks:
                self.propagate(g, idx, t)
        self.tick = t + 1
        return out

    def reset(self) -> None:
        self.tick = 0
        for g in self.groups:
            g.reset()
            if g.is_neuron:
                g.reset_state()


def ticks_of_delay(delay_ms, dt: float) -> np.ndarray:
    """Delays in whole time steps the way sPyNNaker rounds them:
    rint(delay * steps per ms) (half-even: 0.35 ms at 0.1 ms -> 4)."""
    return np.rint(np.asarray(delay_ms, dtype=np.float64) * (1.0 / dt)).astype(np.int64)


def tick_times(ticks, dt: float) -> np.ndarray:
    """Tick stamps as ms, without the float noise of ticks * 0.1."""
    ticks = np.asarray(ticks, dtype=np.float64)
    per_ms = 1.0 / dt
    if abs(per_ms - round(per_ms)) < 1e-9:
        return ticks / round(per_ms)
    return ticks * dt


__all__ = ["Engine", "EngineError", "NeuronGroup", "SpikeArrayGroup", "PoissonGroup", "InjectorGroup",
           "SynapseBlock", "MODES", "EXC", "INH", "COND_WEIGHT_SCALE", "ring_length", "ticks_of_delay",
           "tick_times"]
