"""Backend `reference`: an in-process, steppable replica of sPyNNaker's
IF_curr_exp update (spynnaker-if-curr-exp.md), in two modes:

- `fixed`: bit-faithful integer emulation (s16.15 / u0.32, the chip's
  constants from fixed.chip_constants, floor multiplies, 32-bit wrap);
- `float64`: the same order of operations with ideal float64 constants
  (init = (tau_syn/dt)(1 - e^(-dt/tau_syn)), no quantisation).

Order inside tick t (both modes):
  1. ring slot t (input scheduled for t) -> I_exc += input * init; slot cleared;
  2. record v (before the update) and gsyn_exc (after step 1);
  3. if refract_timer <= 0: alpha = (I_exc - I_inh + i_offset) * R + v_rest;
     V = alpha - exp_TC * (alpha - V); else refract_timer -= 1;
  4. V >= v_thresh -> spike stamped t, V = v_reset, refract_timer = T_refract;
  5. I_exc *= decay.
inject() during tick t writes slot t + delay_ticks.

The single-neuron `step` is a closure over local ints (no attribute access,
no numpy): it is on the emulator's hot path. When the state is quiescent
(no pending input, I_exc = 0 and V a fixed point of the update) ticks are
skipped arithmetically - the result is identical, only faster.
`run_idle(n)` computes n ticks without input in one call (the scheduler's
bulk host ticks), stopping at the first that spikes: (offset, neurons) or
None; at rest the remaining ticks cost one list extend.
`BatchReference` runs N independent neurons as numpy int64 / float64 arrays
with the same arithmetic.
"""
from __future__ import annotations

from array import array
from typing import Iterable, Sequence

import numpy as np

from .base import Recording
from .fixed import ACCUM_ONE, chip_constants, encode, ideal_constants, to_float
from .network import NetworkSpec

MODES = ("fixed", "float64")


def _ring_buffer(delay_ticks: int, zero):
    """The synaptic input ring (a power of two > delay, as on the chip) and its index mask."""
    size = 1
    while size < delay_ticks + 1:
        size <<= 1
    return [zero] * size, size - 1


NO_INJECTIONS = (-1, 1)   # a neuron run's schedule without injections


def _run_native(accel, consts, state, ring, n, record, times, vs, gs, spikes, inputs, inject):
    """n ticks in one call of the native tick loop (`set_accelerator`), with
    the injections of `inject` (run_idle), recorded as the Python loop
    records them. Returns the new state (t, V, I, rt, Vq) and run_idle's
    result: None, or (tick index, [0]) for the tick that spiked (the last
    one run)."""
    t0 = state[0]
    first, period = inject if inject is not None else NO_INJECTIONS
    # the recording as raw bytes into the arrays (one copy, no int objects)
    (state,), hit, _, v_rec, g_rec = accel(consts, [state], [ring], n, record, [(first, period)], True)
    t = state[0]
    if record:
        _extend_ticks(times, t0, t)
        vs.frombytes(v_rec)
        gs.frombytes(g_rec)
        if first >= 0:
            inputs.extend(range(t0 + first, t, period))
        if hit >= 0:
            spikes.append(t - 1)
    return state, (None if hit < 0 else (hit, [0]))


def _extend_ticks(times: array, t0: int, t1: int) -> None:
    """A recording's tick stamps t0 .. t1 - 1 appended (as raw int64: a
    bulk run's thousands of ticks without an int object each)."""
    if t1 - t0 > 16:
        times.frombytes(np.arange(t0, t1, dtype=np.int64).tobytes())
    else:
        times.extend(range(t0, t1))


def _peek_native(accel, consts, state, ring, n, inject) -> int | None:
    """The offset of the first of n ticks (run as run_idle runs them) that
    spikes, or None; on a copy of the ring, the state left as it is."""
    hit = accel(consts, [state], [list(ring)], n, False, [inject if inject is not None else NO_INJECTIONS])[1]
    return None if hit < 0 else hit


def _peek_native_all(accel, consts, state, ring, n, inject, limit) -> list[int]:
    """The offsets of the first `limit` of n ticks (run as run_idle runs
    them, the injector on its schedule throughout) that spike; on copies."""
    first, period = inject if inject is not None else NO_INJECTIONS
    ring = list(ring)   # the call advances it in place
    out: list[int] = []
    off = 0
    while off < n and len(out) < limit:
        (state,), hit, _, _, _ = accel(consts, [state], [ring], n - off, False, [(first, period)])
        if hit < 0:
            break
        ran = hit + 1
        out.append(off + hit)
        off += ran
        if first >= 0:   # the schedule's next injection, from the new start
            first = first - ran if first >= ran else -(ran - first) % period
    return out


def _run_python(n, inject, inject_fn, step) -> tuple[int, list[int]] | None:
    """run_idle with injections, tick by tick (no accelerator)."""
    nxt, period = inject
    for i in range(n):
        if i == nxt:
            inject_fn()
            nxt += period
        if step():
            return (i, [0])
    return None


class ReferenceBackend:
    """base.Backend for one output neuron fed by one live injector."""

    name = "reference"

    def __init__(self, spec: NetworkSpec | None = None, mode: str = "fixed", record: bool = True):
        if mode not in MODES:
            raise ValueError(f"unknown reference mode {mode!r}; choose from {', '.join(MODES)}")
        self.spec = spec or NetworkSpec()
        self.mode = mode
        self.record = record
        self._accel = None   # set_accelerator
        # the recording, one row per tick (V and I in arrays: the native tick
        # loop hands its rows over as bytes; raw int64 in fixed mode)
        self._times = array("q")
        self._v = array("q" if mode == "fixed" else "d")
        self._g = array("q" if mode == "fixed" else "d")
        self._spikes: list[int] = []
        self._inputs: list[int] = []
        if mode == "fixed":
            self.constants = chip_constants(self.spec.cell, self.spec.weight_nA, self.spec.dt_ms,
                                            self.spec.weight_shift)
            self._build_fixed()
        else:
            self.constants = ideal_constants(self.spec.cell, self.spec.weight_nA, self.spec.dt_ms)
            self._build_float()

    # ----------------------------------------------------------------- fixed
    def _build_fixed(self) -> None:
        c = self.constants
        d = self.spec.delay_ticks
        ring, mask = _ring_buffer(d, 0)
        R, eTC, dec, init = c.R_raw, c.exp_TC_raw, c.decay_exc_raw, c.init_exc_raw
        v_rest, v_reset, v_th, i_off = c.v_rest_raw, c.v_reset_raw, c.v_thresh_raw, c.i_offset_raw
        T_ref, w_units, shift = c.T_refract, c.weight_units, c.weight_shift
        times, vs, gs, spikes, inputs = self._times, self._v, self._g, self._spikes, self._inputs
        record = self.record
        W = 0x80000000
        M = 0xFFFFFFFF
        # Fast path without per-operation 32-bit wrapping: exact whenever no
        # intermediate can leave int32. With |V| < 2**29 and |alpha| <= 2**29
        # every intermediate stays below 2**31 (|exp_TC| <= 1), and
        # |alpha| <= 2**29 holds for |I| < LI. Outside that box the slow
        # path wraps every add/sub exactly as the chip does.
        LV = 1 << 29
        LI = ((LV - abs(v_rest)) << 15) // max(R, 1) - abs(i_off)
        t = 0
        V = v_rest
        I = 0
        rt = 0
        Vq = None  # V known to be a fixed point of the update while I == 0 and no input

        def inject() -> None:
            k = (t + d) & mask
            x = ring[k] + w_units
            ring[k] = x if x < 0xFFFF else 0xFFFF  # ring buffer saturates
            if record:
                inputs.append(t)

        inject_fn = inject   # run_idle's parameter `inject` is the schedule

        def step() -> list[int]:
            nonlocal t, V, I, rt, Vq
            k = t & mask
            x = ring[k]
            if x:
                ring[k] = 0
                I += ((x << shift) * init) >> 32
                if I >= W:
                    I = ((I + W) & M) - W
            if record:
                times.append(t)
                vs.append(V)
                gs.append(I)
            tick = t
            t += 1
            if rt <= 0:
                if I == 0 and V == Vq:
                    return []  # quiescent: update leaves V as it is, I stays 0
                V0 = V
                if -LI < I < LI and -LV < V < LV:
                    alpha = (((I + i_off) * R) >> 15) + v_rest
                    V = alpha - ((eTC * (alpha - V)) >> 15)
                else:
                    inp = ((I + i_off + W) & M) - W  # I_inh is always 0 here
                    alpha = ((((inp * R) >> 15) + v_rest + W) & M) - W
                    V = ((alpha - ((eTC * (((alpha - V + W) & M) - W)) >> 15) + W) & M) - W
                if V >= v_th:
                    V = v_reset
                    rt = T_ref
                    I = (I * dec) >> 32
                    if record:
                        spikes.append(tick)
                    return [0]
                if I == 0:
                    if V == V0:
                        Vq = V
                else:
                    I = (I * dec) >> 32
                return []
            rt -= 1
            if V >= v_th:
                V = v_reset
                rt = T_ref
                I = (I * dec) >> 32
                if record:
                    spikes.append(tick)
                return [0]
            I = (I * dec) >> 32
            return []

        def get_state():
            return (t, V, I, rt)

        def put_state(nt, nV, nI, nrt):
            nonlocal t, V, I, rt, Vq
            t, V, I, rt = nt, nV, nI, nrt
            Vq = None

        consts = (R, eTC, dec, init, v_rest, v_reset, v_th, i_off, T_ref, shift, LV, LI, mask, w_units, d)

        def native_state():
            return (t, V, I, rt, Vq)

        def set_native_state(state):
            nonlocal t, V, I, rt, Vq
            t, V, I, rt, Vq = state

        def run_idle(n: int, inject: tuple[int, int] | None = None):
            """n ticks with no input but `inject` (None, or (first, period):
            the injector fires at tick offsets first, first + period, ...,
            each before its tick's update, as inject() then step()); stops
            at the first that spikes."""
            nonlocal t, V, I, rt, Vq
            accel = self._accel
            if accel is not None and (n > 1 or inject is not None):
                (t, V, I, rt, Vq), hit = _run_native(accel, consts, (t, V, I, rt, Vq), ring, n, record,
                                                     times, vs, gs, spikes, inputs, inject)
                return hit
            if inject is not None:
                return _run_python(n, inject, inject_fn, step)
            i = 0
            while i < n:
                if I == 0 and V == Vq and rt <= 0 and not any(ring):
                    # at rest: every remaining tick records the same state
                    k = n - i
                    if record:
                        _extend_ticks(times, t, t + k)
                        vs.extend([V] * k)
                        gs.extend([0] * k)
                    t += k
                    return None
                if step():
                    return (i, [0])
                i += 1
            return None

        def peek(n: int, inject: tuple[int, int] | None = None) -> int | None:
            if self._accel is None:
                return None if n <= 0 else self._peek_python(n, inject)
            return _peek_native(self._accel, consts, (t, V, I, rt, Vq), ring, n, inject)

        def peek_all(n: int, inject, limit: int) -> list[int] | None:
            if self._accel is None:
                return None
            return _peek_native_all(self._accel, consts, (t, V, I, rt, Vq), ring, n, inject, limit)

        def quiet() -> bool:
            """True when the neuron cannot spike before its next input: none
            queued, and M = max(V, alpha(I), alpha(0)) below threshold. Each
            update makes V' = alpha - floor(eTC * (alpha - V) / 2^15) with
            0 <= eTC <= 2^15, so V' <= max(V, alpha) (floor included); I
            decays towards 0 from either side, so alpha stays between
            alpha(I) and alpha(0); refractory ticks hold V. Checked only in
            the fast path's box, where the arithmetic does not wrap."""
            if any(ring) or not (-LI < I < LI and -LV < V < LV) or not (0 <= eTC <= 1 << 15):
                return False
            m = max(V, (((I + i_off) * R) >> 15) + v_rest, ((i_off * R) >> 15) + v_rest)
            return m < v_th

        # what the native tick loop takes and gives back (ReferenceBank runs
        # several neurons in one call of it)
        self._native = (consts, native_state, set_native_state)
        self.inject = inject
        self.step = step
        self.run_idle = run_idle
        self.quiet = quiet
        self._peek = peek
        self._peek_all = peek_all
        self._get_state = get_state
        self._put_state = put_state
        self._ring = ring
        self._to_v = to_float
        self._to_i = to_float

    # ----------------------------------------------------------------- float
    def _build_float(self) -> None:
        c = self.constants
        cell = self.spec.cell
        d = self.spec.delay_ticks
        ring, mask = _ring_buffer(d, 0.0)
        R, eTC, dec, init = c.R, c.exp_TC, c.decay, c.init
        v_rest, v_reset, v_th, i_off = cell["v_rest"], cell["v_reset"], cell["v_thresh"], cell["i_offset"]
        T_ref, w = c.T_refract, float(self.spec.weight_nA)
        times, vs, gs, spikes, inputs = self._times, self._v, self._g, self._spikes, self._inputs
        record = self.record
        t = 0
        V = float(v_rest)
        I = 0.0
        rt = 0

        def inject() -> None:
            ring[(t + d) & mask] += w
            if record:
                inputs.append(t)

        inject_fn = inject   # run_idle's parameter `inject` is the schedule

        def step() -> list[int]:
            nonlocal t, V, I, rt
            k = t & mask
            x = ring[k]
            if x:
                ring[k] = 0.0
                I += x * init
            if record:
                times.append(t)
                vs.append(V)
                gs.append(I)
            tick = t
            t += 1
            if rt <= 0:
                alpha = (I + i_off) * R + v_rest
                V = alpha - eTC * (alpha - V)
            else:
                rt -= 1
            I *= dec
            if V >= v_th:
                V = v_reset
                rt = T_ref
                if record:
                    spikes.append(tick)
                return [0]
            return []

        def get_state():
            return (t, V, I, rt)

        def put_state(nt, nV, nI, nrt):
            nonlocal t, V, I, rt
            t, V, I, rt = nt, nV, nI, nrt

        consts = (R, eTC, dec, init, float(v_rest), float(v_reset), float(v_th), float(i_off), T_ref, mask, w, d)

        def native_state():
            return (t, V, I, rt, None)

        def set_native_state(state):
            nonlocal t, V, I, rt
            t, V, I, rt, _vq = state

        def run_idle(n: int, inject: tuple[int, int] | None = None):
            nonlocal t, V, I, rt
            accel = self._accel
            if accel is not None and (n > 1 or inject is not None):
                (t, V, I, rt, _vq), hit = _run_native(accel, consts, (t, V, I, rt, None), ring, n, record,
                                                      times, vs, gs, spikes, inputs, inject)
                return hit
            if inject is not None:
                return _run_python(n, inject, inject_fn, step)
            for i in range(n):
                if step():
                    return (i, [0])
            return None

        def peek(n: int, inject: tuple[int, int] | None = None) -> int | None:
            if self._accel is None:
                return None if n <= 0 else self._peek_python(n, inject)
            return _peek_native(self._accel, consts, (t, V, I, rt, None), ring, n, inject)

        def peek_all(n: int, inject, limit: int) -> list[int] | None:
            if self._accel is None:
                return None
            return _peek_native_all(self._accel, consts, (t, V, I, rt, None), ring, n, inject, limit)

        def quiet() -> bool:
            """As in fixed mode (V' a convex combination of V and alpha, I
            decaying towards 0), with a margin of 1e-6 mV for rounding."""
            if any(ring) or not (0.0 <= eTC <= 1.0) or not (0.0 <= dec <= 1.0):
                return False
            m = max(V, (I + i_off) * R + v_rest, i_off * R + v_rest)
            return m + 1e-6 < v_th

        # what the native tick loop takes and gives back (ReferenceBank runs
        # several neurons in one call of it)
        self._native = (consts, native_state, set_native_state)
        self.inject = inject
        self.step = step
        self.run_idle = run_idle
        self.quiet = quiet
        self._peek = peek
        self._peek_all = peek_all
        self._get_state = get_state
        self._put_state = put_state
        self._ring = ring
        self._to_v = float
        self._to_i = float

    def first_spike(self, n: int, inject: tuple[int, int] | None = None) -> int | None:
        """The offset of the first of the next n ticks that spikes when they
        run as run_idle(n, inject) would run them, or None; the neuron, its
        ring and its recording are left as they are (the scheduler's
        prediction of the host's next output spike, cosim.py)."""
        return self._peek(n, inject)

    def spikes_ahead(self, n: int, inject: tuple[int, int] | None, limit: int) -> list[int] | None:
        """The offsets of the first `limit` of the next n ticks that spike
        when they run as run_idle would run them, the injector on its
        schedule throughout (first_spike, continued past each spike); None
        without the native tick loop. Nothing changes."""
        return self._peek_all(n, inject, limit)

    def _peek_python(self, n: int, inject) -> int | None:
        state, ring = self._get_state(), list(self._ring)
        lists = (self._times, self._v, self._g, self._spikes, self._inputs)
        lens = [len(x) for x in lists]
        hit = self.run_idle(n, inject)
        self._put_state(*state)
        self._ring[:] = ring
        for x, k in zip(lists, lens):
            del x[k:]
        return None if hit is None else hit[0]

    def adopt_followed(self, state: tuple, ring: list, t0: int, v_raw: bytes, g_raw: bytes, spikes, inputs) -> None:
        """The neuron after ticks t0 .. state[0] - 1 that the lockstep
        emulator's kernel ran for it (its port of this tick, neuron.h;
        tools/rtod_tools/cosim.py `_adopt_host`): its state (t, V, I, rt,
        Vq) and ring, and what those ticks record: V and I per tick as the
        raw bytes of the mode's values, the ticks it spiked and was injected at."""
        self._native[2](state)
        self._ring[:] = ring
        if self.record:
            _extend_ticks(self._times, t0, state[0])
            self._v.frombytes(v_raw)
            self._g.frombytes(g_raw)
            self._spikes.extend(spikes)
            self._inputs.extend(inputs)

    def __deepcopy__(self, memo):
        """A neuron of its own in the same state (its state lives in the
        closures, which copy.deepcopy would share): the lockstep rig's
        check of an adopted host against its replay (cosim.py)."""
        new = ReferenceBackend(self.spec, self.mode, self.record)
        new._accel = self._accel
        new._native[2](self._native[1]())
        new._ring[:] = self._ring
        for name in ("_times", "_v", "_g", "_spikes", "_inputs"):
            getattr(new, name).extend(getattr(self, name))
        memo[id(self)] = new
        return new

    def set_accelerator(self, fn) -> None:
        """A native implementation of run_idle's tick loop (the emulator's
        kernel has one: rtod_emu._kernel.fixed_neuron_run / float_neuron_run,
        an exact port); None: pure Python."""
        self._accel = fn

    @property
    def accelerator(self):
        """The native tick loop given to set_accelerator, or None."""
        return self._accel

    # ----------------------------------------------------------------- Backend API
    @property
    def t_ms(self) -> int:
        return self._get_state()[0]

    @property
    def v_mV(self) -> float:
        """Current membrane potential (after the last computed tick)."""
        return self._to_v(self._get_state()[1])

    @property
    def i_exc_nA(self) -> float:
        """Synaptic current after the last tick's decay (what the next tick
        starts from, before its input)."""
        return self._to_i(self._get_state()[2])

    def set_state(self, v_mV: float | None = None, i_exc_nA: float | None = None,
                  refract_ticks: int | None = None) -> None:
        """Put the neuron in a given state (used by the firing-window tools).
        In fixed mode the values are encoded like parameters (half-even)."""
        t, V, I, rt = self._get_state()
        if self.mode == "fixed":
            if v_mV is not None:
                V = encode(v_mV)
            if i_exc_nA is not None:
                I = encode(i_exc_nA)
        else:
            if v_mV is not None:
                V = float(v_mV)
            if i_exc_nA is not None:
                I = float(i_exc_nA)
        if refract_ticks is not None:
            rt = int(refract_ticks)
        self._put_state(t, V, I, rt)

    def set_raw_state(self, V, I, refract_ticks: int = 0) -> None:
        """Set V and I_exc in the mode's own representation (raw ints in fixed mode)."""
        t = self._get_state()[0]
        self._put_state(t, V, I, int(refract_ticks))

    def raw_state(self) -> tuple:
        """(t, V, I_exc, refract_timer) in the mode's own representation."""
        return self._get_state()

    def recording(self) -> Recording:
        if self.mode == "fixed":
            v = np.asarray(self._v, dtype=np.int64) / ACCUM_ONE
            g = np.asarray(self._g, dtype=np.int64) / ACCUM_ONE
        else:
            v = np.asarray(self._v, dtype=np.float64)
            g = np.asarray(self._g, dtype=np.float64)
        return Recording(
            times_ms=np.asarray(self._times, dtype=np.int64), v=v, gsyn_exc=g,
            spikes_ms=np.asarray(self._spikes, dtype=np.int64),
            input_spikes_ms=np.asarray(self._inputs, dtype=np.int64),
        )

    def raw_v(self) -> list:
        """Recorded V as the mode's raw values (ints in fixed mode)."""
        return list(self._v)

    def close(self) -> None:
        pass

    # ----------------------------------------------------------------- conveniences
    def run_train(self, input_spike_ticks: Iterable[int], duration_ms: int) -> Recording:
        """Inject at the given host ticks (relative to now), run `duration_ms`
        ticks, return the whole recording."""
        return run_train_on(self, input_spike_ticks, duration_ms)


def run_train_on(backend, input_spike_ticks: Iterable[int], duration_ms: int) -> Recording:
    """Drive any base.Backend with a train of injector ticks (relative to its
    current t_ms); repeated ticks inject more than one spike."""
    ticks = sorted(int(t) for t in input_spike_ticks)
    if ticks and ticks[0] < 0:
        raise ValueError("input spike ticks must be >= 0")
    i = 0
    n = len(ticks)
    inject, step = backend.inject, backend.step
    for k in range(int(duration_ms)):
        while i < n and ticks[i] == k:
            inject()
            i += 1
        step()
    return backend.recording()


def run_train(input_spike_ticks: Iterable[int], duration_ms: int, spec: NetworkSpec | None = None,
              mode: str = "fixed") -> Recording:
    """One fresh reference neuron driven by a train; returns its Recording."""
    return ReferenceBackend(spec, mode).run_train(input_spike_ticks, duration_ms)


def constant_isi_train(isi_ms: int, duration_ms: int, first_ms: int | None = None) -> list[int]:
    """Injector ticks of a constant-ISI train: first spike at `first_ms`
    (default: one ISI after 0, as the host's injector does), then every ISI."""
    if isi_ms < 1:
        raise ValueError("ISI must be >= 1 ms")
    start = isi_ms if first_ms is None else first_ms
    return list(range(start, duration_ms, isi_ms))


# --------------------------------------------------------------------------- batch

class BatchReference:
    """N independent neurons (same network), vectorised over numpy arrays.

    Same arithmetic as ReferenceBackend (int64 holding s16.15 / u0.32 in
    fixed mode, float64 otherwise). `step(inject_mask)` injects one spike per
    True entry during the current tick, computes the tick and returns the
    boolean array of neurons that spiked (stamped with the tick)."""

    def __init__(self, n: int, spec: NetworkSpec | None = None, mode: str = "fixed", record_v: bool = False):
        if mode not in MODES:
            raise ValueError(f"unknown reference mode {mode!r}; choose from {', '.join(MODES)}")
        self.n = int(n)
        self.spec = spec or NetworkSpec()
        self.mode = mode
        self.t = 0
        self.d = self.spec.delay_ticks
        self.record_v = record_v
        self.v_trace: list[np.ndarray] = []
        self.g_trace: list[np.ndarray] = []
        if mode == "fixed":
            c = self.constants = chip_constants(self.spec.cell, self.spec.weight_nA, self.spec.dt_ms,
                                                self.spec.weight_shift)
            dt = np.int64
            self.V = np.full(n, c.v_rest_raw, dtype=dt)
            self.I = np.zeros(n, dtype=dt)
        else:
            c = self.constants = ideal_constants(self.spec.cell, self.spec.weight_nA, self.spec.dt_ms)
            dt = np.float64
            self.V = np.full(n, self.spec.cell["v_rest"], dtype=dt)
            self.I = np.zeros(n, dtype=dt)
        self.rt = np.zeros(n, dtype=np.int64)
        self.ring = np.zeros((self.d + 1, n), dtype=dt)

    def set_state(self, v_mV=None, i_exc_nA=None) -> None:
        if self.mode == "fixed":
            if v_mV is not None:
                self.V[:] = np.round(np.asarray(v_mV, dtype=np.float64) * ACCUM_ONE).astype(np.int64)
            if i_exc_nA is not None:
                self.I[:] = np.round(np.asarray(i_exc_nA, dtype=np.float64) * ACCUM_ONE).astype(np.int64)
        else:
            if v_mV is not None:
                self.V[:] = v_mV
            if i_exc_nA is not None:
                self.I[:] = i_exc_nA

    @staticmethod
    def _wrap(x: np.ndarray) -> np.ndarray:
        return ((x + 0x80000000) & 0xFFFFFFFF) - 0x80000000

    def step(self, inject_mask: np.ndarray | None = None) -> np.ndarray:
        d1 = self.d + 1
        if inject_mask is not None:
            slot = (self.t + self.d) % d1
            if self.mode == "fixed":
                r = self.ring[slot] + np.asarray(inject_mask, dtype=np.int64) * self.constants.weight_units
                np.minimum(r, 0xFFFF, out=r)
                self.ring[slot] = r
            else:
                self.ring[slot] += np.asarray(inject_mask, dtype=np.float64) * self.spec.weight_nA
        k = self.t % d1
        x = self.ring[k]
        c = self.constants
        if self.mode == "fixed":
            w = self._wrap
            if x.any():
                self.I = w(self.I + (((x << c.weight_shift) * c.init_exc_raw) >> 32))
                self.ring[k] = 0
            if self.record_v:
                self.v_trace.append(self.V.copy())
                self.g_trace.append(self.I.copy())
            active = self.rt <= 0
            inp = w(self.I + c.i_offset_raw)
            alpha = w(((inp * c.R_raw) >> 15) + c.v_rest_raw)
            newV = w(alpha - ((c.exp_TC_raw * w(alpha - self.V)) >> 15))
            V = np.where(active, newV, self.V)
            self.rt = np.where(active, self.rt, self.rt - 1)
            fired = V >= c.v_thresh_raw
            self.V = np.where(fired, c.v_reset_raw, V)
            self.rt = np.where(fired, c.T_refract, self.rt)
            self.I = (self.I * c.decay_exc_raw) >> 32
        else:
            cell = self.spec.cell
            if x.any():
                self.I = self.I + x * c.init
                self.ring[k] = 0.0
            if self.record_v:
                self.v_trace.append(self.V.copy())
                self.g_trace.append(self.I.copy())
            active = self.rt <= 0
            alpha = (self.I + cell["i_offset"]) * c.R + cell["v_rest"]
            V = np.where(active, alpha - c.exp_TC * (alpha - self.V), self.V)
            self.rt = np.where(active, self.rt, self.rt - 1)
            fired = V >= cell["v_thresh"]
            self.V = np.where(fired, cell["v_reset"], V)
            self.rt = np.where(fired, c.T_refract, self.rt)
            self.I = self.I * c.decay
        self.t += 1
        return fired

    def run_trains(self, trains: Sequence[Iterable[int]], duration_ms: int) -> list[list[int]]:
        """One input train per neuron (ticks relative to now); returns each
        neuron's output spike stamps."""
        if len(trains) != self.n:
            raise ValueError(f"need {self.n} trains, got {len(trains)}")
        counts = np.zeros((int(duration_ms), self.n), dtype=np.int64)
        for j, tr in enumerate(trains):
            for t in tr:
                if 0 <= t < duration_ms:
                    counts[int(t), j] += 1
        start = self.t
        outs: list[list[int]] = [[] for _ in range(self.n)]
        for k in range(int(duration_ms)):
            row = counts[k]
            fired = self._step_counts(row) if row.any() else self.step(None)
            if fired.any():
                for j in np.nonzero(fired)[0]:
                    outs[j].append(start + k)
        return outs

    def _step_counts(self, counts: np.ndarray) -> np.ndarray:
        # several spikes of one neuron in one tick add in the ring slot
        if self.mode == "fixed" or counts.max() <= 1:
            if counts.max() <= 1:
                return self.step(counts.astype(bool))
        slot = (self.t + self.d) % (self.d + 1)
        if self.mode == "fixed":
            r = self.ring[slot] + counts * self.constants.weight_units
            self.ring[slot] = np.minimum(r, 0xFFFF)
        else:
            self.ring[slot] += counts * self.spec.weight_nA
        return self.step(None)


__all__ = ["ReferenceBackend", "BatchReference", "run_train", "run_train_on", "constant_isi_train", "MODES"]
