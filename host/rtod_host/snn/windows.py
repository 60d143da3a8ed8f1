"""Firing windows (system.md), computed by simulating the model.

Definitions used here (one tick = dt = 1 ms, sPyNNaker's order of updates):

- *state* of the neuron between ticks: (V, I_exc) as the next tick starts
  (before that tick's input), not refractory.
- `fires_from(V, I)`: an input spike injected now (acting next tick) plus
  no further input makes the neuron fire at some later tick.
- *minimum firing potential* V_min(I): the lowest V from which one more
  input spike, injected now with synaptic current I, still reaches
  threshold. Found by bisection on V using the simulated model (in fixed mode
  on the s16.15 grid, so exact). With I = 0 it is "the" minimum firing
  potential of system.md; with I > 0 (the previous spike's current is still
  flowing) it is lower.
- *firing window after an input spike* from state S0: the set of delays k
  (ticks after that spike) at which a second spike would make the neuron
  fire. system.md splits it in (1) from the arrival to the membrane peak (if
  the peak is above the minimum firing potential) and (2) from the peak until
  V decays below it. We compute it directly: for each k, simulate spike 1,
  k ticks, spike 2, and see if the neuron fires. `window_length` is the
  largest k that fires (the set is an interval [1, W] for this network).
- prediction "output iff input ISI < window": `predict_output_for_isi` runs
  the train and, at each input spike, asks whether the window opened by the
  previous input spike (computed from the state at that spike) contains the
  ISI; `check_prediction` compares that with the plain simulation.
"""
from __future__ import annotations

from dataclasses import dataclass

from .fixed import ACCUM_ONE
from .network import NetworkSpec
from .reference import ReferenceBackend


def _backend(spec: NetworkSpec, mode: str) -> ReferenceBackend:
    return ReferenceBackend(spec, mode, record=False)


def _fires_after(b: ReferenceBackend, max_ticks: int) -> int | None:
    """Step b up to max_ticks; tick offset of the first output spike or None."""
    for k in range(max_ticks):
        if b.step():
            return k
    return None


def _horizon(spec: NetworkSpec) -> int:
    # an EPSP peaks within a few tau_syn; well past that V only decays (i_offset = 0)
    return int(10 * max(spec.cell["tau_syn_E"], 1.0) / spec.dt_ms) + 5


def fires_from(spec: NetworkSpec, v_mV: float, i_exc_nA: float = 0.0, mode: str = "fixed",
               raw: tuple | None = None) -> bool:
    """One input spike injected now from state (V, I): does the neuron fire?"""
    b = _backend(spec, mode)
    if raw is not None:
        b.set_raw_state(raw[0], raw[1])
    else:
        b.set_state(v_mV=v_mV, i_exc_nA=i_exc_nA)
    b.inject()
    return _fires_after(b, _horizon(spec)) is not None


def minimum_firing_potential(spec: NetworkSpec | None = None, i_exc_nA: float = 0.0, mode: str = "fixed") -> float:
    """Lowest V (mV) from which one input spike (current I already flowing)
    still takes the neuron to threshold. Bisection over V on the model:
    exact on the s16.15 grid in fixed mode, to 1e-9 mV in float64 mode."""
    spec = spec or NetworkSpec()
    th = spec.cell["v_thresh"]
    lo = min(spec.cell["v_rest"], spec.cell["v_reset"], th) - 200.0  # does not fire (assumed)
    hi = th  # fires at once (V >= threshold after the update... checked below)
    if fires_from(spec, lo, i_exc_nA, mode):
        return float("-inf")
    if not fires_from(spec, hi, i_exc_nA, mode):
        return float("inf")
    if mode == "fixed":
        lo_r, hi_r = round(lo * ACCUM_ONE), round(hi * ACCUM_ONE)
        i_r = round(i_exc_nA * ACCUM_ONE)
        while hi_r - lo_r > 1:
            mid = (lo_r + hi_r) // 2
            if fires_from(spec, 0.0, mode=mode, raw=(mid, i_r)):
                hi_r = mid
            else:
                lo_r = mid
        return hi_r / ACCUM_ONE
    while hi - lo > 1e-9:
        mid = 0.5 * (lo + hi)
        if fires_from(spec, mid, i_exc_nA, mode):
            hi = mid
        else:
            lo = mid
    return hi


@dataclass
class Window:
    """Firing window opened by one input spike from a given state."""

    delays_ms: list[int]  # delays k (ms after the first spike) at which a 2nd spike makes the neuron fire
    length_ms: int  # max(delays) or 0
    peak_tick: int  # tick after spike 1's injection where V peaks (no 2nd spike)
    peak_mV: float
    v_min_mV: float  # minimum firing potential (I = 0)
    fires_alone: bool  # spike 1 alone already fires


def firing_window(spec: NetworkSpec | None = None, v_mV: float | None = None, i_exc_nA: float = 0.0,
                  mode: str = "fixed", max_delay_ms: int = 2000) -> Window:
    """Window opened by one input spike injected now from state (V, I)."""
    spec = spec or NetworkSpec()
    v0 = spec.cell["v_rest"] if v_mV is None else v_mV
    # spike 1 alone: trajectory and peak
    b = _backend(spec, mode)
    b.set_state(v_mV=v0, i_exc_nA=i_exc_nA)
    b.inject()
    states = []
    peak_tick, peak_v, fired_alone = 0, -float("inf"), False
    for k in range(max_delay_ms + 1):
        states.append(b.raw_state())
        if b.step():
            fired_alone = True
            break
        v = b.v_mV
        if v > peak_v:
            peak_v, peak_tick = v, k + 1
    delays = []
    if not fired_alone:
        raw0 = states[0][1:3]
        for k in range(1, max_delay_ms + 1):
            if _second_spike_fires(spec, mode, raw0, k):
                delays.append(k)
            elif delays or k > peak_tick + _horizon(spec):
                # past the peak V only falls: once outside, outside for good
                break
    return Window(delays_ms=delays, length_ms=max(delays) if delays else 0, peak_tick=peak_tick,
                  peak_mV=peak_v, v_min_mV=minimum_firing_potential(spec, 0.0, mode), fires_alone=fired_alone)


def simulate_isi(spec: NetworkSpec, isi_ms: int, duration_ms: int, mode: str = "fixed") -> list[int]:
    from .reference import constant_isi_train
    b = ReferenceBackend(spec, mode)
    return list(b.run_train(constant_isi_train(isi_ms, duration_ms), duration_ms).spikes_ms)


def predict_output_for_isi(spec: NetworkSpec, isi_ms: int, duration_ms: int, mode: str = "fixed") -> bool:
    """'Output iff the input ISI is within the current firing window': run the
    train and, just before each input spike, ask whether the window opened
    by the previous input spike (computed from the state at that spike)
    contains the ISI. Returns True if any input spike lands inside a window."""
    from .reference import constant_isi_train
    ticks = constant_isi_train(isi_ms, duration_ms)
    b = ReferenceBackend(spec, mode, record=False)
    cache: dict[tuple, int] = {}
    prev_state: tuple | None = None
    k = 0
    for t in range(duration_ms):
        if k < len(ticks) and ticks[k] == t:
            if prev_state is not None:
                W = cache.get(prev_state)
                if W is None:
                    W = cache[prev_state] = _window_from_raw(spec, mode, prev_state)
                if isi_ms <= W:
                    return True
            prev_state = b.raw_state()[1:3]
            b.inject()
            k += 1
        # the run only moves the state on; whether it fired is not looked
        # at, so the prediction rests on the windows alone
        b.step()
    return False


def _second_spike_fires(spec: NetworkSpec, mode: str, raw0: tuple, k: int) -> bool:
    """From raw state (V, I): spike now, spike k ticks later; does it fire
    (at or after the second spike)? The first spike's ring-buffer entry is
    simulated, not copied."""
    b = _backend(spec, mode)
    b.set_raw_state(raw0[0], raw0[1])
    b.inject()
    for _ in range(k):
        if b.step():
            return False  # fired on spike 1 alone: not a window of spike 2
    b.inject()
    return _fires_after(b, _horizon(spec)) is not None


def _window_from_raw(spec: NetworkSpec, mode: str, raw: tuple, max_delay_ms: int = 2000) -> int:
    """Largest delay k at which a second spike fires, from raw state (V, I);
    max_delay_ms if the first spike alone fires."""
    b = _backend(spec, mode)
    b.set_raw_state(raw[0], raw[1])
    b.inject()
    if _fires_after(b, _horizon(spec)) is not None:
        return max_delay_ms
    W = 0
    for k in range(1, max_delay_ms + 1):
        if _second_spike_fires(spec, mode, raw, k):
            W = k
        elif W or k > 3 * _horizon(spec):
            break
    return W


def fires_on_isi(spec: NetworkSpec, isi_ms: int, duration_ms: int, mode: str = "fixed", accelerator=None) -> bool:
    """Whether a constant-ISI train (constant_isi_train: every isi_ms from
    isi_ms on) makes any output spike within duration_ms: simulate_isi's
    run, without its recording and stopped at the first spike (run_idle with
    the train as its injector schedule; `accelerator`: the native tick loop
    of ReferenceBackend.set_accelerator, an exact port, or None)."""
    b = ReferenceBackend(spec, mode, record=False)
    b.set_accelerator(accelerator)
    return b.run_idle(duration_ms, (isi_ms, isi_ms)) is not None


def threshold_isi(spec: NetworkSpec | None = None, mode: str = "fixed", duration_ms: int = 3000, max_isi: int = 1001,
                  accelerator=None) -> int:
    """Largest constant ISI (ms) whose train produces any output within
    duration_ms (`accelerator`: as fires_on_isi; the answer is the same)."""
    spec = spec or NetworkSpec()
    best = 0
    for isi in range(1, max_isi + 1):
        if fires_on_isi(spec, isi, duration_ms, mode, accelerator):
            best = isi
        elif best and isi > best + 50:
            break
    return best


def check_prediction(spec: NetworkSpec | None = None, isis=range(1, 301), duration_ms: int = 3000,
                     mode: str = "fixed") -> list[tuple[int, bool, bool]]:
    """[(isi, predicted, simulated)] for constant-ISI trains; they agree when
    the window picture holds."""
    spec = spec or NetworkSpec()
    return [(isi, predict_output_for_isi(spec, isi, duration_ms, mode), bool(simulate_isi(spec, isi, duration_ms, mode)))
            for isi in isis]
