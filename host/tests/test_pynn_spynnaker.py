"""rtod_host.pynn as sPyNNaker 7.4.1: its API, its models and their
fixed-point arithmetic (issue 24; docs/snn.md "sPyNNaker 7.4.1's models")."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import rtod_host.pynn as sim
from rtod_host.pynn import engine as E
from rtod_host.pynn import plasticity as P
from rtod_host.snn import fixed as fx


def _spikes(pop):
    return [np.asarray(st.magnitude) for st in pop.get_data("spikes").segments[-1].spiketrains]


def _v(pop):
    return pop.get_data("v").segments[-1].filter(name="v")[0].magnitude


# --------------------------------------------------------------------------- IF_cond_exp inhibition

def _chip_inhibitory(g_raw: int, e_rev_raw: int, v_raw: int) -> int:
    """The chip's order (disassembled 7.4.1 IF_cond_exp.aplx, issue 24): the
    conductance is negated first, then the flooring s16.15 multiply."""
    diff = ((e_rev_raw - v_raw + 2**31) % 2**32) - 2**31
    prod = ((-g_raw) * diff) >> 15
    return ((prod + 2**31) % 2**32) - 2**31


def test_cond_exp_inhibitory_term_is_the_chips_on_100000_samples():
    rng = np.random.default_rng(24)
    n = 100_000
    g_state = rng.integers(0, 2**26, n)  # synaptic state (g x 1024 in s16.15)
    v = rng.integers(-100 * 2**15, 40 * 2**15, n)
    e_rev = rng.integers(-100 * 2**15, 0, n)
    ge = np.zeros(n, dtype=np.int64)
    _exc, inh = E.conductance_input(ge, g_state.astype(np.int64), v.astype(np.int64), 0, e_rev.astype(np.int64))
    g = g_state >> E.COND_SHIFT
    want = np.array([_chip_inhibitory(int(a), int(b), int(c)) for a, b, c in zip(g, e_rev, v)])
    assert int((inh != want).sum()) == 0
    # the order matters: negating after the multiply differs in most samples
    old = np.array([-(((int(a) * (int(b) - int(c))) >> 15)) for a, b, c in zip(g, e_rev, v)])
    assert (old != want).sum() > 0.9 * n


# --------------------------------------------------------------------------- STDP

def _pair_run(weight_dependence, pre_times, post_kick, w0=0.5, delay=1.0):
    """One pre neuron -> one post neuron over a plastic synapse (w0 nA);
    the post neuron is made to spike by a strong static input at post_kick
    (it spikes one tick later). Returns (weight after, post spike times,
    the ring-buffer shift)."""
    sim.setup(timestep=1.0)
    pre = sim.Population(1, sim.SpikeSourceArray(spike_times=[pre_times]), label="pre")
    kick = sim.Population(1, sim.SpikeSourceArray(spike_times=[post_kick]), label="kick")
    post = sim.Population(1, sim.IF_curr_exp(tau_refrac=80.0), label="post")  # one spike per kick
    stdp = sim.STDPMechanism(timing_dependence=sim.SpikePairRule(tau_plus=16.7, tau_minus=33.7, A_plus=0.05,
                                                                 A_minus=0.06),
                             weight_dependence=weight_dependence, weight=w0, delay=delay)
    prj = sim.Projection(pre, post, sim.OneToOneConnector(), stdp, receptor_type="excitatory")
    sim.Projection(kick, post, sim.OneToOneConnector(), sim.StaticSynapse(weight=30.0, delay=1.0))
    post.record("spikes")
    sim.run(max(pre_times) + 5)
    w = float(prj.get("weight", format="list")[0][2])
    shift = post._group.shift[0]
    spikes = _spikes(post)[0]
    sim.end()
    return w, spikes, shift


@pytest.mark.parametrize("dep", ["additive", "multiplicative"])
@pytest.mark.parametrize("dt_pair", [3, 10, 25])
def test_stdp_pair_changes_the_weight_by_the_rules_formula(dep, dt_pair):
    w0, w_max, a_plus, a_minus = 0.5, 2.0, 0.05, 0.06
    wd = (sim.AdditiveWeightDependence(w_min=0.0, w_max=w_max) if dep == "additive"
          else sim.MultiplicativeWeightDependence(w_min=0.0, w_max=w_max))
    t_pre1, d = 20.0, 1
    # potentiation: post after pre (post spike t_pre1 - d + dt_pair -> seen at t_pre1 + dt_pair);
    # the weight changes when the next pre spike (t = 200) is processed
    kick = t_pre1 - d + dt_pair - 1
    w, post_spikes, shift = _pair_run(wd, [t_pre1, 200.0], [kick], w0=w0)
    assert list(post_spikes) == [kick + 1]
    res = 2.0 ** -(15 - shift)  # the weight resolution (nA)
    dt_seen = int(kick + 1) + d - int(t_pre1)
    assert dt_seen == dt_pair
    trace = math.exp(-dt_seen / 16.7)
    ideal = w0 + (a_plus * trace if dep == "additive" else a_plus * (w_max - w0) * trace)
    # then depression at the second pre spike (t = 200) from the post spike, seen at post + d
    o_trace = math.exp(-(200 - (kick + 1 + d)) / 33.7)
    ideal -= a_minus * o_trace if dep == "additive" else a_minus * ideal * o_trace
    assert w != w0 and abs(w - ideal) <= res
    # and exactly the fixed-point formula
    lut = P.exp_lut(1.0, 16.7)
    r1 = P.mul16(2048, int(lut[dt_seen]))
    acc = round(w0 * 2 ** (15 - shift)) << shift
    if dep == "additive":
        acc = min(acc + P.mul_accum_fixed(fx.encode(a_plus), r1), fx.encode(w_max))
    else:
        acc = acc + P.mul_accum_fixed(fx.mul_kk(fx.encode(w_max) - acc, fx.encode(a_plus)), r1)
    o_dt = 200 - (int(kick + 1) + d)
    lut_m = P.exp_lut(1.0, 33.7)
    if o_dt < lut_m.size:
        o1 = P.mul16(2048, int(lut_m[o_dt]))
        if dep == "additive":
            acc = max(acc - P.mul_accum_fixed(fx.encode(a_minus), o1), 0)
        else:
            acc = acc - P.mul_accum_fixed(fx.mul_kk(acc, fx.encode(a_minus)), o1)
    assert w == (acc >> shift) * res


@pytest.mark.parametrize("dep", ["additive", "multiplicative"])
def test_stdp_depression_when_pre_follows_post(dep):
    w0, w_max, a_minus = 0.5, 2.0, 0.06
    wd = (sim.AdditiveWeightDependence(w_min=0.0, w_max=w_max) if dep == "additive"
          else sim.MultiplicativeWeightDependence(w_min=0.0, w_max=w_max))
    # post spikes at 30 (seen at 31 with d = 1); pre spikes at 40: 9 ms after
    w, post_spikes, shift = _pair_run(wd, [40.0], [29.0], w0=w0)
    assert list(post_spikes) == [30.0]
    res = 2.0 ** -(15 - shift)
    trace = math.exp(-9 / 33.7)
    ideal = w0 - (a_minus * trace if dep == "additive" else a_minus * w0 * trace)
    assert abs(w - ideal) <= res
    assert w < w0


def test_stdp_exp_lut_is_spynnakers():
    lut = P.exp_lut(1.0, 20.0)
    assert lut[0] == 2048 and lut.size % 2 == 0 and lut.size >= math.log(2048) * 20
    assert lut[20] == math.floor(math.exp(-1.0) * 2048)


# --------------------------------------------------------------------------- the small-network tick path

@pytest.mark.parametrize("mode", ["fixed", "float64"])
@pytest.mark.parametrize("celltype", ["IF_curr_exp", "IF_cond_exp"])
def test_small_network_path_is_bit_identical_to_the_array_path(mode, celltype, monkeypatch):
    def run(small: bool):
        if not small:
            monkeypatch.setattr(E, "SMALL_N", 0)
        else:
            monkeypatch.setattr(E, "SMALL_N", 16)
        sim.setup(timestep=1.0, mode=mode, rng_seed=5)
        cell = getattr(sim, celltype)
        w = 0.02 if celltype == "IF_cond_exp" else 0.6
        cells = sim.Population(7, cell(tau_refrac=2.0, tau_m=15.0))
        cells.initialize(v=np.linspace(-65, -56, 7))
        src = sim.Population(5, sim.SpikeSourcePoisson(rate=80.0))
        rng = sim.NumpyRNG(seed=3)
        sim.Projection(src, cells, sim.FixedProbabilityConnector(0.6, rng=rng), sim.StaticSynapse(weight=w, delay=1.0))
        sim.Projection(cells, cells, sim.FixedProbabilityConnector(0.3, rng=rng),
                       sim.StaticSynapse(weight=w / 2, delay=2.0), receptor_type="inhibitory")
        cells.record(["spikes", "v", "gsyn_exc", "gsyn_inh"])
        sim.run(1.0)
        probed = []  # the host stack's probe of neuron 0 (hosted.py)
        cells._group.probe = lambda *a: probed.append(a)
        sim.run(299.0)
        assert cells._group.small == small
        seg = cells.get_data().segments[0]
        out = ([st.magnitude.tolist() for st in seg.spiketrains],
               [s.magnitude.tolist() for s in seg.analogsignals], probed)
        sim.end()
        return out

    a, b = run(True), run(False)
    assert sum(len(s) for s in a[0]) > 20
    assert a == b


def test_poisson_block_draws_are_the_per_tick_stream():
    g = E.PoissonGroup(3, "p", 1.0, seed=11)
    g.set_parameters({"rate": np.array([30.0, 300.0, 3000.0]), "start": 0.0, "duration": 1e9})
    rng = np.random.Generator(np.random.PCG64(11))
    lam = np.array([30.0, 300.0, 3000.0]) / 1000.0
    for t in range(5000):
        if t == 2500:  # a rate change in the middle of a block
            g.set_rates([(0, 500.0)])
            lam = lam.copy()
            lam[0] = 0.5
        want = rng.poisson(lam)
        got = g.emit(t)
        exp_idx = np.repeat(np.arange(3), want)
        assert np.array_equal(np.sort(got) if got is not None else np.zeros(0), exp_idx)


# --------------------------------------------------------------------------- API

def test_spynnaker_api_calls():
    sim.setup(timestep=1.0, n_boards_required=1, time_scale_factor=1)
    assert sim.name() == "rtod_host.pynn"
    m = sim.get_machine()
    assert m.n_chips == 0
    with pytest.raises(NotImplementedError, match="get_machine\\(\\).boot"):
        m.boot()
    sim.set_number_of_neurons_per_core(sim.IF_curr_exp, 100)
    sim.set_number_of_synapse_cores(sim.IF_curr_exp, 1)
    sim.set_allow_delay_extensions(sim.IF_curr_exp, True)
    with pytest.raises(TypeError, match="as a class"):
        sim.set_number_of_neurons_per_core("IF_curr_exp", 100)
    # classes without parameters, sPyNNaker's initial values as constructor arguments
    a = sim.Population(2, sim.IF_curr_exp, label="a")
    z = sim.Population(1, sim.Izhikevich(a=0.02, v=-60.0, u=-12.0), label="z")
    assert a.get("tau_m") == 20.0
    z.record("v")
    # a 1-neuron SpikeSourceArray with nested lists
    s = sim.Population(1, sim.SpikeSourceArray(spike_times=[[2.0, 7.0]]), label="s")
    s.record("spikes")
    # a failed Population leaves no half-built population behind
    n_before = len(sim.simulator.state.populations)
    with pytest.raises(Exception, match="tau_m must be > 0"):
        sim.Population(1, sim.IF_curr_exp(tau_m=-1.0), label="bad")
    assert len(sim.simulator.state.populations) == n_before
    # unknown additional parameters: a warning, and the Population is made; virtual_key silently
    with pytest.warns(UserWarning, match="bogus"):
        sim.Population(1, sim.IF_curr_exp(), label="w", additional_parameters={"bogus": 1})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sim.Population(1, sim.external_devices.SpikeInjector(), label="inj",
                       additional_parameters={"virtual_key": 0x70000})
    sim.run(10.0)
    assert [list(x) for x in _spikes(s)] == [[2.0, 7.0]]
    assert _v(z)[0, 0] == -60.0
    from rtod_host.pynn.utilities import neo_convertor

    spikes = neo_convertor.convert_spikes(s.get_data("spikes"))
    assert spikes.tolist() == [[0.0, 2.0], [0.0, 7.0]]
    assert neo_convertor.count_spikes(s.get_data("spikes")) == 2
    a.record("v")
    sim.run(3.0)
    v = neo_convertor.convert_data(a.get_data("v"), "v", run=0)
    assert v.shape[1] == 3 and set(v[:, 0]) == {0.0, 1.0}
    sim.end()


def test_live_poisson_rate_control():
    sim.setup(timestep=1.0, realtime=False, rng_seed=1)
    p = sim.Population(4, sim.SpikeSourcePoisson(rate=0.0), label="drive")
    p.record("spikes")
    ctl = sim.external_devices.SpynnakerPoissonControlConnection(poisson_labels=["drive"], local_port=None)
    sim.external_devices.add_poisson_live_rate_control(p, database_notify_port_num=ctl.local_port)
    sim.run(100.0)
    assert sum(len(x) for x in _spikes(p)) == 0
    ctl.set_rates("drive", [(i, 300.0) for i in range(4)])  # from the next tick on
    sim.run(100.0)
    counts = [len(x) for x in _spikes(p)]
    assert all(12 < c < 50 for c in counts)  # ~26 ticks of 100 with a spike at 300 Hz
    ctl.set_rate("drive", 2, 0.0)
    sim.run(100.0)
    after = [len(x) for x in _spikes(p)]
    assert after[2] == counts[2] and all(a > c for i, (a, c) in enumerate(zip(after, counts)) if i != 2)
    with pytest.raises(sim.ConfigurationError, match="Poisson labels"):
        ctl.set_rates("other", [(0, 1.0)])
    ctl.close()
    sim.end()


def test_rate_changed_between_runs():
    sim.setup(timestep=1.0, rng_seed=2)
    p = sim.Population(50, sim.SpikeSourcePoisson(rate=10.0))
    p.record("spikes")
    sim.run(1000.0)
    n1 = sum(len(x) for x in _spikes(p))
    p.set(rate=100.0)
    sim.run(1000.0)
    n2 = sum(len(x) for x in _spikes(p)) - n1
    assert 350 < n1 < 650 and 4300 < n2 < 5700
    sim.end()


# --------------------------------------------------------------------------- models

def test_dc_and_step_sources_act_like_i_offset_bit_for_bit():
    sim.setup(timestep=1.0)
    a = sim.Population(1, sim.IF_curr_exp(i_offset=0.0))
    b = sim.Population(1, sim.IF_curr_exp(i_offset=0.0))
    c = sim.Population(1, sim.IF_curr_exp(i_offset=0.0))
    a.inject(sim.DCSource(amplitude=0.7, start=10.0, stop=60.0))
    sim.StepCurrentSource(times=[10.0, 60.0], amplitudes=[0.7, 0.0]).inject_into(b)
    for p in (a, b, c):
        p.record(["v", "spikes"])
    sim.run(10.0)
    c.set(i_offset=0.7)
    sim.run(50.0)
    c.set(i_offset=0.0)
    sim.run(40.0)
    va, vb, vc = _v(a)[:, 0], _v(b)[:, 0], np.concatenate([
        s.filter(name="v")[0].magnitude[:, 0][:-1] for s in c.get_data("v").segments]
        + [c.get_data("v").segments[-1].filter(name="v")[0].magnitude[-1:, 0]])
    assert np.array_equal(va, vb)
    assert va[10] == -65.0 and va[11] > -65.0  # the current of tick 10 shows in v from tick 11
    assert np.array_equal(va, vc[:va.size])
    sim.end()


def test_delta_synapse_jumps_v_by_the_lif_step_of_w_over_dt():
    sim.setup(timestep=1.0)
    s = sim.Population(1, sim.SpikeSourceArray(spike_times=[[5.0]]))
    d = sim.Population(1, sim.IF_curr_delta(tau_m=20.0, cm=1.0, tau_refrac=0.0))
    sim.Projection(s, d, sim.OneToOneConnector(), sim.StaticSynapse(weight=2.0, delay=1.0))
    d.record("v")
    sim.run(10.0)
    v = _v(d)[:, 0]
    c = fx.chip_constants(dict(tau_m=20.0, cm=1.0, tau_syn_E=5, tau_syn_I=5, tau_refrac=0, v_rest=-65, v_reset=-65,
                               v_thresh=-50, i_offset=0), 0.0, 1.0)
    inp = 2 << 15  # weight 2.0 at shift 2 is exact; x 1/dt = 1.0
    alpha = fx.mul_kk(inp, c.R_raw) + fx.encode(-65.0)
    want = fx.sub(alpha, fx.mul_kk(c.exp_TC_raw, fx.sub(alpha, fx.encode(-65.0))))
    assert v[6] == -65.0 and v[7] == want / 2**15  # input at tick 6, v shows it from tick 7
    assert 1.9 < v[7] + 65.0 < 2.0
    sim.end()


def test_izhikevich_regular_spiking_and_float64_agree():
    out = {}
    for mode in ("fixed", "float64"):
        sim.setup(timestep=1.0, mode=mode)
        z = sim.Population(1, sim.Izhikevich(a=0.02, b=0.2, c=-65.0, d=8.0, i_offset=10.0))
        z.record(["spikes", "v", "u"])
        sim.run(500.0)
        out[mode] = _spikes(z)[0]
        u = z.get_data("u").segments[0].filter(name="u")[0].magnitude[:, 0]
        assert u[-1] != u[0]
        sim.end()
    assert len(out["fixed"]) >= 5
    assert abs(len(out["fixed"]) - len(out["float64"])) <= 1
    assert np.allclose(out["fixed"][:3], out["float64"][:3], atol=2.0)


def test_alpha_synapse_response_rises_then_decays():
    sim.setup(timestep=0.1)
    s = sim.Population(1, sim.SpikeSourceArray(spike_times=[[1.0]]))
    a = sim.Population(1, sim.IF_curr_alpha(tau_syn_E=2.0, tau_m=20.0))
    sim.Projection(s, a, sim.OneToOneConnector(), sim.StaticSynapse(weight=1.0, delay=0.1))
    a.record(["gsyn_exc", "v"])
    sim.run(30.0)
    g = a.get_data("gsyn_exc").segments[0].filter(name="gsyn_exc")[0].magnitude[:, 0]
    peak = int(np.argmax(g))
    assert 10 < peak < 60  # the alpha response peaks about tau after the input (tick 11)
    assert g[peak] > 0 and g[-1] < g[peak] / 2
    sim.end()


def test_ac_and_noisy_sources_run():
    sim.setup(timestep=1.0)
    p = sim.Population(2, sim.IF_curr_exp())
    p[0:1].inject(sim.ACSource(amplitude=1.0, offset=0.5, frequency=20.0, phase=0.0, start=5.0, stop=200.0))
    p[1:2].inject(sim.NoisyCurrentSource(mean=0.5, stdev=0.2, start=5.0, stop=200.0, dt=1.0))
    p.record("v")
    sim.run(200.0)
    v = _v(p)
    assert (v[:6] == -65.0).all() and (v[7:, 0] != -65.0).any() and (v[7:, 1] != -65.0).any()
    sim.end()


SPYNNAKER_SCRIPT = '''
import numpy
import pyNN.spiNNaker as p
from pyNN.random import NumpyRNG, RandomDistribution
from spynnaker.pyNN.utilities import neo_convertor

p.setup(timestep=1.0, min_delay=1.0, max_delay=144.0, time_scale_factor=1)
p.set_number_of_neurons_per_core(p.IF_curr_exp, 64)
rng = NumpyRNG(seed=42)
stim = p.Population(20, p.SpikeSourcePoisson(rate=30.0), label="stim", additional_parameters={"seed": 3})
exc = p.Population(40, p.IF_curr_exp, {"tau_refrac": 2.0}, label="exc")
inh = p.Population(10, p.IF_cond_exp(), label="inh")
izk = p.Population(5, p.Izhikevich(a=0.02, b=0.2, c=-65.0, d=6.0, i_offset=0.0), label="izk")
alpha = p.Population(3, p.IF_curr_alpha(tau_syn_E=2.0), label="alpha")
exc.initialize(v=RandomDistribution("uniform", low=-65.0, high=-55.0, rng=rng))
p.Projection(stim, exc, p.FixedProbabilityConnector(0.3, rng=rng),
             p.StaticSynapse(weight=RandomDistribution("normal_clipped", mu=1.5, sigma=0.2, low=0.0, high=3.0, rng=rng),
                             delay=RandomDistribution("uniform", low=1.0, high=5.0, rng=rng)))
p.Projection(exc, inh, p.FixedNumberPreConnector(5, rng=rng), p.StaticSynapse(weight=0.05, delay=2.0))
p.Projection(inh, exc, p.AllToAllConnector(), p.StaticSynapse(weight=0.3, delay=1.0), receptor_type="inhibitory")
p.Projection(stim, alpha, p.FromListConnector([(0, 0, 2.0, 1.0), (1, 1, 2.0, 3.0)]))
stdp = p.STDPMechanism(
    timing_dependence=p.SpikePairRule(tau_plus=20.0, tau_minus=20.0, A_plus=0.01, A_minus=0.012),
    weight_dependence=p.MultiplicativeWeightDependence(w_min=0.0, w_max=10.0), weight=6.0, delay=1.0)
plastic = p.Projection(exc, izk, p.FixedProbabilityConnector(0.5, rng=rng), stdp, receptor_type="excitatory")
exc[0:5].inject(p.DCSource(amplitude=0.5, start=50.0, stop=150.0))
exc.record(["spikes", "v"])
inh.record("spikes")
izk.record("all")
alpha.record(["v", "gsyn_exc"], indexes=[0, 1])
p.run(200)
w_before = plastic.get("weight", format="array")
p.run(200)
w_after = plastic.get("weight", format="array")
data = exc.get_data()
spikes = neo_convertor.convert_spikes(data)
RESULT = dict(name=p.name(), exc=neo_convertor.count_spikes(data), inh=inh.get_spike_counts(),
              izk=sum(len(s) for s in izk.get_data("spikes").segments[0].spiketrains),
              v=exc.spinnaker_get_data("v").shape, changed=int(numpy.nansum(w_before != w_after)),
              spikes=spikes.shape, t=p.get_current_time())
p.end()
'''


def test_a_spynnaker_style_script_runs_with_its_import_lines_changed(tmp_path):
    import runpy

    text = SPYNNAKER_SCRIPT.replace("import pyNN.spiNNaker as p", "import rtod_host.pynn as p").replace(
        "from spynnaker.pyNN.utilities import neo_convertor", "from rtod_host.pynn.utilities import neo_convertor")
    assert text.count("rtod_host") == 2
    f = tmp_path / "script.py"
    f.write_text(text)
    r = runpy.run_path(str(f))["RESULT"]
    assert r["name"] == "rtod_host.pynn" and r["t"] == 400.0
    assert r["exc"] > 100 and sum(r["inh"].values()) > 0 and r["izk"] > 0
    assert r["v"] == (40 * 401, 3) and r["spikes"] == (r["exc"], 2)
    assert r["changed"] > 0  # the plastic weights learnt between the two runs


def test_izhikevich_starts_from_its_initial_u():
    # v = -70, u = -14 (PyNN's defaults) is the resting point of a = 0.02, b = 0.2
    sim.setup(timestep=1.0)
    z = sim.Population(2, sim.Izhikevich())
    z[1:2].initialize(u=-10.0)
    z.record(["v", "u"])
    sim.run(50.0)
    v = _v(z)
    u = z.get_data("u").segments[0].filter(name="u")[0].magnitude
    assert u[0].tolist() == [-14.0, -10.0]
    assert np.abs(v[:, 0] + 70.0).max() < 0.5  # stays at rest
    assert v[1:, 1].min() < -74.0  # a larger u pulls v down
    sim.end()
