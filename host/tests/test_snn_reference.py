"""The reference backend: timing of recorded variables, exact values, other
parameter sets, fixed vs float64, batch == single."""
import math

import numpy as np
import pytest

from rtod_host.snn.fixed import ACCUM_ONE, chip_constants
from rtod_host.snn.network import NetworkSpec
from rtod_host.snn.reference import BatchReference, ReferenceBackend, constant_isi_train, run_train
from rtod_host.snn.registry import make_backend


@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_tick_semantics(mode):
    b = make_backend("reference", NetworkSpec(), mode=mode)
    T = 5
    for _ in range(T):
        assert b.step() == []
    b.inject()  # during tick T
    for _ in range(10):
        b.step()
    rec = b.recording()
    assert b.t_ms == T + 10
    assert list(rec.input_spikes_ms) == [T]
    assert list(rec.times_ms) == list(range(T + 10))
    inc = 0.90625 if mode == "fixed" else (5.0 * (1 - math.exp(-0.2)))
    assert rec.gsyn_exc[T] == 0.0 and rec.gsyn_exc[T + 1] == pytest.approx(inc, abs=1e-12)  # gsyn at T+1
    assert rec.v[T + 1] == -65.0 and rec.v[T + 2] > -65.0  # v at T+2


@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_output_stamped_at_crossing_tick(mode):
    spec = NetworkSpec().with_overrides({"weight_nA": 3.0, "v_thresh": -63.0})  # one spike crosses at once
    b = ReferenceBackend(spec, mode)
    b.step()
    b.inject()  # tick T = 1
    b.step()  # tick 1
    assert b.step() == [0]  # tick 2 = T + 1: crosses in its update
    rec = b.recording()
    assert list(rec.spikes_ms) == [2]
    assert rec.v[2] == -65.0  # v before the update of the crossing tick
    assert b.v_mV == -65.0  # reset in the same tick


def test_epsp_peak_exact_fixed():
    b = ReferenceBackend()
    b.run_train([0], 60)
    v = b.raw_v()
    assert v[:4] == [-2129920, -2129920, -2100376, -2076481]
    assert max(v) == -1990004  # -60.7301025390625 mV
    assert v.index(max(v)) == 17
    assert b.recording().v.max() == -1990004 / ACCUM_ONE


def test_refractory_two_ms_keeps_v_and_synapse_decays():
    spec = NetworkSpec().with_overrides({"tau_refrac": 2.0})
    assert chip_constants(spec.cell, 1.0, 1.0).T_refract == 2
    b = ReferenceBackend(spec)
    rec = b.run_train(constant_isi_train(3, 300), 300)
    t = int(rec.spikes_ms[0])
    assert t == 9
    assert rec.v[t + 1] == rec.v[t + 2] == rec.v[t + 3] == -65.0  # reset, then 2 refractory ticks
    assert rec.v[t + 4] != -65.0
    g = rec.gsyn_exc
    # ticks t+1, t+2 are refractory; the spike injected at t (=9) acts at t+1
    assert g[t + 1] == pytest.approx(g[t] * 0.8187467 + 0.90625, abs=1e-4)  # input accumulates
    assert g[t + 2] == pytest.approx(g[t + 1] * 0.8187467, abs=1e-4)  # and decays


@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_i_offset_fires_alone(mode):
    spec = NetworkSpec().with_overrides({"i_offset": 0.1})  # 10 mV asymptote > 5.5 mV
    rec = ReferenceBackend(spec, mode).run_train([], 500)
    assert list(rec.spikes_ms) == [79, 159, 239, 319, 399, 479]
    # analytic: V(t) = -65 + 10(1 - e^(-t/100)) reaches -59.5 at t = 100 ln(1/0.45) = 79.85 -> 80th update = tick 79
    assert math.ceil(100 * math.log(1 / 0.45)) - 1 == 79


def test_v_reset_differs_from_rest():
    spec = NetworkSpec().with_overrides({"v_reset": -70.0, "weight_nA": 3.0, "v_thresh": -63.0})
    b = ReferenceBackend(spec)
    rec = b.run_train([0], 5)
    assert list(rec.spikes_ms) == [1] and rec.v[2] == -70.0


def test_fixed_vs_float64_constant_isis():
    """Same output spike times for ISIs 1..40 ms over 2 s, except where a
    threshold crossing sits within a few microvolts: computed here, not listed."""
    differ = {}
    for isi in range(1, 41):
        tr = constant_isi_train(isi, 2000)
        a = run_train(tr, 2000, mode="fixed")
        f = run_train(tr, 2000, mode="float64")
        A, F = set(a.spikes_ms.tolist()), set(f.spikes_ms.tolist())
        if A != F:
            t0 = min(A ^ F)
            # the model that did *not* fire at t0 ended that tick just below threshold
            quiet = f if t0 in A else a
            margin = -59.5 - quiet.v[t0 + 1]
            gap = abs(a.v[t0] - f.v[t0])  # how far the two models are apart there
            differ[isi] = (t0, margin, gap, len(A) - len(F))
    # measured: ISI 20 (tick 87: float64 crosses, fixed ends 1.98 uV below) and
    # ISI 21 (tick 67: 0.18 uV below); afterwards the trains are shifted by one
    # tick for a while and the spike counts stay equal.
    assert sorted(differ) == [20, 21]
    for isi, (t0, margin, gap, dcount) in differ.items():
        assert 0 < margin < 0.005, (isi, margin)  # < 5 uV below threshold
        assert gap < 0.005  # the models differ by ~2 uV there: enough to flip the tick
        assert dcount == 0


@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_batch_equals_single_runs(mode):
    rng = np.random.default_rng(1)
    specs = NetworkSpec()
    trains = [sorted(set(rng.integers(0, 800, size=int(rng.integers(5, 120))).tolist())) for _ in range(25)]
    trains[0] = constant_isi_train(20, 800)
    trains[1] = []
    batch = BatchReference(len(trains), specs, mode)
    outs = batch.run_trains(trains, 800)
    for tr, out in zip(trains, outs):
        single = run_train(tr, 800, specs, mode)
        assert out == single.spikes_ms.tolist()
    # final state identical too (fixed mode: exact ints)
    if mode == "fixed":
        b = ReferenceBackend(specs, mode)
        b.run_train(trains[0], 800)
        assert int(batch.V[0]) == b.raw_state()[1] and int(batch.I[0]) == b.raw_state()[2]


def test_batch_refractory_and_offset_params():
    spec = NetworkSpec().with_overrides({"tau_refrac": 2.0, "i_offset": 0.05})
    tr = constant_isi_train(4, 600)
    out = BatchReference(1, spec).run_trains([tr], 600)[0]
    assert out == run_train(tr, 600, spec).spikes_ms.tolist()


def test_quiescent_fast_path_is_exact():
    # after activity, V settles on a fixed point a few ulp above rest; the
    # skip must give exactly the same as computing every tick (batch never skips)
    tr = [0, 10, 20, 900, 3000]
    a = run_train(tr, 4000)
    b = BatchReference(1, NetworkSpec(), "fixed", record_v=True)
    b.run_trains([tr], 4000)
    vb = np.array([x[0] for x in b.v_trace]) / ACCUM_ONE
    assert np.array_equal(a.v, vb)


def test_unknown_mode_and_backend():
    with pytest.raises(ValueError):
        ReferenceBackend(mode="float32")
    with pytest.raises(ValueError):
        make_backend("brian2")


# ------------------------------------------------------------ quiet()
from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(mode=st.sampled_from(["fixed", "float64"]), weight=st.floats(0.2, 3.9), thresh=st.floats(-64.5, -50.0),
       i_offset=st.sampled_from([0.0, 0.05, 0.3]), injections=st.lists(st.integers(0, 60), max_size=12),
       after=st.integers(0, 80))
def test_quiet_means_no_spike_before_the_next_input(mode, weight, thresh, i_offset, injections, after):
    """The scheduler lets the robot run ahead of a host whose neuron is
    quiet(); so quiet() must never be True when a spike can still come
    without new input: run on from every quiet state without injecting and
    look for one."""
    spec = NetworkSpec().with_overrides({"weight_nA": weight, "v_thresh": thresh, "i_offset": i_offset})
    b = ReferenceBackend(spec, mode, record=False)
    inj = set(injections)
    quiet_seen = 0
    for T in range(max(injections, default=0) + after + 1):
        if T in inj:
            b.inject()
        if b.quiet():
            quiet_seen += 1
            probe = ReferenceBackend(spec, mode, record=False)
            probe._put_state(*b._get_state())
            probe._ring[:] = b._ring
            assert all(probe.step() == [] for _ in range(400)), f"quiet at tick {T} but it spiked"
        b.step()
    if i_offset == 0.0 and not injections:
        assert quiet_seen > 0    # a neuron at rest with nothing queued is quiet


def test_quiet_is_false_while_input_is_queued_or_current_can_still_cross():
    spec = NetworkSpec().with_overrides({"weight_nA": 3.0, "v_thresh": -63.0})
    b = ReferenceBackend(spec, "fixed", record=False)
    assert b.quiet()
    b.inject()
    assert not b.quiet()          # in the delay ring
    b.step()
    assert not b.quiet()          # current big enough to cross


@pytest.mark.parametrize("accelerated", [False, True], ids=["python", "native"])
@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_run_idle_with_injections_and_first_spike(mode, accelerated):
    """run_idle(n, inject=(first, period)) is inject() at those tick offsets
    and step() for each tick, stopping at the first spike; first_spike
    predicts that tick and leaves the neuron, its ring and its recording as
    they were. Random histories, schedules and lengths."""
    import random

    rnd = random.Random(7)
    hits = 0
    for _ in range(200):
        pre = [rnd.random() < 0.3 for _ in range(rnd.randrange(0, 40))]
        n, first, period = rnd.randrange(1, 300), rnd.randrange(0, 30), rnd.randrange(1, 12)
        a, b = ReferenceBackend(mode=mode), ReferenceBackend(mode=mode)
        if accelerated:
            native = pytest.importorskip("rtod_link.native")
            k = native.load_rig_module("kernel")
            b.set_accelerator(k.fixed_neuron_run if mode == "fixed" else k.float_neuron_run)
        for be in (a, b):
            for x in pre:
                if x:
                    be.inject()
                be.step()
        want = None
        for i in range(n):
            if i >= first and (i - first) % period == 0:
                a.inject()
            if a.step():
                want = i
                break
        before = (b.raw_state(), list(b._ring), len(b.recording().times_ms))
        assert b.first_spike(n, (first, period)) == want
        assert (b.raw_state(), list(b._ring), len(b.recording().times_ms)) == before
        got = b.run_idle(n, (first, period))
        assert (None if got is None else got[0]) == want
        hits += want is not None
        assert a.raw_state() == b.raw_state() and list(a._ring) == list(b._ring)
        ra, rb = a.recording(), b.recording()
        for f in ("times_ms", "v", "gsyn_exc", "spikes_ms", "input_spikes_ms"):
            assert np.array_equal(getattr(ra, f), getattr(rb, f)), f
    assert hits > 20   # the schedules make it spike
