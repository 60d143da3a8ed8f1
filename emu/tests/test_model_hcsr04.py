import statistics

import pytest

from rtod_emu.models import Echo, HcSr04, ProfileSource, speed_of_sound
from rtod_emu.models import profiles as pf

US = 1000
MS = 1_000_000


def trig(t, width_us=10):
    return [(t, 1), (t + width_us * US, 0)]


def echo_width(sensor, t=0):
    (r, lr), (f, lf) = sensor.on_trig_edges(trig(t))
    assert (lr, lf) == (1, 0)
    return r, f - r


def test_speed_of_sound():
    assert speed_of_sound(20.0) == pytest.approx(343.42)
    # the design's 58.83 us/cm <=> 340 m/s <=> about 14 C
    t_design = (340.0 - 331.3) / 0.606
    assert 14.0 < t_design < 14.5
    assert 2 / speed_of_sound(20.0) * 1e4 == pytest.approx(58.24, abs=0.01)


def test_echo_width_exact_ns_at_20c():
    s10 = HcSr04(ProfileSource(pf.constant(10)))
    r, w = echo_width(s10, t=5 * MS)
    assert r == 5 * MS + 10 * US + 460 * US          # trigger fall + echo delay
    assert w == 582377                               # 2 * 0.10 m / 343.42 m/s
    s100 = HcSr04(ProfileSource(pf.constant(100)))
    assert echo_width(s100)[1] == 5823773
    assert s100.counters.pings == 1 and s100.counters.echoes == 1


def test_design_constant_reproduced_at_14c():
    s = HcSr04(ProfileSource(pf.constant(100)), temperature_c=(340 - 331.3) / 0.606)
    assert abs(echo_width(s)[1] - 5882353) <= 1     # 100 cm / 340 m/s * 2 ~ 5883 us


@pytest.mark.parametrize("cm", [None, 1.0, 500.0])
def test_no_echo_and_out_of_range_give_38ms(cm):
    s = HcSr04(ProfileSource(pf.constant(cm)))
    assert echo_width(s)[1] == 38 * MS
    assert s.counters.no_echo == 1 and s.counters.echoes == 0 and s.counters.pings == 1


def test_range_edges_inclusive():
    assert echo_width(HcSr04(lambda t: Echo(0.02)))[1] < 38 * MS
    assert echo_width(HcSr04(lambda t: Echo(4.0)))[1] < 38 * MS
    assert echo_width(HcSr04(lambda t: 4.01))[1] == 38 * MS     # bare metres accepted


def test_short_trigger_ignored():
    s = HcSr04(ProfileSource(pf.constant(30)))
    assert s.on_trig_edges(trig(0, width_us=5)) == []
    assert s.counters.ignored_short_trigger == 1 and s.counters.pings == 0
    assert len(s.on_trig_edges(trig(1 * MS, width_us=10))) == 2


def test_busy_retrigger_ignored():
    s = HcSr04(ProfileSource(pf.constant(100)))
    first = s.on_trig_edges(trig(0))
    end = first[1][0]
    assert s.on_trig_edges(trig(2 * MS)) == []          # during the 5.8 ms echo
    assert s.counters.ignored_busy == 1
    assert len(s.on_trig_edges(trig(end + 1 * MS))) == 2
    assert s.counters.pings == 2


def test_busy_during_no_echo_timeout():
    s = HcSr04(ProfileSource(pf.constant(None)))
    s.on_trig_edges(trig(0))
    assert s.on_trig_edges(trig(30 * MS)) == []
    assert s.counters.ignored_busy == 1
    assert len(s.on_trig_edges(trig(60 * MS))) == 2


def test_edges_split_across_calls():
    s = HcSr04(ProfileSource(pf.constant(50)))
    assert s.on_trig_edges([(0, 1)]) == []
    out = s.on_trig_edges([(12 * US, 0)])
    assert out[0] == (12 * US + 460 * US, 1)


def test_distance_read_at_echo_rise():
    seen = []
    s = HcSr04(lambda t: seen.append(t) or Echo(0.5))
    s.on_trig_edges(trig(0))
    assert seen == [10 * US + 460 * US]


def test_noise_seeded():
    def widths(seed):
        s = HcSr04(ProfileSource(pf.constant(50)), noise_std_us=20.0, seed=seed)
        out = []
        for k in range(500):
            (r, _), (f, _) = s.on_trig_edges(trig(k * 60 * MS))
            out.append(f - r)
        return out
    a, b, c = widths(1), widths(1), widths(2)
    assert a == b and a != c
    nominal = 2 * 0.5 / 343.42 * 1e9
    assert abs(statistics.mean(a) - nominal) < 3 * US
    assert 17 * US < statistics.stdev(a) < 23 * US


def test_tap_reports_pings():
    pings = []
    s = HcSr04(ProfileSource(pf.constant(25)), tap=pings.append)
    s.on_trig_edges(trig(0))
    assert len(pings) == 1 and pings[0].distance_m == pytest.approx(0.25)


@pytest.mark.parametrize("kw", [dict(noise_std_us=-1), dict(min_range_m=1, max_range_m=0.5),
                                dict(echo_delay_us=-3), dict(temperature_c=500)])
def test_bad_config(kw):
    with pytest.raises(ValueError):
        HcSr04(lambda t: None, **kw)


def test_source_must_be_callable():
    with pytest.raises(ValueError):
        HcSr04(3.0)
