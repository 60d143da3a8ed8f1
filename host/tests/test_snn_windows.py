import pytest

from rtod_host.snn.network import NetworkSpec
from rtod_host.snn.windows import (check_prediction, firing_window, fires_from, minimum_firing_potential,
                                   simulate_isi)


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
