import pytest

from rtod_host.snn.network import NetworkSpec
from rtod_host.snn.windows import (check_prediction, fires_on_isi, firing_window, fires_from,
                                   minimum_firing_potential, simulate_isi, threshold_isi)


@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_minimum_firing_potential_is_a_boundary(mode):
    s = NetworkSpec()
    v = minimum_firing_potential(s, 0.0, mode)
    assert -64.0 < v < -63.0
    assert fires_from(s, v, 0.0, mode)
    assert not fires_from(s, v - (1 / 32768 if mode == "fixed" else 1e-6), 0.0, mode)
    # current still flowing lowers it
    assert minimum_firing_potential(s, 0.5, mode) < v


def test_minimum_firing_potential_fixed_exact():
    assert minimum_firing_potential(NetworkSpec()) == -63.553619384765625


def test_window_from_rest():
    w = firing_window(NetworkSpec())
    assert w.peak_tick == 17 and w.peak_mV == -60.7301025390625
    assert w.peak_mV > w.v_min_mV
    assert w.delays_ms == list(range(1, w.length_ms + 1))
    assert w.length_ms == 130
    assert not w.fires_alone


@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_prediction_matches_simulation(mode):
    s = NetworkSpec()
    isis = list(range(1, 12)) + list(range(140, 170)) + [200, 400, 1001]
    res = check_prediction(s, isis, 3000, mode)
    assert all(p == sim for _, p, sim in res), [r for r in res if r[1] != r[2]]
    assert [isi for isi, _, sim in res if sim][-1] == 154
    assert simulate_isi(s, 154, 3000, mode) and not simulate_isi(s, 155, 3000, mode)


@pytest.mark.parametrize("accelerated", [False, True])
@pytest.mark.parametrize("mode", ["fixed", "float64"])
def test_threshold_isi_is_the_last_isi_whose_train_fires(mode, accelerated):
    """fires_on_isi (run_idle, stopped at the first spike; in Python or on
    the kernel's native tick loop) says what the whole recorded run of
    simulate_isi says, and the threshold is 154 ms."""
    accel = None
    if accelerated:
        k = pytest.importorskip("rtod_link.native").load_rig_module("kernel")
        accel = k.fixed_neuron_run if mode == "fixed" else k.float_neuron_run
    s = NetworkSpec()
    for isi in (1, 2, 7, 150, 153, 154, 155, 156, 200, 2999, 3000):
        assert fires_on_isi(s, isi, 3000, mode, accel) == bool(simulate_isi(s, isi, 3000, mode)), isi
    assert threshold_isi(s, mode, accelerator=accel) == 154
    assert threshold_isi(s, mode, duration_ms=300, accelerator=accel) < 154    # fewer spikes to build up on
