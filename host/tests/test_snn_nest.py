"""Cross-check with NEST (pyNN.nest): same output spike count within a
tolerance. Measured: identical counts (and times) for the trains below;
the tolerance allows 1 spike or 2 %, whichever is larger, because NEST
integrates the synaptic current exactly (no 0.9063 scaling, float64) and a
crossing within microvolts of threshold can move."""
import importlib.util
import warnings

import numpy as np
import pytest

from rtod_host.snn.network import NetworkSpec
from rtod_host.snn.reference import constant_isi_train, run_train


def _nest_ok():
    if importlib.util.find_spec("pyNN") is None or importlib.util.find_spec("nest") is None:
        return False
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import pyNN.nest  # noqa: F401
        return True
    except Exception:
        return False


pytestmark = pytest.mark.skipif(not _nest_ok(), reason="pyNN.nest / NEST not importable")


def _tol(n):
    return max(1, int(0.02 * n))


TRAINS = {f"isi{isi}": constant_isi_train(isi, 2000) for isi in (3, 8, 15, 25, 40, 80, 150, 160, 300)}
rng = np.random.default_rng(7)
TRAINS["poisson"] = sorted(set(np.cumsum(rng.exponential(12.0, 200)).astype(int).tolist()))


@pytest.mark.parametrize("name", sorted(TRAINS))
def test_counts_match_reference(name):
    from rtod_host.snn.nest_backend import NestBackend
    tr = [t for t in TRAINS[name] if t < 2000]
    b = NestBackend(NetworkSpec())
    try:
        rn = b.run_train(tr, 2000)
    finally:
        b.close()
    for mode in ("fixed", "float64"):
        rr = run_train(tr, 2000, mode=mode)
        assert abs(len(rn.spikes_ms) - len(rr.spikes_ms)) <= _tol(len(rr.spikes_ms)), (mode, name)


def test_stepped_lag_and_recording():
    from rtod_host.snn.nest_backend import OUTPUT_LAG_TICKS, NestBackend
    tr = constant_isi_train(20, 400)
    b = NestBackend(NetworkSpec())
    try:
        stepped = []
        for t in range(400):
            if t in tr:
                b.inject()
            if b.step():
                stepped.append(b.t_ms - 1 - OUTPUT_LAG_TICKS)  # step() of tick T reports tick T - 2
        rec = b.recording()
    finally:
        b.close()
    ref = run_train(tr, 400, mode="float64")
    assert stepped and stepped == rec.spikes_ms.tolist()[:len(stepped)]
    assert abs(len(rec.spikes_ms) - len(ref.spikes_ms)) <= 1
    first = int(ref.spikes_ms[0])
    assert int(rec.spikes_ms[0]) == first
    # same V to within 1 uV up to the first output spike (later a crossing can move by a tick)
    assert np.nanmax(np.abs(rec.v[:first + 1] - ref.v[:first + 1])) < 1e-3
    assert list(rec.input_spikes_ms) == tr
