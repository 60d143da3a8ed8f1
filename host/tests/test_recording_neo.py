"""Recordings convert to neo as PyNN's get_data() lays them out."""
import numpy as np
import pytest

neo = pytest.importorskip("neo", reason="neo comes with PyNN (the nest extra)")

from rtod_host.snn.reference import run_train  # noqa: E402


def test_to_neo_matches_the_arrays():
    rec = run_train([10, 30, 50, 70, 90], 200)
    block = rec.to_neo()
    seg = block.segments[0]
    v = next(s for s in seg.analogsignals if s.name == "v")
    g = next(s for s in seg.analogsignals if s.name == "gsyn_exc")
    assert v.shape == (len(rec.times_ms), 1) and str(v.units.dimensionality) == "mV"
    assert np.array_equal(v.magnitude[:, 0], rec.v)
    assert np.array_equal(g.magnitude[:, 0], rec.gsyn_exc)
    assert float(v.sampling_period.rescale("ms").magnitude) == 1.0
    out = next(st for st in seg.spiketrains if st.annotations["source"] == "output")
    inj = next(st for st in seg.spiketrains if st.annotations["source"] == "injector")
    assert out.magnitude.tolist() == [float(t) for t in rec.spikes_ms]
    assert inj.magnitude.tolist() == [10.0, 30.0, 50.0, 70.0, 90.0]
    assert len(out) > 0
