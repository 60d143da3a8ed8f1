import pytest

from rtod_emu.models import Echo, ProfileSource
from rtod_emu.models import profiles as pf


def test_conversions_use_design_constant():
    assert pf.cm_to_tof_us(100) == pytest.approx(5883.0)
    assert pf.tof_us_to_cm(5883) == pytest.approx(100.0)


def test_profile_source_converts_cm_to_echo():
    src = ProfileSource(pf.constant(25))
    assert src(123) == Echo(0.25, 0.0)
    assert ProfileSource(pf.constant(None))(0) is None


def test_steps_object_appearing_and_disappearing():
    fn = pf.steps([(1.0, 25), (2.0, None), (3.0, 40)])
    assert [fn(t) for t in (0.5, 1.0, 1.5, 2.0, 2.9, 3.0, 99)] == [None, 25, 25, None, None, 40, 40]
    src = ProfileSource(fn)
    assert src(1_500_000_000) == Echo(0.25, 0.0) and src(2_500_000_000) is None


def test_tof_triangle_e2():
    fn = pf.tof_triangle(60, 3000, up_s=10, down_s=10)
    tof = lambda t: pf.cm_to_tof_us(fn(t))
    assert tof(0) == pytest.approx(60)
    assert tof(5) == pytest.approx(1530)
    assert tof(10) == pytest.approx(3000)
    assert tof(15) == pytest.approx(1530)
    assert tof(20) == pytest.approx(60)
    assert tof(25) == pytest.approx(60)           # held after one cycle
    rep = pf.tof_triangle(60, 3000, up_s=10, repeat=True)
    assert pf.cm_to_tof_us(rep(25)) == pytest.approx(1530)


def test_e2_profile_ramp_then_jumps():
    fn = pf.e2_profile(up_s=10, down_s=10, jumps=[(3000, 2), (60, 2)])
    tof = lambda t: pf.cm_to_tof_us(fn(t))
    assert tof(10) == pytest.approx(3000)
    assert tof(20.5) == pytest.approx(3000)
    assert tof(22.5) == pytest.approx(60)
    assert tof(100) == pytest.approx(60)


def test_linear_and_square():
    fn = pf.linear(1, 10, 3, 50)
    assert (fn(0), fn(2), fn(5)) == (10, 30, 50)
    sq = pf.square(25, on_s=1, off_s=0.5, start_s=1, cycles=2)
    assert [sq(t) for t in (0.5, 1.2, 2.2, 2.6, 3.9, 4.1)] == [None, 25, None, 25, None, None]


def test_bad_profiles():
    with pytest.raises(ValueError):
        pf.constant(-5)
    with pytest.raises(ValueError):
        pf.steps([])
    with pytest.raises(ValueError):
        pf.tof_triangle(up_s=0)
    with pytest.raises(ValueError):
        ProfileSource(5)
