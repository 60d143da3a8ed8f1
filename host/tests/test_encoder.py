"""ToF -> ISI and the injector's firing rule on the 1 ms tick grid."""
import math
from fractions import Fraction

import pytest

from rtod_host.encoder import Injector, SonarInjectors, isi_exact_s, isi_s, isi_ticks


def test_isi_values():
    assert isi_s(0) == 0.001
    assert isi_exact_s(0) == Fraction(1, 1000)
    assert isi_exact_s(60) == Fraction(3600, 5883 ** 2) + Fraction(1, 1000)
    assert isi_s(60) == pytest.approx(0.0011040171, abs=1e-10)
    assert isi_exact_s(2294) == Fraction(2294 ** 2, 5883 ** 2) + Fraction(1, 1000)
    assert isi_s(2294) == pytest.approx(0.1530509474, abs=1e-10)
    assert isi_exact_s(5883) == Fraction(1001, 1000)
    assert isi_s(5883) == 1.001
    assert isi_exact_s(9000) == Fraction(1001, 1000)  # clamps to 5883


def test_isi_ticks_values():
    assert [isi_ticks(x) for x in (0, 60, 2294, 5883, 9000, 65535)] == [1, 2, 154, 1001, 1001, 1001]


def test_isi_ticks_exact_for_every_wire_value():
    # the smallest n (ms) with n/1000 >= ISI, computed with exact rationals
    for x in range(0, 5884):
        isi = isi_exact_s(x)
        n = isi_ticks(x)
        assert Fraction(n, 1000) >= isi and Fraction(n - 1, 1000) < isi, x


def test_float_tof_is_taken_exactly():
    assert isi_ticks(60.0) == 2
    assert isi_exact_s(0.5) == Fraction(1, 4 * 5883 ** 2) + Fraction(1, 1000)


@pytest.mark.parametrize("bad", [-1, -0.5, math.nan, math.inf, "60", None, True])
def test_invalid_tof(bad):
    with pytest.raises(ValueError):
        isi_s(bad)
    with pytest.raises(ValueError):
        Injector().set_tof(bad)


def _spikes(inj, ticks):
    return [t for t in ticks if inj.tick(t)]


def test_start_value_and_first_spike():
    inj = Injector()
    assert inj.tof_us == 5883 and inj.isi_ticks == 1001 and inj.last_ms == 0
    # last = start tick: the first spike comes one ISI (1001 ms) after start
    assert _spikes(inj, range(0, 3100)) == [1001, 2002, 3003]


def test_start_tick_offset():
    inj = Injector(start_ms=50, tof_us=2294)
    assert _spikes(inj, range(50, 500)) == [204, 358]


def test_firing_rule_tof_2294():
    inj = Injector()
    inj.set_tof(2294)  # before tick 0: used from tick 0
    assert _spikes(inj, range(0, 1000)) == [154, 308, 462, 616, 770, 924]


def test_tof_zero_fires_every_tick_and_60_every_other():
    inj = Injector()
    inj.set_tof(0)
    assert _spikes(inj, range(0, 6)) == [1, 2, 3, 4, 5]
    inj.set_tof(60)
    assert _spikes(inj, range(6, 14)) == [7, 9, 11, 13]


def test_new_tof_takes_effect_at_next_tick():
    inj = Injector()
    assert _spikes(inj, range(0, 100)) == []
    inj.set_tof(0)  # arrives after tick 99
    assert inj.tick(100) is True  # 100 - 0 >= 1
    inj = Injector(tof_us=2294)
    assert _spikes(inj, range(0, 201)) == [154]
    inj.set_tof(5883)  # longer ISI: next spike one full 1001 ms after the last one
    assert inj.next_spike_ms() == 154 + 1001
    assert _spikes(inj, range(201, 300)) == []
    inj.set_tof(60)  # shorter ISI: fires at once, since 300 - 154 >= 2
    assert _spikes(inj, range(300, 306)) == [300, 302, 304]


def test_same_tick_twice_and_backwards():
    inj = Injector(tof_us=0)
    assert inj.tick(1) is True
    assert inj.tick(1) is False
    with pytest.raises(ValueError):
        inj.tick(0)


def test_fire_through_is_the_ticks_own_schedule():
    """fire_through(T) leaves the injector as tick() for each tick up to T
    would, and returns the ticks at which they fire."""
    for tof, start, upto in ((60, 0, 50), (2294, 0, 1200), (0, 5, 9), (5883, 0, 999)):
        a, b = Injector(tof_us=tof), Injector(tof_us=tof)
        a.tick(start)
        b.tick(start)
        fired = [t for t in range(start + 1, upto + 1) if a.tick(t)]
        assert list(b.fire_through(upto)) == fired
        assert (b.last_ms, b.spikes, b.next_spike_ms()) == (a.last_ms, a.spikes, a.next_spike_ms())
    inj = Injector(tof_us=2294)
    inj.fire_through(200)
    inj.set_tof(60)   # shorter ISI: the next tick fires at once, then every 2
    assert list(inj.fire_through(206)) == [201, 203, 205]


def test_isi_ticks_of_ints_equals_the_exact_rational():
    """The integer path (the wire's ToFs) is the Fraction path's ceiling."""
    from fractions import Fraction

    for x in list(range(0, 6000)) + [65535, 10 ** 9]:
        want = 1 + math.ceil(1000 * Fraction(min(x, 5883)) ** 2 / 5883 ** 2)
        assert isi_ticks(x) == want == isi_ticks(float(x))
    with pytest.raises(ValueError):
        isi_ticks(-1)


def test_schedule_is_the_next_spike_and_the_isi_as_offsets_from_now():
    inj = Injector(start_ms=0)
    inj.set_tof(2294)
    assert inj.schedule(0) == (inj.next_spike_ms(), inj.isi_ticks) == (154, 154)
    assert inj.schedule(200) == (0, 154)   # overdue: it fires at once
    assert list(inj.fire_through(500)) == [154, 308, 462]
    assert inj.schedule(501) == (616 - 501, 154) == (inj.next_spike_ms() - 501, inj.isi_ticks)
    multi = SonarInjectors(3)
    multi.set_tof(60, 1)
    assert multi.schedule(10) == [s.schedule(10) for s in multi.sonars] == [(991, 1001), (0, 2), (991, 1001)]
