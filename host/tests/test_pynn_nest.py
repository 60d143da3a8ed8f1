"""rtod_host.pynn against pyNN.nest on a 100-neuron random network (the
same PyNN code for both).

The network: 100 of the rig's neurons (IF_curr_exp, tau_m 100, tau_syn 5,
v_thresh -59.5, tau_refrac 2), each with random excitatory and inhibitory
synapses (p = 0.1, weights uniform) from 40 + 20 spike sources firing at
about 25 Hz; 2 s, about 4000 output spikes. Conventions (docs/snn.md):
NEST stamps a spike at the end of its step, so NEST time = tick + 1 ms;
recorded v has the same index in both.

What holds, measured: float64 equals NEST spike for spike for most neurons
(89 of 100 here); for every other neuron the first difference is a
threshold near-tie - the model that did not fire ended that tick less than
1 uV below threshold - because NEST integrates the decaying synaptic current
exactly within the step while sPyNNaker applies it as a constant for the
tick: V agrees to within 12 uV until then (most of the time to < 1 uV), so a
crossing that close to threshold can fall either way. After a near-tie the neuron's
later spikes differ (one model reset a tick earlier). fixed vs float64: the
same, with near-ties of < 3 uV (s16.15 quantisation of weights and state).
"""
import warnings

import numpy as np
import pytest

CELL = dict(cm=1.0, tau_m=100.0, tau_refrac=2.0, tau_syn_E=5.0, tau_syn_I=5.0, v_rest=-65.0, v_reset=-65.0,
            v_thresh=-59.5, i_offset=0.0)
T = 2000
N = 100


def random_network(seed=1, n_src=60, rate=25.0, p=0.1):
    rng = np.random.default_rng(seed)
    trains = [np.unique(rng.integers(2, T - 5, size=rng.poisson(rate * T / 1000))).astype(float)
              for _ in range(n_src)]
    exc = [(i, j, float(rng.uniform(0.3, 0.9)), 1.0) for i in range(40) for j in range(N) if rng.random() < p]
    inh = [(i - 40, j, -float(rng.uniform(0.3, 1.2)), 1.0) for i in range(40, n_src) for j in range(N)
           if rng.random() < p]
    return trains, exc, inh


def run(sim, net, **setup):
    trains, exc, inh = net
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim.setup(timestep=1.0, min_delay=1.0, **setup)
        se = sim.Population(40, sim.SpikeSourceArray(spike_times=trains[:40]))
        si = sim.Population(len(trains) - 40, sim.SpikeSourceArray(spike_times=trains[40:]))
        pop = sim.Population(N, sim.IF_curr_exp(**CELL))
        cols = ["weight", "delay"]
        sim.Projection(se, pop, sim.FromListConnector(exc, column_names=cols), sim.StaticSynapse(),
                       receptor_type="excitatory")
        sim.Projection(si, pop, sim.FromListConnector(inh, column_names=cols), sim.StaticSynapse(),
                       receptor_type="inhibitory")
        pop.record(["spikes", "v"])
        sim.run(T)
        seg = pop.get_data().segments[0]
        spikes = [np.asarray(st.magnitude).astype(int).tolist() for st in seg.spiketrains]
        v = np.asarray(seg.filter(name="v")[0].magnitude)
        sim.end()
    return spikes, v


@pytest.fixture(scope="module")
def runs():
    import rtod_host.pynn as rt
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import nest
            import pyNN.nest as pnest
    except Exception as e:  # noqa: BLE001 - NEST missing or failing to start
        pytest.skip(f"pyNN.nest / NEST not usable: {type(e).__name__}: {e}")

    nest.set_verbosity("M_ERROR")
    net = random_network()
    return {"fixed": run(rt, net, mode="fixed"), "float64": run(rt, net, mode="float64"),
            "nest": run(pnest, net, spike_precision="on_grid")}


def first_difference(a, b):
    for x, y in zip(a, b):
        if x != y:
            return min(x, y)
    return (a + b)[min(len(a), len(b))] if len(a) != len(b) else None


def near_ties(A, VA, B, VB):
    """For each neuron whose trains differ: (neuron, tick, how far below
    threshold the model that did not fire ended that tick, in uV)."""
    out = []
    for i in range(N):
        t = first_difference(A[i], B[i])
        if t is None:
            continue
        v = VA[t + 1, i] if t not in A[i] else VB[t + 1, i]
        out.append((i, t, (CELL["v_thresh"] - v) * 1000.0))
    return out


def test_float64_equals_nest_but_for_sub_microvolt_near_ties(runs):
    sf, vf = runs["float64"]
    sn, vn = runs["nest"]
    sn = [[t - 1 for t in tr] for tr in sn]  # NEST stamps the end of the step
    total = sum(map(len, sf))
    ties = near_ties(sf, vf, sn, vn)
    print(f"\nfloat64 vs NEST: {total} spikes, {N - len(ties)} of {N} neurons identical; first differences "
          f"(neuron, tick, uV below threshold): {[(i, t, round(m, 3)) for i, t, m in ties]}")
    assert total > 3000 and len(ties) <= 20
    assert all(0 <= m < 1.0 for _, _, m in ties)
    worst = 0.0
    for i in range(N):  # V agrees to microvolts up to each neuron's first difference
        t = first_difference(sf[i], sn[i])
        end = T if t is None else t + 1
        worst = max(worst, float(np.abs(vf[:end, i] - vn[:end, i]).max()))
    print(f"largest |v_float64 - v_nest| before a neuron's first difference: {worst * 1000:.2f} uV")
    assert worst < 20e-3


def test_fixed_equals_float64_but_for_fixed_point_near_ties(runs):
    sx, vx = runs["fixed"]
    sf, vf = runs["float64"]
    ties = near_ties(sx, vx, sf, vf)
    print(f"\nfixed vs float64: {N - len(ties)} of {N} neurons identical; near-ties up to "
          f"{max((m for *_, m in ties), default=0):.2f} uV")
    assert len(ties) <= 30 and all(0 <= m < 3.0 for _, _, m in ties)
