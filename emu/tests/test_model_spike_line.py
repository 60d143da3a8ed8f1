import pytest

from rtod_emu.models import SpikeLine


def test_short_pulse_lost():
    sl = SpikeLine()
    assert sl.carry([(1000, 1), (1100, 0)], src_now_ns=5000) == []
    assert sl.counters.lost_short == 1 and sl.counters.pulses == 0
    assert sl.level == 0


def test_long_pulse_kept_at_its_instants():
    sl = SpikeLine()
    assert sl.carry([(1000, 1), (2000, 0)], src_now_ns=5000) == [(1000, 1), (2000, 0)]
    assert sl.counters.pulses == 1 and sl.counters.held == 0


def test_exactly_min_pulse_is_kept():
    sl = SpikeLine(min_pulse_ns=125)
    assert sl.carry([(0, 1), (125, 0)], 1000) == [(0, 1), (125, 0)]
    assert sl.carry([(2000, 1), (2124, 0)], 3000) == []


def test_held_rise_released_by_time():
    sl = SpikeLine()
    assert sl.carry([(1000, 1)], src_now_ns=1050) == []      # width unknown
    assert sl.pending_rise_ns == 1000
    assert sl.horizon_ns(1050) == 1000                        # do not run the receiver past it
    assert sl.carry([], src_now_ns=1200) == [(1000, 1)]       # HIGH for >= 125 ns: valid
    assert sl.counters.held == 1 and sl.counters.pulses == 1
    assert sl.horizon_ns(1200) == 1200
    assert sl.carry([(5000, 0)], src_now_ns=6000) == [(5000, 0)]
    assert sl.level == 0


def test_held_rise_decided_by_fall():
    sl = SpikeLine()
    assert sl.carry([(1000, 1)], src_now_ns=1010) == []
    assert sl.carry([(1090, 0)], src_now_ns=2000) == []      # 90 ns: lost
    assert sl.counters.lost_short == 1 and sl.counters.held == 0
    assert sl.carry([(3000, 1)], src_now_ns=3010) == []
    assert sl.carry([(3500, 0)], src_now_ns=4000) == [(3000, 1), (3500, 0)]
    assert sl.counters.held == 1 and sl.counters.pulses == 1


def test_many_pulses_and_redundant_levels():
    sl = SpikeLine()
    edges = []
    for k in range(100):
        t = k * 10_000
        edges += [(t, 1), (t + (50 if k % 2 else 10_00), 0)]
    out = sl.carry(edges + [(999_999_0, 0)], src_now_ns=2_000_000)
    assert sl.counters.pulses == 50 and sl.counters.lost_short == 50
    assert len(out) == 100 and sl.counters.redundant == 1


def test_bad_config_and_order():
    with pytest.raises(ValueError):
        SpikeLine(min_pulse_ns=-1)
    sl = SpikeLine()
    with pytest.raises(ValueError):
        sl.carry([(100, 1), (50, 0)], 200)
