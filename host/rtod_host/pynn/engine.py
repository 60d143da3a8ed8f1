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

Other builds (NeuronGroup: alpha / delta synapses, Izhikevich, current
sources) and STDP (PlasticBlock) follow the same order; docs/snn.md
("sPyNNaker 7.4.1's models") has their formulas. Groups of up to SMALL_N
LIF neurons take a scalar path with the same operations (_update_small).

The tick of IF_curr_exp / IF_cond_exp groups and the delivery of static
synapse blocks run in C++ (rtod_host.pynn.native, host/pynn_kernel), an
exact port of the numpy code here, which stays as its oracle and runs the
rest.

A spike emitted at tick t over a synapse of d ticks is added to ring slot
t + d of the target's receptor. Rings are a power of two > the largest
incoming delay long, so any integer delay works (sPyNNaker reaches delays
beyond 16 ticks with delay-extension cores; the arithmetic is the same).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..snn import fixed as fx
from . import native as _native
from . import plasticity as _P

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
LIF_KEYS = ("tau_m", "cm", "tau_refrac", "v_rest", "v_reset", "v_thresh", "i_offset")
IZK_KEYS = ("a", "b", "c", "d", "i_offset")
# Izhikevich constants of neuron_model_izh_impl.h as s16.15
IZK_MAGIC = 0.040008544921875  # "0.04", one ulp larger, as sPyNNaker has it
IZK_MAGIC_RAW = 1311
IZK_140_RAW = 140 << 15
IZK_5_RAW = 5 << 15
# REAL_CONST(1.85): 60620 (truncated), the word found in the literal pools of
# IZK_curr_exp.aplx and IZK_cond_exp.aplx (and in no non-Izhikevich binary), next
# to 1311 (IZK_MAGIC_RAW); 60621 (rounded) is in none of them
IZK_TQ_OFFSET_RAW = 60620
IZK_THRESHOLD_MV = 30.0  # sPyNNaker's Izhikevich: static threshold 30 mV
IZK_THRESHOLD_RAW = 30 << 15


POISSON_BLOCK = 4096  # Poisson counts drawn ahead per population (elements)
SMALL_N = 16  # neuron groups up to this size take the scalar tick path (NeuronGroup._update_small)
_ZERO_IDX = np.zeros(1, dtype=np.int64)
_ZERO_IDX.flags.writeable = False
_NO_SPIKES = np.zeros(0, dtype=np.int64)
_NO_SPIKES.flags.writeable = False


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
        if k not in keys:
            continue
        col = _column(params, k, n)
        if (col <= 0).any():
            raise EngineError(f"population {label!r}: {k} must be > 0, got {col[col <= 0][0]}")
        if k.startswith("tau_syn") and (col >= 32768 * dt).any():
            raise EngineError(f"population {label!r}: {k} = {col.max()} ms is too long for the time step "
                              f"{dt} ms on the chip (need < {32768 * dt})")
    if "tau_refrac" not in keys:
        return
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


def _sorted_unique(idx: np.ndarray) -> np.ndarray:
    """np.unique(idx) without its sort (or hash) when idx is ascending
    already, as a tick's spikes mostly are (np.unique of 3 000 indices costs
    ~0.2 ms, a tenth of a 100 000-neuron tick)."""
    if idx.size < 2:
        return np.array(idx, dtype=np.int64)
    d = idx[1:] > idx[:-1]
    if d.all():
        return np.array(idx, dtype=np.int64)
    if (idx[1:] >= idx[:-1]).all():
        return np.array(idx[np.concatenate(([True], d))], dtype=np.int64)
    return np.unique(idx)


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
            self.spike_log.append((tick, _sorted_unique(idx)))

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
        self.uniform_window = True
        self._window = (0, 0)
        self._block = None  # counts drawn ahead (rows of n), see _draw
        self._pos = 0

    # The counts are drawn POISSON_BLOCK at a time: numpy draws an array
    # element by element from the same stream, so a (rows, n) block is the
    # same numbers as `rows` draws of n (tested); before the rates change the
    # generator is put back where drawing tick by tick would have left it.
    def _draw(self):
        blk = self._block
        if blk is None or self._pos >= len(blk):
            rows = max(1, POISSON_BLOCK // self.n)
            self._block_state = self.rng.bit_generator.state
            counts = self.rng.poisson(self.lam, size=(rows, self.n))
            blk = self._block = counts.reshape(-1).tolist() if self.n == 1 else counts
            self._pos = 0
        row = blk[self._pos]
        self._pos += 1
        return row

    def _discard_block(self) -> None:
        blk = self._block
        if blk is not None and self._pos < len(blk):
            self.rng.bit_generator.state = self._block_state
            if self._pos:
                self.rng.poisson(self.lam, size=(self._pos, self.n))
        self._block = None
        self._pos = 0

    def set_parameters(self, params: dict) -> None:
        n = self.n
        rate = _column(params, "rate", n)
        start = _column(params, "start", n)
        dur = _column(params, "duration", n)
        for name, col in (("rate", rate), ("start", start), ("duration", dur)):
            if not np.isfinite(col).all() or (col < 0).any():
                raise EngineError(f"population {self.label!r}: {name} must be finite and >= 0")
        self._discard_block()
        self.lam = rate * self.dt / 1000.0
        self.start = np.rint(start / self.dt).astype(np.int64)
        self.stop = self.start + np.rint(np.minimum(dur, 1e15) / self.dt).astype(np.int64)
        self.uniform_window = bool((self.start == self.start[0]).all() and (self.stop == self.stop[0]).all())
        self._window = (int(self.start[0]), int(self.stop[0]))

    def set_rates(self, pairs) -> None:
        """Live rate control: new rates (Hz) for some neurons from this tick on."""
        self._discard_block()
        lam = np.array(self.lam, dtype=np.float64, copy=True)
        for i, r in pairs:
            lam[int(i)] = float(r) * self.dt / 1000.0
        self.lam = lam

    def emit(self, tick: int):
        if self.uniform_window:
            w0, w1 = self._window
            if not (w0 <= tick < w1):
                return None
            counts = self._draw()
            if self.n == 1:
                if not counts:
                    return None
                return _ZERO_IDX if counts == 1 else np.zeros(counts, dtype=np.int64)
        else:
            active = (self.start <= tick) & (tick < self.stop)
            counts = np.where(active, self._draw(), 0)
        idx = np.flatnonzero(counts)
        if idx.size == 0:
            return None
        c = counts[idx]
        return idx if (c == 1).all() else np.repeat(idx, c)

    def reset(self) -> None:
        super().reset()
        self.rng = np.random.Generator(np.random.PCG64(self.seed))
        self._block = None
        self._pos = 0


class InjectorGroup(Group):
    """SpikeInjector: fires only when a live connection (or the host stack's
    adapter) injects; see Engine.inject."""


# --------------------------------------------------------------------------- neurons

class NeuronGroup(Group):
    """One population of neurons of one sPyNNaker build:

    - `model` (input type): "curr" (current) or "cond" (conductance: the
      synaptic state holds g x 1024, g = state >> 10 is used);
    - `neuron`: "lif" (IF_*) or "izk" (Izhikevich, sPyNNaker's RK2 midpoint);
    - `syn` (synapse shaping): "exp", "alpha" or "delta".

    IF_curr_exp is ("curr", "lif", "exp"); the other builds are listed in
    rtod_host.pynn.standardmodels and docs/snn.md."""

    is_neuron = True

    def __init__(self, n: int, label: str, model: str, mode: str, dt: float, neuron: str = "lif",
                 syn: str = "exp"):
        super().__init__(n, label)
        if mode not in MODES:
            raise EngineError(f"unknown arithmetic mode {mode!r}; choose from {', '.join(MODES)}")
        if model not in ("curr", "cond") or neuron not in ("lif", "izk") or syn not in ("exp", "alpha", "delta"):
            raise EngineError(f"unknown neuron build {model!r}/{neuron!r}/{syn!r}")
        self.model = model
        self.neuron = neuron
        self.syn = syn
        self.mode = mode
        self.dt = dt
        self.fixed = mode == "fixed"
        self.shift = [0, 0]  # ring-buffer left shifts (fixed mode)
        dtype = np.int64 if self.fixed else np.float64
        self.dtype = dtype
        self.rings = np.zeros((2, 2, n), dtype=dtype)
        self.mask = 1
        self.V = np.zeros(n, dtype=dtype)
        self.U = np.zeros(n, dtype=dtype)  # Izhikevich recovery variable
        self.Ie = np.zeros(n, dtype=dtype)  # exp: synaptic state; delta: this tick's input
        self.Ii = np.zeros(n, dtype=dtype)
        # alpha synapses: per receptor the linear buffer, the exponential buffer and the last input
        self.lin = [np.zeros(n, dtype=dtype), np.zeros(n, dtype=dtype)]
        self.ex = [np.zeros(n, dtype=dtype), np.zeros(n, dtype=dtype)]
        self.q = [np.zeros(n, dtype=dtype), np.zeros(n, dtype=dtype)]
        self.rt = np.zeros(n, dtype=np.int64)
        self.h = None  # Izhikevich: this tick's integration step (raw accum or ms)
        self.sources: list = []  # current sources injected into this group: (source, local indices)
        self.probe: Callable | None = None  # called with (tick, V, gsyn_exc) of neuron 0
        self.fast_input = -1
        self.small = False
        self._nat = None  # the C++ kernel's group (rtod_host.pynn.native), False: numpy; None: not decided
        for var in ("v", "gsyn_exc", "gsyn_inh") + (("u",) if neuron == "izk" else ()):
            self.signals[var] = SignalLog()

    @property
    def keys(self) -> tuple:
        base = IZK_KEYS if self.neuron == "izk" else LIF_KEYS
        syn = () if self.syn == "delta" else ("tau_syn_E", "tau_syn_I")
        return base + syn + (("e_rev_E", "e_rev_I") if self.model == "cond" else ())

    # ---- parameters and state
    def set_parameters(self, params: dict) -> None:
        n, label = self.n, self.label
        keys = self.keys
        check_cell_parameters(params, n, label, self.dt, keys)
        if self.neuron == "lif":
            self._lif_constants(params)
            other = ("v_rest", "v_reset", "v_thresh", "i_offset")
        else:
            other = ("a", "b", "c", "d", "i_offset")
            self.refractory_possible = False
            self.R = 0
        self._syn_constants(params)
        if self.model == "cond":
            other = other + ("e_rev_E", "e_rev_I")
        for k in other:
            col = _column(params, k, n)
            val = _encode_column(col, k, label) if self.fixed else np.array(col, dtype=np.float64)
            setattr(self, "_" + k, _scalar_or_array(val))
        if self.neuron == "izk":
            self._v_thresh = IZK_THRESHOLD_RAW if self.fixed else IZK_THRESHOLD_MV
            self.reset_h = fx.encode(self.dt) if self.fixed else self.dt
            # after a spike the next step (only) is 1.85 x longer: sPyNNaker's threshold correction
            self.spiked_h = fx.mul_kk(self.reset_h, IZK_TQ_OFFSET_RAW) if self.fixed else self.dt * 1.85
            if self.h is None:
                self.h = np.full(n, self.reset_h, dtype=self.dtype)
        self.fast_input = -1
        if self.fixed and self.neuron == "lif":
            # |input| <= fast_input and |V| < 2**29 keep every intermediate of the
            # update inside int32 (|alpha| <= 2**29, |alpha - V| < 2**30,
            # exp_TC <= 1.0): then no add/sub can wrap and update() may skip the
            # per-operation 32-bit wrapping (the reference backend's fast path)
            r = int(np.max(np.abs(np.asarray(self.R))))
            vr = int(np.max(np.abs(np.asarray(self._v_rest))))
            self.fast_input = ((FAST_V - vr) << 15) // max(r, 1) if vr < FAST_V else -1
        self._prepare_small()
        self._nat = None  # the kernel takes the new constants at the next tick

    def _lif_constants(self, params: dict) -> None:
        n = self.n
        keys = ("tau_m", "cm", "tau_refrac")
        times = np.stack([_column(params, k, n) for k in keys], axis=1)
        uniq, inv = np.unique(times, axis=0, return_inverse=True)
        rows = []
        for row in uniq:
            cell = dict(zip(keys, (float(x) for x in row)), tau_syn_E=1.0, tau_syn_I=1.0)
            if self.fixed:
                cell.update(v_rest=0.0, v_reset=0.0, v_thresh=0.0, i_offset=0.0)
                c = fx.chip_constants(cell, 0.0, self.dt, 1)
                rows.append((c.R_raw, c.exp_TC_raw, c.T_refract))
            else:
                c = fx.ideal_constants(cell, 0.0, self.dt)
                rows.append((c.R, c.exp_TC, c.T_refract))
        table = np.asarray(rows, dtype=np.int64 if self.fixed else np.float64)[inv.reshape(-1)]
        self.R = _scalar_or_array(table[:, 0])
        self.eTC = _scalar_or_array(table[:, 1])
        self.T_ref = _scalar_or_array(table[:, 2].astype(np.int64))
        self.refractory_possible = bool(np.any(np.asarray(self.T_ref) > 0))

    def _syn_constants(self, params: dict) -> None:
        """Per receptor: exp (decay, init), alpha (decay, dt / tau^2); delta:
        the input scale 1 / dt."""
        n, dt = self.n, self.dt
        self.dec = [0, 0]
        self.init = [0, 0]
        if self.syn == "delta":
            self.delta_scale = fx.kdivk(fx.ACCUM_ONE, fx.encode(dt)) if self.fixed else 1.0 / dt
            return
        for r, key in ((EXC, "tau_syn_E"), (INH, "tau_syn_I")):
            col = _column(params, key, n)
            uniq, inv = np.unique(col, return_inverse=True)
            dec, init = [], []
            for tau in uniq:
                if self.fixed:
                    if self.syn == "exp":
                        d, i = fx.synapse_decay_init(fx.encode(float(tau)), fx.encode(dt))
                    else:
                        d, i = alpha_decay_init(fx.encode(float(tau)), fx.encode(dt))
                else:
                    d = math.exp(-dt / tau)
                    i = (tau / dt) * (1.0 - d) if self.syn == "exp" else dt / (tau * tau)
                dec.append(d)
                init.append(i)
            dt_ = np.int64 if self.fixed else np.float64
            self.dec[r] = _scalar_or_array(np.asarray(dec, dtype=dt_)[inv.reshape(-1)])
            self.init[r] = _scalar_or_array(np.asarray(init, dtype=dt_)[inv.reshape(-1)])
        # names kept for the IF_curr_exp code paths and tests
        self.dec_e, self.dec_i = self.dec
        self.init_e, self.init_i = self.init

    def set_state(self, v=None, isyn_exc=None, isyn_inh=None, u=None, idx=None) -> None:
        """Set state variables (PyNN units: mV, nA or uS) for all neurons or `idx`."""
        sel = slice(None) if idx is None else idx
        # the chip holds a conductance x 1024 (COND_WEIGHT_SCALE); float64 holds it as is
        scale = COND_WEIGHT_SCALE if (self.model == "cond" and self.fixed) else 1.0
        syn_e = self.Ie if self.syn != "alpha" else None
        syn_i = self.Ii if self.syn != "alpha" else None
        for name, arr, value, k in (("v", self.V, v, 1.0), ("u", self.U, u, 1.0), ("isyn_exc", syn_e, isyn_exc, scale),
                                    ("isyn_inh", syn_i, isyn_inh, scale)):
            if value is None or arr is None:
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
        for r in (EXC, INH):
            self.lin[r][:] = 0
            self.ex[r][:] = 0
            self.q[r][:] = 0
        if self.neuron == "izk" and self.h is not None:
            self.h[:] = self.reset_h
        for src, _idx in self.sources:
            src.reset()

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

    # ---- synaptic input
    def _ring_input(self, x: np.ndarray, r: int):
        """A ring slot as the accum input the chip adds (kbits(slot << shift))."""
        if self.fixed:
            return np.minimum(x, RING_MAX) << self.shift[r]
        return x

    def _add_input(self, r: int, x: np.ndarray) -> None:
        inp = self._ring_input(x, r)
        f = self.fixed
        if self.syn == "exp":
            name = "Ie" if r == EXC else "Ii"
            cur = getattr(self, name)
            setattr(self, name, fx.wrap32(cur + fx.mul_ku(inp, self.init[r])) if f else cur + inp * self.init[r])
        elif self.syn == "delta":
            name = "Ie" if r == EXC else "Ii"
            cur = getattr(self, name)
            setattr(self, name, fx.wrap32(cur + inp) if f else cur + inp)
        else:
            # sPyNNaker's alpha synapse: only a positive input counts; it
            # becomes the buffer's q, the exponential buffer restarts at
            # decayed + 1, and the linear buffer is rescaled by 1 - 1/exp_buff
            m = inp > 0
            if not m.any():
                return
            lin, ex, q, d, k = self.lin[r], self.ex[r], self.q[r], self.dec[r], self.init[r]
            q[m] = inp[m]
            if f:
                ex_new = fx.wrap32(fx.mul_ku(ex, d) + fx.ACCUM_ONE)
                tmp = fx.ACCUM_ONE - _kdivk_array(fx.ACCUM_ONE, ex_new)
                lin_new = fx.mul_kk(fx.wrap32(lin + fx.mul_kk(inp, k)), tmp)
            else:
                ex_new = ex * d + 1.0
                tmp = 1.0 - 1.0 / ex_new
                lin_new = (lin + inp * k) * tmp
            ex[m] = ex_new[m] if np.ndim(ex_new) else ex_new
            lin[m] = lin_new[m] if np.ndim(lin_new) else lin_new

    def syn_values(self):
        """The synaptic values (exc, inh) the neuron sees this tick, as the
        chip holds them (before the conductance >> 10)."""
        if self.syn != "alpha":
            return self.Ie, self.Ii
        if self.fixed:
            return fx.mul_kk(self.lin[EXC], self.ex[EXC]), fx.mul_kk(self.lin[INH], self.ex[INH])
        return self.lin[EXC] * self.ex[EXC], self.lin[INH] * self.ex[INH]

    def _shape(self) -> None:
        f = self.fixed
        if self.syn == "exp":
            if f:
                self.Ie = fx.mul_ku(self.Ie, self.dec[EXC])
                self.Ii = fx.mul_ku(self.Ii, self.dec[INH]) if self.Ii.any() else self.Ii
            else:
                self.Ie = self.Ie * self.dec[EXC]
                self.Ii = self.Ii * self.dec[INH]
        elif self.syn == "delta":
            self.Ie = np.zeros_like(self.Ie)
            self.Ii = np.zeros_like(self.Ii)
        else:
            for r in (EXC, INH):
                if f:
                    self.lin[r] = fx.wrap32(self.lin[r] + fx.mul_kk(self.q[r], self.init[r]))
                    self.ex[r] = fx.mul_ku(self.ex[r], self.dec[r])
                else:
                    self.lin[r] = self.lin[r] + self.q[r] * self.init[r]
                    self.ex[r] = self.ex[r] * self.dec[r]

    def peek_inputs(self, tick: int):
        """Synaptic values after tick `tick`'s input, without consuming it."""
        k = tick & self.mask
        saved = (self.Ie, self.Ii, [a.copy() for a in self.lin], [a.copy() for a in self.ex],
                 [a.copy() for a in self.q])
        for r in (EXC, INH):
            x = self.rings[r, k]
            if x.any():
                self._add_input(r, x)
        out = self.syn_values()
        out = (np.array(out[0], copy=True), np.array(out[1], copy=True))
        self.Ie, self.Ii, self.lin, self.ex, self.q = saved
        return out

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
        if self.neuron == "izk" and sig["u"].wants(tick):
            sig["u"].add(tick, self.v_float(self.U))
        ge = sig["gsyn_exc"].wants(tick)
        gi = sig["gsyn_inh"].wants(tick)
        if ge or gi:
            e, i = self.gsyn(ie, ii)
            if ge:
                sig["gsyn_exc"].add(tick, e)
            if gi:
                sig["gsyn_inh"].add(tick, i)

    def _source_offset(self, tick: int):
        """Sum of the injected current sources at this tick (raw accum or nA)."""
        total = None
        for src, idx in self.sources:
            val = src.value(tick, self.fixed, len(idx))
            if val is None:
                continue
            if total is None:
                total = np.zeros(self.n, dtype=self.dtype)
            total[idx] += val
        if total is not None and self.fixed:
            total = fx.wrap32(total)
        return total

    # ---- the scalar tick path (small groups)
    def _prepare_small(self) -> None:
        """Per-neuron constants as Python numbers for _update_small: a tick of
        a few neurons costs far less in plain Python than in numpy calls
        (numpy's per-call overhead dominates below ~16 neurons). The same
        operations in the same order, so the results are bit for bit those
        of the array path (a test runs both)."""
        self.small = (self.n <= SMALL_N and self.neuron == "lif" and self.syn == "exp")
        self._logs = tuple(self.signals.values())
        if not self.small:
            return
        n = self.n

        def col(x, dtype=None):
            a = np.broadcast_to(np.asarray(x), (n,))
            return a.tolist()

        cond = self.model == "cond"
        self._sp = list(zip(col(self.R), col(self.eTC), col(self.T_ref), col(self._v_rest), col(self._v_reset),
                            col(self._v_thresh), col(self._i_offset), col(self.init[EXC]), col(self.init[INH]),
                            col(self.dec[EXC]), col(self.dec[INH]),
                            col(self._e_rev_E if cond else 0), col(self._e_rev_I if cond else 0)))

    def _update_small(self, tick: int) -> np.ndarray:
        k = tick & self.mask
        rings = self.rings
        V, Ie, Ii, rt = self.V, self.Ie, self.Ii, self.rt
        for s in self._logs:
            if s.idx.size and tick % s.step == 0:
                ie, ii = self.peek_inputs(tick)
                self.sample(tick, V, ie, ii)
                break
        fixed = self.fixed
        cond = self.model == "cond"
        lim = self.fast_input
        fired = None
        slot_e, slot_i = rings[EXC, k], rings[INH, k]
        w32 = fx.wrap32
        mkk = fx.mul_kk
        probe = self.probe
        for i, (R, eTC, T_ref, v_rest, v_reset, v_thresh, i_off, init_e, init_i, dec_e, dec_i, E_e,
                E_i) in enumerate(self._sp):
            x_e, x_i = slot_e[i], slot_i[i]
            ie, ii, v = Ie[i].item(), Ii[i].item(), V[i].item()
            if fixed:
                if x_e:
                    x_e = x_e.item()
                    slot_e[i] = 0
                    ie = w32(ie + (((x_e if x_e < RING_MAX else RING_MAX) << self.shift[EXC]) * init_e >> 32))
                if x_i:
                    x_i = x_i.item()
                    slot_i[i] = 0
                    ii = w32(ii + (((x_i if x_i < RING_MAX else RING_MAX) << self.shift[INH]) * init_i >> 32))
                if probe is not None and i == 0:
                    probe(tick, v / fx.ACCUM_ONE, ((ie >> COND_SHIFT) if cond else ie) / fx.ACCUM_ONE)
                if rt[i] <= 0:
                    if cond:
                        exc, inh = conductance_input(ie, ii, v, E_e, E_i)
                        inp = w32(w32(exc - inh) + i_off)
                    else:
                        inp = ie - ii + i_off
                    if -lim <= inp <= lim and -FAST_V < v < FAST_V:
                        # inside the box of set_parameters nothing can wrap
                        alpha = ((inp * R) >> 15) + v_rest
                        nv = alpha - ((eTC * (alpha - v)) >> 15)
                    else:
                        inp = w32(inp)
                        alpha = w32(mkk(inp, R) + v_rest)
                        nv = w32(alpha - mkk(eTC, w32(alpha - v)))
                else:
                    nv = v
                    rt[i] -= 1
                if ie or x_e:
                    Ie[i] = (ie * dec_e) >> 32
                if ii or x_i:
                    Ii[i] = (ii * dec_i) >> 32
            else:
                if x_e:
                    slot_e[i] = 0
                    ie = ie + x_e.item() * init_e
                if x_i:
                    slot_i[i] = 0
                    ii = ii + x_i.item() * init_i
                if probe is not None and i == 0:
                    probe(tick, float(v), float(ie))
                if rt[i] <= 0:
                    if cond:
                        inp = (ie * (E_e - v) - (-(ii * (E_i - v)))) + i_off
                    else:
                        inp = (ie - ii) + i_off
                    alpha = inp * R + v_rest
                    nv = alpha - eTC * (alpha - v)
                else:
                    nv = v
                    rt[i] -= 1
                Ie[i] = ie * dec_e
                Ii[i] = ii * dec_i
            if nv >= v_thresh:
                nv = v_reset
                if T_ref > 0:
                    rt[i] = T_ref
                fired = [i] if fired is None else fired + [i]
            V[i] = nv
        return _NO_SPIKES if fired is None else np.asarray(fired, dtype=np.int64)

    # ---- one tick
    def update(self, tick: int) -> np.ndarray:
        if self.small and not self.sources:
            return self._update_small(tick)
        nat = self._nat
        if nat is None:
            nat = self._nat = _native.lif_kernel(self)
        if nat:
            return _native.lif_tick(self, nat, tick)
        k = tick & self.mask
        rings = self.rings
        for r in (EXC, INH):
            x = rings[r, k]
            if x.any():
                self._add_input(r, x)
                x[:] = 0
        V = self.V
        se, si = self.syn_values()
        self.sample(tick, V, se, si)
        if self.probe is not None:
            e, _ = self.gsyn(se[:1], si[:1])
            self.probe(tick, float(self.v_float(V[:1])[0]), float(e[0]))
        cs = self._source_offset(tick) if self.sources else None
        f = self.fixed
        # input type: current, current x 1/dt (delta), or conductance
        if self.model == "cond":
            if f:
                exc, inh = conductance_input(se, si, V, self._e_rev_E, self._e_rev_I)
            else:
                exc = se * (self._e_rev_E - V)
                inh = -(si * (self._e_rev_I - V))
        elif self.syn == "delta":
            exc = fx.mul_kk(se, self.delta_scale) if f else se * self.delta_scale
            inh = fx.mul_kk(si, self.delta_scale) if f else si * self.delta_scale
        else:
            exc, inh = se, si
        if self.neuron == "izk":
            newV = self._izk_update(exc, inh, cs)
        else:
            newV = self._lif_update(V, exc, inh, cs)
        fired = np.flatnonzero(newV >= self._v_thresh)
        if self.neuron == "izk":
            self.h = np.full(self.n, self.reset_h, dtype=self.dtype)
        if fired.size:
            if self.neuron == "izk":
                c = self._c
                newV[fired] = c if np.isscalar(c) else c[fired]
                d = self._d
                self.U[fired] = (fx.wrap32(self.U[fired] + (d if np.isscalar(d) else d[fired])) if f
                                 else self.U[fired] + (d if np.isscalar(d) else d[fired]))
                self.h[fired] = self.spiked_h
            else:
                vr = self._v_reset
                newV[fired] = vr if np.isscalar(vr) else vr[fired]
                if self.refractory_possible:
                    tr = self.T_ref
                    self.rt[fired] = tr if np.isscalar(tr) else tr[fired]
        self.V = newV
        self._shape()
        return fired

    def _lif_update(self, V, exc, inh, cs):
        f = self.fixed
        newV = None
        if f:
            inp = exc - inh + self._i_offset  # exact in int64; wrapped below unless inside the fast box
            if self.model == "cond":
                inp = fx.wrap32(fx.wrap32(exc - inh) + self._i_offset)
            if cs is not None:
                inp = fx.wrap32(fx.wrap32(inp) + cs)
            lim = self.fast_input
            if inp.max() <= lim and inp.min() >= -lim and V.max() < FAST_V and V.min() > -FAST_V:
                alpha = ((inp * self.R) >> 15) + self._v_rest
                newV = alpha - ((self.eTC * (alpha - V)) >> 15)
            else:
                inp = fx.wrap32(inp)
                alpha = fx.add(fx.mul_kk(inp, self.R), self._v_rest)
                newV = fx.sub(alpha, fx.mul_kk(self.eTC, fx.sub(alpha, V)))
        else:
            inp = (exc - inh) + self._i_offset
            if cs is not None:
                inp = inp + cs
            alpha = inp * self.R + self._v_rest
            newV = alpha - self.eTC * (alpha - V)
        if self.refractory_possible:
            active = self.rt <= 0
            newV = np.where(active, newV, V)
            self.rt = np.where(active, self.rt, self.rt - 1)
        return newV

    def _izk_update(self, exc, inh, cs):
        """sPyNNaker's Izhikevich step (rk2 midpoint, neuron_model_izh_impl.h):
        input = exc - inh + i_offset (+ current sources), h = this tick's step."""
        V, U, h = self.V, self.U, self.h
        a, b = self._a, self._b
        if self.fixed:
            m, add, sub = fx.mul_kk, fx.add, fx.sub
            inp = add(sub(exc, inh), self._i_offset)
            if cs is not None:
                inp = add(inp, cs)
            pre = sub(add(IZK_140_RAW, inp), U)
            alpha = add(pre, m(add(IZK_5_RAW, m(IZK_MAGIC_RAW, V)), V))
            eta = add(V, m(h, alpha) >> 1)
            beta = m(m(h, sub(m(b, V), U)), a) >> 1
            newV = add(V, m(h, add(sub(pre, beta), m(add(IZK_5_RAW, m(IZK_MAGIC_RAW, eta)), eta))))
            self.U = add(U, m(m(a, h), add(sub(-U, beta), m(b, eta))))
        else:
            inp = exc - inh + self._i_offset
            if cs is not None:
                inp = inp + cs
            pre = 140.0 + inp - U
            alpha = pre + (5.0 + IZK_MAGIC * V) * V
            eta = V + 0.5 * (h * alpha)
            beta = 0.5 * (h * (b * V - U) * a)
            newV = V + h * (pre - beta + (5.0 + IZK_MAGIC * eta) * eta)
            self.U = U + a * h * (-U - beta + b * eta)
        return np.array(newV, dtype=self.dtype, copy=True)

    def current(self, tick: int) -> dict:
        """State at the start of tick `tick` as PyNN recording values (the
        final sample of a recording)."""
        ie, ii = self.peek_inputs(tick)
        e, i = self.gsyn(ie, ii)
        out = {"v": self.v_float(self.V), "gsyn_exc": e, "gsyn_inh": i}
        if self.neuron == "izk":
            out["u"] = self.v_float(self.U)
        return out


def conductance_input(g_exc, g_inh, V, e_rev_E, e_rev_I):
    """sPyNNaker's conductance input type in s16.15 (numbers or arrays): the
    synaptic states hold g x 1024, so g = state >> 10; excitatory
    g_e (E_e - V); inhibitory (-g_i) (E_i - V) - the chip negates the
    conductance *before* the flooring multiply (disassembled 7.4.1
    IF_cond_exp.aplx, issue 24), which differs from -(g_i (E_i - V)) by one
    LSB in most cases. The neuron then takes exc - inh."""
    exc = fx.mul_kk(g_exc >> COND_SHIFT, fx.sub(e_rev_E, V))
    inh = fx.mul_kk(-(g_inh >> COND_SHIFT), fx.sub(e_rev_I, V))
    return exc, inh


def _kdivk_array(a: int, b: np.ndarray) -> np.ndarray:
    """kdivk(a, b) elementwise (b > 0): floor((a << 15) / b)."""
    b = np.asarray(b, dtype=np.int64)
    safe = np.where(b == 0, 1, b)
    return fx.wrap32(np.where(b == 0, fx.INT32_MAX, (int(a) << 15) // safe))


def alpha_decay_init(tau_raw: int, dt_raw: int) -> tuple[int, int]:
    """sPyNNaker's alpha synapse constants (synapse_types_alpha_impl.h):
    decay = expulr(-kdivk(dt, tau)), dt_divided_by_tau_sqr = kdivk(dt, tau x tau)
    (kept through a u0.32 variable, which for values < 1 is exact)."""
    decay = fx.expulr(-fx.kdivk(dt_raw, tau_raw))
    tt = fx.mul_kk(tau_raw, tau_raw)
    if tt <= 0:
        raise EngineError("tau_syn of an alpha synapse is too small for s16.15 (tau^2 = 0)")
    return decay, fx.kdivk(dt_raw, tt)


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
        self._nat = None  # the C++ kernel's block (rtod_host.pynn.native), False: numpy; None: not decided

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
        nat = self._nat
        if nat is None:
            nat = self._nat = _native.synapse_kernel(self)
        if nat:
            post = self.post
            nat.deliver(idx, tick, post.rings[self.receptor], post.mask)
            return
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


class PlasticBlock(SynapseBlock):
    """The synapses of one STDP projection into one neuron group's receptor
    (rtod_host.pynn.plasticity): weights change at each presynaptic spike,
    before they are added to the ring buffer. `rows` maps the block's
    synapses (in block order) back to the projection's connections."""

    def __init__(self, pre, post, receptor, pre_idx, post_idx, weights, delays, rule, rows):
        super().__init__(pre, post, receptor, pre_idx, post_idx, weights, delays)
        order = np.argsort(np.asarray(pre_idx, dtype=np.int64), kind="stable")
        self.rows = np.asarray(rows)[order]
        self.rule = rule
        self.const_weight = None
        self.weight = np.asarray(self.weight, dtype=np.int64)
        self.initial_weight = self.weight.copy()
        self._target_list = self.target.tolist()
        self._delay_list = self.delay.tolist()
        self.reset()

    def reset(self) -> None:
        self.weight = self.initial_weight.copy()
        self.pre_time = [0] * self.pre.n
        self.pre_trace = [0] * self.pre.n
        self.post_times = [[] for _ in range(self.post.n)]
        self.post_traces = [[] for _ in range(self.post.n)]

    def post_spike(self, idx: np.ndarray, tick: int) -> None:
        """Post neurons `idx` spiked at `tick`: extend their histories with
        the new post trace (decayed previous + 1.0)."""
        rule = self.rule
        for p in np.unique(idx).tolist():
            times, traces = self.post_times[p], self.post_traces[p]
            last_t, last_tr = (times[-1], traces[-1]) if times else (0, 0)
            tr = _P.mul16(last_tr, rule.decay_minus(tick - last_t)) + _P.STDP_ONE
            times.append(tick)
            traces.append(_int16(tr))

    def deliver(self, idx: np.ndarray, tick: int) -> None:
        rule = self.rule
        post = self.post
        ring = post.rings[self.receptor]
        mask = post.mask
        shift = rule.shift
        ip = self.indptr
        w = self.weight
        tgt, dly = self._target_list, self._delay_list
        for i in idx.tolist():
            last_t, last_tr = self.pre_time[i], self.pre_trace[i]
            new_tr = _int16(_P.mul16(last_tr, rule.decay_plus(tick - last_t)) + _P.STDP_ONE)
            self.pre_time[i], self.pre_trace[i] = tick, new_tr
            for j in range(ip[i], ip[i + 1]):
                p, d = tgt[j], dly[j]
                acc = int(w[j]) << shift
                times, traces = self.post_times[p], self.post_traces[p]
                begin = max(last_t - d, 0)
                end = max(tick - d, 0)
                prev = None
                for k in range(len(times)):
                    tp = times[k]
                    if tp <= begin:
                        prev = k
                        continue
                    if tp > end:
                        break
                    dt_pre = tp + d - last_t
                    if dt_pre > 0:
                        acc = rule.potentiate(acc, _P.mul16(last_tr, rule.decay_plus(dt_pre)))
                    prev = k
                if prev is not None:
                    dt_post = tick - (times[prev] + d)
                    if dt_post > 0:
                        acc = rule.depress(acc, _P.mul16(traces[prev], rule.decay_minus(dt_post)))
                new_w = min(max(acc >> shift, 0), RING_MAX)
                w[j] = new_w
                ring[(tick + d) & mask, p] += new_w


def _int16(x: int) -> int:
    return ((int(x) + 0x8000) & 0xFFFF) - 0x8000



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
        self.plastic_by_post: dict[int, list] = {}

    def set_blocks(self, blocks: list[SynapseBlock]) -> None:
        for g in self.groups:
            g.out_blocks = []
        self.blocks = blocks
        self.plastic_by_post: dict[int, list] = {}
        for b in blocks:
            if isinstance(b, PlasticBlock):
                self.plastic_by_post.setdefault(id(b.post), []).append(b)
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
        pbp = self.plastic_by_post
        for g, idx in out:
            g.log_spikes(t, idx)
            if pbp and id(g) in pbp:
                for b in pbp[id(g)]:
                    b.post_spike(idx, t)
            if g.out_blocks:
                self.propagate(g, idx, t)
        self.tick = t + 1
        return out

    def reset(self) -> None:
        self.tick = 0
        for b in self.blocks:
            if isinstance(b, PlasticBlock):
                b.reset()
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
