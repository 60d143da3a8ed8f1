"""rtod_host.pynn's C++ tick path (rtod_host._pynn, rtod_host.pynn.native)
against the numpy path it was ported from: random networks (IF_curr_exp and
IF_cond_exp populations with random and per-neuron parameters, Poisson and
array sources, every kind of connector, constant and varying delays, both
receptors, an STDP projection, a current source, recording at several
sampling intervals, two runs and a reset) run through both; spikes,
recordings, final state and the STDP weights must be identical, bit for bit. Also random states far
outside the range where nothing wraps, and the kernel's argument checks."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pyNN")

import rtod_host.pynn as sim  # noqa: E402
from rtod_host.pynn import engine as E  # noqa: E402
from rtod_host.pynn import native  # noqa: E402

RD = sim.RandomDistribution


def _network(seed: int, mode: str):
    """A random network; returns the populations and the STDP projection."""
    r = np.random.default_rng(seed)
    sim.setup(timestep=1.0, min_delay=1.0, mode=mode, realtime=False, rng_seed=seed)
    nrng = sim.NumpyRNG(seed=seed + 100)
    pops = []
    for j in range(3):
        n = int(r.integers(20, 120))
        cond = bool(r.integers(0, 2)) if j else False
        cell = dict(tau_m=float(r.uniform(8, 30)), tau_refrac=float(r.choice([0.0, 1.0, 2.0, 3.5])),
                    tau_syn_E=float(r.uniform(2, 8)), tau_syn_I=float(r.uniform(3, 10)),
                    v_thresh=float(r.uniform(-56, -50)), i_offset=float(r.uniform(0.0, 0.4)))
        if j == 1:  # per-neuron parameters
            cell["tau_m"] = RD("uniform", (10.0, 25.0), rng=nrng)
            cell["i_offset"] = RD("uniform", (0.0, 0.8), rng=nrng)
        p = sim.Population(n, (sim.IF_cond_exp if cond else sim.IF_curr_exp)(**cell), label=f"cells{j}")
        p.initialize(v=RD("uniform", (-65.0, -52.0), rng=nrng))
        pops.append((p, cond))
    poisson = sim.Population(40, sim.SpikeSourcePoisson(rate=float(r.uniform(20, 60))), label="poisson")
    times = [sorted(set(r.integers(1, 300, 8).tolist())) for _ in range(10)]
    array = sim.Population(10, sim.SpikeSourceArray(spike_times=[[float(t) for t in ts] for ts in times]),
                           label="array")
    connectors = [
        lambda: sim.FixedProbabilityConnector(float(r.uniform(0.05, 0.3)), rng=nrng),
        lambda: sim.AllToAllConnector(allow_self_connections=False),
        lambda: sim.FixedNumberPreConnector(int(r.integers(2, 10)), with_replacement=True, rng=nrng),
        lambda: sim.FixedTotalNumberConnector(int(r.integers(50, 300)), rng=nrng),
    ]

    def w(cond, scale):
        return (0.004 if cond else 0.3) * scale

    for (post, cond) in pops:
        sim.Projection(poisson, post, connectors[int(r.integers(0, 4))](),
                       sim.StaticSynapse(weight=w(cond, 1.5), delay=1.0), receptor_type="excitatory")
        sim.Projection(array, post, sim.FixedProbabilityConnector(0.5, rng=nrng),
                       sim.StaticSynapse(weight=RD("uniform", (w(cond, 0.5), w(cond, 3.0)), rng=nrng),
                                         delay=RD("uniform", (1.0, 12.0), rng=nrng)))
        for (pre, _c) in pops:
            receptor = "inhibitory" if r.integers(0, 3) == 0 else "excitatory"
            delay = float(r.choice([1.0, 2.0, 5.0])) if r.integers(0, 2) else RD("uniform", (1.0, 20.0), rng=nrng)
            weight = w(cond, float(r.uniform(0.1, 0.8)))
            if r.integers(0, 2):
                weight = RD("uniform", (0.2 * weight, weight), rng=nrng)
            sim.Projection(pre, post, connectors[int(r.integers(0, 4))](),
                           sim.StaticSynapse(weight=weight, delay=delay), receptor_type=receptor)
    (a, _), (b, cond_b) = pops[0], pops[1]
    sim.Projection(a, a, sim.OneToOneConnector(), sim.StaticSynapse(weight=0.2, delay=3.0))
    plastic = None
    if mode == "fixed":  # STDP runs in fixed mode only
        stdp = sim.STDPMechanism(timing_dependence=sim.SpikePairRule(tau_plus=16.7, tau_minus=33.7, A_plus=0.01,
                                                                     A_minus=0.012),
                                 weight_dependence=sim.AdditiveWeightDependence(w_min=0.0, w_max=w(cond_b, 2.0)),
                                 weight=w(cond_b, 0.5), delay=2.0)
        plastic = sim.Projection(a, b, sim.FixedProbabilityConnector(0.1, rng=nrng), stdp,
                                 receptor_type="excitatory")
    pops[2][0][: max(1, pops[2][0].size // 3)].inject(sim.DCSource(amplitude=0.3, start=50.0, stop=150.0))
    a.record(["spikes", "v", "gsyn_exc", "gsyn_inh"])
    b.record(["spikes", "v"], sampling_interval=3.0)
    pops[2][0][::2].record(["spikes", "gsyn_exc"])
    poisson.record("spikes")
    return [p for p, _ in pops], poisson, plastic


def _run(seed: int, mode: str, use_native: bool, monkeypatch):
    monkeypatch.setattr(native, "ENABLED", use_native)
    pops, poisson, plastic = _network(seed, mode)
    sim.run(137.0)
    sim.run(163.0)  # two runs: the state carries over
    sim.reset()  # a new segment: the same run again from the initial state
    sim.run(60.0)
    eng = sim.simulator.state.engine
    kinds = [bool(g._nat) for g in eng.groups if g.is_neuron]
    block_kinds = [bool(b._nat) for b in eng.blocks if not isinstance(b, E.PlasticBlock)]
    out = {"state": [(g.V.copy(), g.Ie.copy(), g.Ii.copy(), g.rt.copy(), g.rings.copy())
                     for g in eng.groups if g.is_neuron]}
    for p in pops + [poisson]:
        segs = p.get_data().segments
        assert len(segs) == 2
        out[p.label] = [([st.magnitude.tolist() for st in seg.spiketrains],
                         [(s.name, np.asarray(s.magnitude)) for s in seg.analogsignals]) for seg in segs]
    if plastic is not None:
        out["stdp"] = np.asarray(plastic.get("weight", format="array"))
    sim.end()
    return out, kinds, block_kinds


def _same(a, b, where=""):
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=True), where
        if a.dtype.kind == "f":  # the same bits (signed zeros too)
            assert np.array_equal(np.signbit(a), np.signbit(b)), where
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    else:
        assert a == b, where


@pytest.mark.parametrize("mode", ["fixed", "float64"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_networks_native_equals_numpy(seed, mode, monkeypatch):
    ref, k0, b0 = _run(seed, mode, False, monkeypatch)
    got, k1, b1 = _run(seed, mode, True, monkeypatch)
    assert not any(k0) and not any(b0)
    assert all(k1) and all(b1) and len(k1) == 3 and len(b1) >= 10  # every group and static block native
    spikes = sum(len(s) for lab in ("cells0", "cells1", "cells2") for s in ref[lab][0][0])
    assert spikes > 200  # the networks are active
    _same(got, ref)
    if mode == "fixed":  # the plastic weights moved (and moved the same way on both paths)
        assert not np.array_equal(np.nan_to_num(ref["stdp"]), np.nan_to_num(_run_initial_stdp(seed, mode, monkeypatch)))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_networks_chunked_delivery_equals_numpy(seed, monkeypatch):
    """The same networks with the kernel's chunked delivery forced on every
    static block (a pass covers 5 ring elements, so the populations of
    20-120 neurons take many): bit for bit the numpy path's results."""
    make = native.synapse_kernel
    chunked = []

    def small_chunks(b):
        nat = make(b)
        if nat:
            nat.chunk = 5
            chunked.append(nat.ascending)
        return nat

    ref, _, _ = _run(seed, "fixed", False, monkeypatch)
    monkeypatch.setattr(native, "synapse_kernel", small_chunks)
    got, _, b1 = _run(seed, "fixed", True, monkeypatch)
    assert all(b1) and len(chunked) == len(b1)
    assert sum(chunked) >= 5  # most connectors build ascending rows: those blocks took the chunked path
    _same(got, ref)


@pytest.mark.parametrize("weights", ["constant", "per-synapse"])
@pytest.mark.parametrize("chunk", [1, 7, 64, 299, 300, 16384])
def test_chunked_delivery_equals_numpy(weights, chunk):
    """Rows with ascending targets (and repeats), a tick's spikes with
    repeats, constant delay: the chunked delivery of every chunk size adds
    exactly what the numpy path adds; a block with one descending row takes
    the plain loop, with the same result."""
    r = np.random.default_rng(chunk)
    n_pre, n_post, n_syn = 200, 300, 5000
    post = E.NeuronGroup(n_post, "post", "curr", "fixed", 1.0)
    pre = E.InjectorGroup(n_pre, "pre")
    pre_idx, post_idx = r.integers(0, n_pre, n_syn), r.integers(0, n_post, n_syn)
    order = np.lexsort((post_idx, pre_idx))
    pre_idx, post_idx = pre_idx[order], post_idx[order]
    w = np.full(n_syn, 17) if weights == "constant" else r.integers(1, 900, n_syn)
    post.set_ring_length(E.ring_length(3), 0)
    base = r.integers(0, 100, post.rings.shape).astype(post.dtype)
    idx = np.sort(np.concatenate([r.integers(0, n_pre, 150), [3, 3, 3]]))
    for descending_row in (False, True):
        if descending_row:  # row 3's targets reversed: not ascending any more
            a, b = np.searchsorted(pre_idx, 3), np.searchsorted(pre_idx, 3, side="right")
            assert b - a > 2 and post_idx[a] < post_idx[b - 1]
            post_idx = post_idx.copy()
            post_idx[a:b] = post_idx[a:b][::-1]
        out = []
        for use_native in (False, True):
            blk = E.SynapseBlock(pre, post, E.EXC, pre_idx, post_idx, w, np.full(n_syn, 2))
            if use_native:
                blk._nat = native.synapse_kernel(blk)
                blk._nat.chunk = chunk
                assert blk._nat.ascending is not descending_row
            else:
                blk._nat = False
            post.rings = base.copy()
            for tick in (5, 6):
                blk.deliver(idx, tick)
            out.append(post.rings.copy())
        _same(out[1], out[0])
        assert not np.array_equal(out[0], base)


def _run_initial_stdp(seed, mode, monkeypatch):
    """The STDP weights before any run (the test above must see them change)."""
    monkeypatch.setattr(native, "ENABLED", True)
    _pops, _poisson, plastic = _network(seed, mode)
    w = np.asarray(plastic.get("weight", format="array"))
    sim.end()
    return w


@pytest.mark.parametrize("mode", ["fixed", "float64"])
@pytest.mark.parametrize("cond", [False, True])
def test_states_outside_the_no_wrap_box(mode, cond):
    """Random states (V near the int32 limits, large synaptic values,
    refractory counts) through one tick of both paths: the numpy path
    wraps per operation there, the kernel always does."""
    r = np.random.default_rng(7 + cond)
    n = 4000
    fixed = mode == "fixed"

    def group():
        g = E.NeuronGroup(n, "g", "cond" if cond else "curr", mode, 1.0)
        params = dict(tau_m=r.uniform(1, 200, n), cm=r.uniform(0.1, 5, n), tau_syn_E=r.uniform(0.5, 20, n),
                      tau_syn_I=r.uniform(0.5, 20, n), tau_refrac=r.choice([0.0, 2.0, 5.0], n),
                      v_rest=r.uniform(-80, 20, n), v_reset=r.uniform(-80, -40, n), v_thresh=r.uniform(-60, 60, n),
                      i_offset=r.uniform(-50, 50, n), e_rev_E=r.uniform(-10, 10, n), e_rev_I=r.uniform(-90, -60, n))
        g.set_parameters(params)
        g.set_ring_length(4, 0)
        g.shift = [int(r.integers(0, 6)), int(r.integers(0, 6))]
        return g

    a = group()
    r = np.random.default_rng(7 + cond)
    b = group()
    lim = 2 ** 31 - 1
    if fixed:
        V = r.integers(-lim, lim, n)
        Ie, Ii = r.integers(-lim, lim, n), r.integers(-lim, lim, n)
        rings = r.integers(0, 0x1FFFF, (2, 4, n))
    else:
        V = r.uniform(-1e4, 1e4, n)
        Ie, Ii = r.uniform(-1e3, 1e3, n), r.uniform(-1e3, 1e3, n)
        rings = r.uniform(0, 50, (2, 4, n))
    rt = r.integers(-2, 4, n)
    for g in (a, b):
        g.V, g.Ie, g.Ii, g.rt, g.rings = V.copy(), Ie.copy(), Ii.copy(), rt.copy(), rings.copy()
    a._nat = False
    fired_a = [a.update(t) for t in range(6)]
    fired_b = [b.update(t) for t in range(6)]
    assert b._nat  # the kernel ran
    assert sum(len(f) for f in fired_a) > 100
    _same([f for f in fired_b], [f for f in fired_a])
    for name in ("V", "Ie", "Ii", "rt", "rings"):
        _same(getattr(b, name), getattr(a, name), name)


def test_kernel_refuses_wrong_arrays():
    k = native.kernel()
    g = k.FixedLif(3, False, False, [np.zeros(1, dtype=np.int64)] * 13)
    V = np.zeros(3, dtype=np.int64)
    with pytest.raises(ValueError, match="wrong dtype"):
        g.update(np.zeros(3), V.copy(), V.copy(), V.copy())
    with pytest.raises(ValueError, match="size 4, expected 3"):
        g.update(np.zeros(4, dtype=np.int64), V.copy(), V.copy(), V.copy())
    with pytest.raises(ValueError, match="C-contiguous"):
        g.update(np.zeros(6, dtype=np.int64)[::2], V.copy(), V.copy(), V.copy())
    with pytest.raises(ValueError, match="13 parameter columns"):
        k.FixedLif(3, False, False, [np.zeros(1, dtype=np.int64)] * 12)
    ip = np.array([0, 1, 2], dtype=np.int64)
    with pytest.raises(ValueError, match="target is out of range"):
        k.Synapses(True, ip, np.array([0, 5], dtype=np.int32), 3, 1, 3)
    s = k.Synapses(True, ip, np.array([0, 2], dtype=np.int32), 3, 1, 3)
    ring = np.zeros((2, 3), dtype=np.int64)
    s.deliver(np.array([1, 1, 0]), 0, ring, 1)
    assert ring.tolist() == [[0, 0, 0], [3, 0, 6]]
    with pytest.raises(ValueError, match="presynaptic index out of range"):
        s.deliver(np.array([2]), 0, ring, 1)


@pytest.mark.parametrize("mode", ["fixed", "float64"])
@pytest.mark.parametrize("delays", ["constant", "varying"])
@pytest.mark.parametrize("spiking", [1, 5, 60, 400])
def test_delivery_equals_numpy_sparse_and_dense(mode, delays, spiking):
    """One block, a tick's spikes (with repeats, as a Poisson source's) into
    rings already holding input: every ring element identical (float64:
    numpy's bincount-then-add when the synapses outnumber a quarter of the
    elements, np.add.at below, in the same order)."""
    r = np.random.default_rng(spiking + (delays == "varying"))
    n_pre, n_post, n_syn = 500, 300, 6000
    post = E.NeuronGroup(n_post, "post", "curr", mode, 1.0)
    pre = E.InjectorGroup(n_pre, "pre")
    w = r.integers(1, 900, n_syn) if mode == "fixed" else r.uniform(0.0, 2.0, n_syn)
    d = np.full(n_syn, 3) if delays == "constant" else r.integers(1, 30, n_syn)
    pre_idx = r.integers(0, n_pre, n_syn)
    b_np = E.SynapseBlock(pre, post, E.INH, pre_idx, r.integers(0, n_post, n_syn), w, d)
    b_nat = E.SynapseBlock(pre, post, E.INH, np.repeat(np.arange(n_pre), np.diff(b_np.indptr)), b_np.target,
                           b_np.weight, b_np.delay)
    b_np._nat = False
    post.set_ring_length(E.ring_length(30), 0)
    base = (r.integers(0, 100, post.rings.shape) if mode == "fixed" else r.uniform(0, 1, post.rings.shape))
    idx = np.sort(r.integers(0, n_pre, spiking))
    out = []
    for blk in (b_np, b_nat):
        post.rings = base.astype(post.dtype).copy()
        for tick in (5, 6):
            blk.deliver(idx, tick)
        out.append(post.rings.copy())
    assert b_nat._nat
    _same(out[1], out[0])
    assert not np.array_equal(out[0], base)
