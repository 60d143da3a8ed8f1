"""PyNN's scenario2 at dt = 0.01 ms (issue 24): why the replica's spike times
are 4.9 % early, and that this is the chip's arithmetic (sPyNNaker 7.4.1's
neuron_model_lif_impl.h: exp_TC = expk(-kdivk(ts, tau_m)), the flooring
accum multiply in V = alpha - exp_TC (alpha - V)), not a defect. docs/snn.md,
"PyNN 0.13's system scenarios"."""
from __future__ import annotations

import math

import numpy as np
import pytest

import rtod_host.pynn as sim
from rtod_host.snn import fixed as F

TAU_M, CM, V_THRESH = 20.0, 1.0, 10.0
T_START, T_STOP = 25.0, 125.0
I0 = V_THRESH * CM / TAU_M
CURRENTS = np.arange(I0, I0 + 1.0, 1.0 / 83)  # the scenario's 83 amplitudes


def test_constants_at_dt_0_01():
    dt = F.encode(0.01)
    assert dt == 328  # round(0.01 x 2^15): 0.010009765625 ms
    k = F.kdivk(dt, F.encode(TAU_M))
    assert k == 16  # dt / tau_m = 0.00048828 (0.0005 truncated to s16.15: 2.3 % short)
    assert math.exp(-k / 2**15) * 2**15 == pytest.approx(32752.0039, abs=1e-4)
    # the exp routine is 0.035 LSB low at this argument (its quadratic's
    # constant term): the truncated result is 32751, so 1 - exp_TC = 17/2^15,
    # 3.8 % above the ideal 1 - e^-0.0005
    assert F.expk(-k) == 32751
    assert (1 - 32751 / 2**15) / (1 - math.exp(-0.0005)) == pytest.approx(1.0379, abs=1e-4)


def _chip_first_spike(amp: float, exp_tc: int) -> int:
    """The C's update written out independently: DC on for start <= t < stop
    (steps int(t x 100)), alpha = I R + v_rest, V = alpha - floor(exp_TC (alpha - V))."""
    v, th = 0, F.encode(V_THRESH)
    alpha_on = (F.encode(amp) * F.kdivk(F.encode(TAU_M), F.encode(CM))) >> 15
    for t in range(15000):
        alpha = alpha_on if int(T_START * 100) <= t < int(T_STOP * 100) else 0
        v = alpha - ((exp_tc * (alpha - v)) >> 15)
        if v >= th:
            return t
    return -1


def _replica_first_spikes(idx, mode="fixed"):
    sim.setup(timestep=0.01, min_delay=0.1, mode=mode)
    cells = sim.Population(len(idx), sim.IF_curr_exp(tau_m=TAU_M, v_rest=0.0, v_reset=0.0, tau_refrac=100.0,
                                                     v_thresh=V_THRESH, cm=CM))
    cells.initialize(v=0.0)
    for j, i in enumerate(idx):
        sim.DCSource(start=T_START, stop=T_STOP, amplitude=float(CURRENTS[i])).inject_into(cells[j:j + 1])
    cells.record("spikes")
    sim.run(150.0)
    out = [float(st[0]) for st in cells.get_data().segments[0].spiketrains]
    sim.end()
    return np.array(out)


def test_scenario2_error_is_the_chips():
    idx = [1, 11, 40]
    expected = T_START + TAU_M * np.log(CURRENTS[idx] * TAU_M / (CURRENTS[idx] * TAU_M - V_THRESH * CM))
    got = _replica_first_spikes(idx)
    chip = np.array([_chip_first_spike(float(CURRENTS[i]), 32751) for i in idx])
    assert np.array_equal(np.rint(got * 100).astype(int), chip)  # the replica is the C's formula, step for step
    err = (got - expected) / expected
    assert err[0] == pytest.approx(-0.0492, abs=2e-4)  # the figure PyNN's scenario2 reports (tolerance 0.005)
    # how it splits: with the exact e^(-16/2^15) truncated (32752) the floors
    # alone still give ~1 %; ideal constants and float arithmetic pass
    alt = np.array([_chip_first_spike(float(CURRENTS[i]), 32752) for i in idx]) * 0.01
    assert abs((alt - expected) / expected).max() == pytest.approx(0.0098, abs=2e-4)
    f64 = _replica_first_spikes(idx, mode="float64")
    assert abs((f64 - expected) / expected).max() < 0.005
