"""rtod_host.pynn as a PyNN backend: arithmetic against the reference
backend, PyNN API behaviour (recording, reset, views, assemblies,
connectors), ring-buffer shifts, Poisson sources, errors."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("pyNN")

import rtod_host.pynn as sim  # noqa: E402
from rtod_host.pynn import shifts as S  # noqa: E402
from rtod_host.snn import fixed as fx  # noqa: E402
from rtod_host.snn.network import DEFAULT_CELL, NetworkSpec  # noqa: E402
from rtod_host.snn.reference import constant_isi_train, run_train  # noqa: E402


def two_neuron(train, duration, mode="fixed", delay=1.0, weight=1.0, cell=None, record=("spikes", "v", "gsyn_exc")):
    sim.setup(timestep=1.0, mode=mode)
    src = sim.Population(1, sim.SpikeSourceArray(spike_times=[float(t) for t in train]), label="injector")
    out = sim.Population(1, sim.IF_curr_exp(**(cell or DEFAULT_CELL)), label="output")
    sim.Projection(src, out, sim.OneToOneConnector(), sim.StaticSynapse(weight=weight, delay=delay),
                   receptor_type="excitatory")
    out.record(list(record))
    sim.run(duration)
    seg = out.get_data().segments[0]
    spikes = np.asarray(seg.spiketrains[0].magnitude)
    v = np.asarray(seg.filter(name="v")[0].magnitude)[:, 0]
    g = np.asarray(seg.filter(name="gsyn_exc")[0].magnitude)[:, 0]
    sim.end()
    return spikes, v, g


@pytest.mark.parametrize("mode", ["fixed", "float64"])
@pytest.mark.parametrize("isi", [154, 155, 20])
def test_two_neuron_equals_the_reference_backend(mode, isi):
    D = 3000
    train = constant_isi_train(isi, D)
    spikes, v, g = two_neuron(train, D, mode)
    ref = run_train(train, D, mode=mode)
    assert spikes.tolist() == ref.spikes_ms.tolist()
    assert (isi == 155) == (len(spikes) == 0)  # the threshold ISI: 154 fires, 155 is silent
    # every sample, bit for bit (one more sample than ticks: the state at t_stop)
    assert np.array_equal(v[:D], ref.v) and np.array_equal(g[:D], ref.gsyn_exc)
    assert len(v) == D + 1


def test_long_delays_beyond_16_ticks_equal_the_reference():
    train = [5, 9, 13, 30, 31, 33]
    spikes, v, _ = two_neuron(train, 300, delay=40.0, weight=2.0)
    ref = run_train(train, 300, spec=NetworkSpec(delay_ms=40.0, weight_nA=2.0, weight_shift=2))
    assert spikes.tolist() == ref.spikes_ms.tolist() and len(spikes) > 0
    assert np.array_equal(v[:300], ref.v)
    assert v[44] == -65.0 and v[46] > -65.0  # first input (tick 5) reaches V at 5 + 40


def test_ring_buffer_shift_as_spynnaker_chooses_it():
    assert S.shift_for(1.0) == 1  # exactly 2**0 -> one more (range is 0 .. just under 2**shift)
    assert S.shift_for(0.5) == 0 and S.shift_for(0.0) == 0
    assert S.shift_for(5.0) == 3 and S.shift_for(8.0) == 4
    one = S.ProjectionStats(n_conns=1, w_mean=1.0, w_var=0.0, w_max=1.0, d_var=0.0)
    assert S.max_weight([one]) == 1.0
    ten = S.ProjectionStats(n_conns=10, w_mean=0.5, w_var=0.0, w_max=0.5, d_var=0.0)
    assert S.max_weight([ten, one]) == 6.0  # constant delays: the sum of max weight x fan-in
    # varying delays: the statistical bound, clipped to [largest weight, the sum]
    var = S.ProjectionStats(n_conns=100, w_mean=0.5, w_var=0.0, w_max=0.5, d_var=1.0)
    lam = 100 * 30 / 1000.0
    assert S.max_weight([var]) == pytest.approx(lam * 0.5 + 5 * np.sqrt(lam * 0.25))


def test_shifts_come_from_the_networks_weights():
    sim.setup(timestep=1.0)
    a = sim.Population(10, sim.SpikeSourceArray(spike_times=[3.0]))
    b = sim.Population(4, sim.IF_curr_exp())
    c = sim.Population(2, sim.IF_curr_exp())
    sim.Projection(a, b, sim.AllToAllConnector(), sim.StaticSynapse(weight=0.5, delay=1.0))
    sim.Projection(a, b, sim.FixedNumberPreConnector(3, rng=sim.NumpyRNG(seed=1)),
                   sim.StaticSynapse(weight=-2.0, delay=2.0), receptor_type="inhibitory")
    sim.Projection(a, c, sim.FixedProbabilityConnector(0.5, rng=sim.NumpyRNG(seed=2)),
                   sim.StaticSynapse(weight=0.25, delay=1.0))
    sim.run(1)
    assert b._group.shift == [3, 3]  # exc 10 x 0.5 = 5 -> 3; inh 3 x 2 = 6 -> 3
    from scipy.stats import binom
    n = binom.ppf(1 - 1e-4 / 20, 10, 0.5)  # sPyNNaker's FixedProbability fan-in bound
    assert c._group.shift[0] == S.shift_for(n * 0.25)
    sim.end()


def test_inhibition_mirrors_excitation_and_accepts_either_sign():
    def run(receptor, w):
        sim.setup(timestep=1.0)
        src = sim.Population(1, sim.SpikeSourceArray(spike_times=[10.0]))
        out = sim.Population(1, sim.IF_curr_exp(**DEFAULT_CELL))
        sim.Projection(src, out, sim.AllToAllConnector(), sim.StaticSynapse(weight=w, delay=1.0),
                       receptor_type=receptor)
        out.record(["v", "gsyn_exc", "gsyn_inh"])
        sim.run(100)
        seg = out.get_data().segments[0]
        r = {a.name: np.asarray(a.magnitude)[:, 0] for a in seg.analogsignals}
        sim.end()
        return r
    e, i_pos, i_neg = run("excitatory", 1.0), run("inhibitory", 1.0), run("inhibitory", -1.0)
    assert np.array_equal(i_pos["v"], i_neg["v"])  # sPyNNaker uses |w|
    assert i_pos["gsyn_inh"][11] == 29696 / 2**15 and i_pos["gsyn_inh"][10] == 0  # 1 nA x init, at 10 + delay
    assert (e["v"] + 65.0).max() > 0.5 and (i_pos["v"] + 65.0).min() < -0.5
    # the inhibitory path step by step with fixed.py's scalar operations: input = I_exc - I_inh + i_offset
    c = fx.chip_constants(DEFAULT_CELL, 1.0, 1.0, 1)
    V, I, want = c.v_rest_raw, 0, []
    for t in range(100):
        if t == 11:
            I = fx.add(I, c.increment_raw)
        want.append(V)
        alpha = fx.add(fx.mul_kk(fx.sub(0, I), c.R_raw), c.v_rest_raw)
        V = fx.sub(alpha, fx.mul_kk(c.exp_TC_raw, fx.sub(alpha, V)))
        I = fx.mul_ku(I, c.decay_inh_raw)
    assert np.array_equal(i_pos["v"][:100], np.asarray(want) / 2**15)


def test_recording_layout_sampling_and_reset():
    sim.setup(timestep=1.0)
    p = sim.Population(3, sim.IF_curr_exp(i_offset=[0.0, 0.5, 1.0]))
    p.record("v", sampling_interval=5.0)
    p[1:3].record("spikes")
    for _ in range(2):
        sim.run(50)
        sim.reset()
    data = p.get_data()
    assert len(data.segments) == 2
    for seg in data.segments:
        v = seg.filter(name="v")[0]
        assert v.shape == (11, 3) and float(v.sampling_period.magnitude) == 5.0
        assert [len(st) for st in seg.spiketrains] == [len(data.segments[0].spiketrains[i]) for i in range(2)]
    assert np.array_equal(data.segments[0].filter(name="v")[0].magnitude,
                          data.segments[1].filter(name="v")[0].magnitude)
    sim.end()


def test_views_assemblies_and_get_data_clear():
    sim.setup(timestep=1.0)
    src = sim.Population(2, sim.SpikeSourceArray(spike_times=[[5.0], [155.0]]))
    a = sim.Population(3, sim.IF_curr_exp(tau_refrac=50.0, v_thresh=-64.9))
    b = sim.Population(2, sim.IF_curr_exp(tau_refrac=50.0, v_thresh=-64.9))
    both = a + b
    sim.Projection(src[0:1], both, sim.AllToAllConnector(), sim.StaticSynapse(weight=2.0, delay=3.0))
    sim.Projection(src[1:2], a[[0, 2]], sim.AllToAllConnector(), sim.StaticSynapse(weight=2.0, delay=1.0))
    both.record("spikes")
    sim.run(150)
    first = {(st.annotations["source_population"], st.annotations["source_index"]): st.magnitude.tolist()
             for st in both.get_data(clear=True).segments[0].spiketrains}
    assert all(t == [8.0] for t in first.values()) and len(first) == 5
    sim.run(50)
    later = {(st.annotations["source_population"], st.annotations["source_index"]): st.magnitude.tolist()
             for st in both.get_data().segments[0].spiketrains}
    assert later[(a.label, 0)] == later[(a.label, 2)] == [156.0]
    assert later[(a.label, 1)] == later[(b.label, 0)] == later[(b.label, 1)] == []
    sim.end()


def test_connectors_and_projection_attributes():
    sim.setup(timestep=0.1)
    p1 = sim.Population(5, sim.IF_curr_exp())
    p2 = sim.Population(4, sim.IF_curr_exp())
    fl = sim.Projection(p1, p2, sim.FromListConnector([(0, 1, 0.5, 1.2), (4, 3, 0.25, 0.35)],
                                                      column_names=["weight", "delay"]), sim.StaticSynapse())
    assert sorted(fl.get(["weight", "delay"], format="list")) == [(0, 1, 0.5, 1.2), (4, 3, 0.25, 0.4)]  # rint
    a2a = sim.Projection(p1, p2, sim.AllToAllConnector(), sim.StaticSynapse(weight=0.1, delay=0.5))
    assert len(a2a) == 20 and np.all(a2a.get("weight", format="array") == 0.1)
    a2a.set(weight=0.2)
    a2a[3].weight = 0.7
    w = a2a.get("weight", format="list", with_address=False)
    assert w[3] == 0.7 and w.count(0.2) == 19
    fnp = sim.Projection(p1, p2, sim.FixedNumberPreConnector(2, rng=sim.NumpyRNG(seed=3)),
                         sim.StaticSynapse(weight=0.1))
    assert np.all((~np.isnan(fnp.get("weight", format="array"))).sum(axis=0) == 2)
    oto = sim.Projection(p1[0:4], p2, sim.OneToOneConnector(), sim.StaticSynapse(weight=0.1))
    assert sorted(oto.get("weight", format="list")) == [(i, i, 0.1) for i in range(4)]
    sim.end()


def test_fixed_probability_connections_match_pynns_own_algorithm():
    """PyNN's connector code makes the connections, so a seeded script gets
    the same network here as on PyNN's other backends (pyNN.mock here)."""
    import pyNN.mock as mock

    def conns(m):
        m.setup(timestep=1.0)
        a = m.Population(30, m.SpikeSourceArray())
        b = m.Population(20, m.IF_curr_exp())
        prj = m.Projection(a, b, m.FixedProbabilityConnector(0.2, rng=m.NumpyRNG(seed=42)),
                           m.StaticSynapse(weight=0.1, delay=1.0))
        out = sorted((int(i), int(j)) for i, j, *_ in prj.get(["weight"], format="list"))
        m.end()
        return out
    ours = conns(sim)
    assert ours == conns(mock) and 60 < len(ours) < 180


def test_poisson_sources_are_seeded_and_have_the_rate():
    def run(seed):
        sim.setup(timestep=1.0, rng_seed=seed)
        p = sim.Population(20, sim.SpikeSourcePoisson(rate=50.0, start=100.0, duration=2000.0))
        p.record("spikes")
        sim.run(3000)
        trains = [st.magnitude for st in p.get_data().segments[0].spiketrains]
        sim.end()
        return trains
    a, b, c = run(1), run(1), run(2)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))
    n = sum(len(t) for t in a)
    assert 1700 < n < 2300  # 20 x 50 Hz x 2 s = 2000 (Poisson; duplicates within a tick recorded once)
    assert min(t.min() for t in a if len(t)) >= 100.0 and max(t.max() for t in a if len(t)) < 2100.0


def test_cond_exp_uses_the_conductance_input():
    sim.setup(timestep=1.0)
    src = sim.Population(1, sim.SpikeSourceArray(spike_times=[10.0]))
    p = sim.Population(1, sim.IF_cond_exp(e_rev_E=0.0, tau_m=20.0))
    sim.Projection(src, p, sim.AllToAllConnector(), sim.StaticSynapse(weight=0.01, delay=1.0))
    p.record(["v", "gsyn_exc"])
    sim.run(40)
    seg = p.get_data().segments[0]
    g = seg.filter(name="gsyn_exc")[0].magnitude[:, 0]
    v = seg.filter(name="v")[0].magnitude[:, 0]
    sim.end()
    init = fx.chip_constants(dict(DEFAULT_CELL, tau_m=20.0), 0.0, 1.0).init_exc_raw
    # weight 0.01 uS x 1024 in the ring (shift 4: 10.24 -> 2**4), then >> 10 before use
    units = round(0.01 * 1024 * 2 ** (15 - 4))
    assert g[11] == (((units << 4) * init) >> 32 >> 10) / 2**15 and g[10] == 0.0
    assert v[12] > v[11] == -65.0  # driven towards e_rev_E = 0 from the tick after the input


@pytest.mark.parametrize("bad, match", [
    (lambda: sim.Population(1, sim.IF_curr_exp(tau_m=-1.0)), "tau_m must be > 0"),
    (lambda: sim.Population(1, sim.IF_curr_exp(v_thresh=70000.0)), "s16.15"),
    (lambda: sim.Population(1, sim.IF_cond_alpha()), "IF_cond_alpha is not implemented"),
    (lambda: sim.Population(1, sim.HH_cond_exp()), "HH_cond_exp is not implemented"),
    (lambda: sim.Population(2, sim.SpikeSourceArray(spike_times=[[3.0, 1.0], [1.0]])), "increasing order"),
])
def test_bad_input_is_a_clear_error(bad, match):
    sim.setup(timestep=1.0)
    with pytest.raises(Exception, match=match):
        bad()
    sim.end()


def test_foreign_cell_types_and_short_delays_are_refused():
    import pyNN.mock as mock

    sim.setup(timestep=1.0)
    with pytest.raises(NotImplementedError, match="not supported by rtod_host.pynn"):
        sim.Population(1, mock.IF_curr_exp())
    a = sim.Population(1, sim.SpikeSourceArray(spike_times=[1.0]))
    b = sim.Population(1, sim.IF_curr_exp())
    sim.Projection(a, b, sim.AllToAllConnector(), sim.StaticSynapse(weight=1.0, delay=0.4))
    with pytest.raises(Exception, match="shorter than one time step"):
        sim.run(10)
    sim.end()
    with pytest.raises(ValueError, match="unknown mode"):
        sim.setup(timestep=1.0, mode="double")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim.setup()  # sPyNNaker 7.4.1's default: PyNN's 0.1 ms
    assert sim.get_time_step() == 0.1
    sim.end()


def test_no_wrap_fast_path_equals_the_wrapped_arithmetic():
    """The engine skips per-operation 32-bit wrapping while the state is in
    a box where nothing can wrap; on random states (inside the box and far
    outside it, where every add/sub wraps) it must equal the always-wrapping
    path bit for bit."""
    from rtod_host.pynn.engine import NeuronGroup

    rng = np.random.default_rng(7)
    n = 400
    params = dict(DEFAULT_CELL, tau_m=20.0, tau_refrac=1.0)
    for scale in (2**16, 2**26, 2**31 - 1):
        groups = []
        for fast in (True, False):
            g = NeuronGroup(n, "g", "curr", "fixed", 1.0)
            g.set_parameters({k: np.full(n, v) for k, v in params.items()})
            if not fast:
                g.fast_input = -1  # never inside the box: always the wrapped path
            groups.append(g)
        V0 = rng.integers(-scale, scale, n)
        Ie = rng.integers(0, scale, n)
        Ii = rng.integers(0, scale, n)
        for g in groups:
            g.V, g.Ie, g.Ii = V0.copy(), Ie.copy(), Ii.copy()
        for t in range(3):
            fired = [g.update(t) for g in groups]
            assert np.array_equal(fired[0], fired[1])
            assert np.array_equal(groups[0].V, groups[1].V) and np.array_equal(groups[0].Ie, groups[1].Ie)


@pytest.mark.parametrize("mode, first", [("fixed", (round(0.01 * 1024 * 2**15) >> 10) / 2**15), ("float64", 0.01)])
def test_cond_exp_initial_conductance_in_both_modes(mode, first):
    sim.setup(timestep=1.0, mode=mode)
    p = sim.Population(1, sim.IF_cond_exp(), initial_values={"gsyn_exc": 0.01})
    p.record(["gsyn_exc", "v"])
    sim.run(3)
    seg = p.get_data().segments[0]
    g = seg.filter(name="gsyn_exc")[0].magnitude[:, 0]
    v = seg.filter(name="v")[0].magnitude[:, 0]
    sim.end()
    assert g[0] == first and g[1] < g[0]  # the chip keeps g x 1024 and uses g >> 10
    assert v[1] > v[0] == -65.0  # pulled towards e_rev_E


def test_initialize_during_a_run_sets_only_that_variable():
    sim.setup(timestep=1.0)
    src = sim.Population(1, sim.SpikeSourceArray(spike_times=[2.0]))
    p = sim.Population(2, sim.IF_curr_exp(tau_m=20.0))
    sim.Projection(src, p, sim.AllToAllConnector(), sim.StaticSynapse(weight=1.0, delay=1.0))
    p.record("v")
    sim.run(10)
    v_before = p.get_data().segments[0].filter(name="v")[0].magnitude[-1].copy()
    p.initialize(isyn_exc=0.0)  # V keeps its value
    sim.run(1)
    assert np.array_equal(p.get_data().segments[0].filter(name="v")[0].magnitude[10], v_before)
    p.initialize(v=-70.0)
    sim.run(1)
    assert np.all(p.get_data().segments[0].filter(name="v")[0].magnitude[11] == -70.0)
    sim.reset()
    sim.run(1)
    assert np.all(p.get_data().segments[-1].filter(name="v")[0].magnitude[0] == -70.0)  # reset uses the latest
    sim.end()
