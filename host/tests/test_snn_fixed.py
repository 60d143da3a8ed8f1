"""Chip arithmetic and the constants table of spynnaker-if-curr-exp.md."""
import math

import pytest

from rtod_host.snn import fixed as fx
from rtod_host.snn.network import NetworkSpec

CELL = NetworkSpec().cell


def test_encode_rules():
    assert fx.encode(-59.5) == -1949696
    assert fx.encode(-65.0) == -2129920
    assert fx.encode(0.5 / 32768) == 0  # half-even: 0.5 -> 0
    assert fx.encode(1.5 / 32768) == 2
    assert fx.encode(2.5 / 32768) == 2
    with pytest.raises(ValueError):
        fx.encode(70000.0)


def test_arithmetic_rules():
    assert fx.mul_kk(-1, 1) == -1  # floor, not toward zero
    assert fx.mul_kk(fx.encode(1.5), fx.encode(2.0)) == fx.encode(3.0)
    assert fx.mul_ku(-1, 0xFFFFFFFF) == -1
    assert fx.mul_ku(32768, 3892384920) == 29696
    assert fx.kdivk(fx.encode(1.0), fx.encode(100.0)) == 327
    assert fx.kdivk(fx.encode(1.0), fx.encode(5.0)) == 6553
    assert fx.add(fx.INT32_MAX, 1) == fx.INT32_MIN
    assert fx.sub(fx.INT32_MIN, 1) == fx.INT32_MAX


def test_exp_tables_are_derived():
    assert fx.EXP_INT[13] == 1 << 32
    assert fx.EXP_INT[14] == round(math.e * 2**32)
    assert fx.ONE_MINUS_EXP_SIXTEENTH[0] == 0
    assert abs(fx.ONE_MINUS_EXP_SIXTEENTH[1] - (1 - math.exp(-1 / 16)) * 2**32) <= 0.5


def test_spec_table_comes_out():
    c = fx.chip_constants(CELL, 1.0, 1.0, 1)
    assert c.R_raw == 100 << 15
    assert c.exp_TC_raw == 32442  # exp(-327/2^15) = 32442.63/2^15, truncated
    assert c.decay_exc_raw == 3516490311
    assert c.init_exc_raw == 3892384920
    assert c.init_exc_raw == 5 * (0xFFFFFFFF - c.decay_exc_raw)  # (tau/dt) x (1.0ulr - decay)
    assert c.weight_units == 1 << 14 and c.weight_shift == 1 and c.weight_input_raw == 1 << 15
    assert c.increment_raw == 29696
    assert c.increment_nA == 0.90625
    assert c.T_refract == 0


def test_decay_relation_to_ideal():
    c = fx.chip_constants(CELL, 1.0, 1.0, 1)
    # the chip's decay is e^(-6553/2^15) (truncated argument) to ~1e-6, not e^(-0.2)
    assert abs(c.decay - math.exp(-6553 / 32768)) < 1.2e-6
    assert abs(c.decay - math.exp(-0.2)) > 1e-5


def test_float64_constants():
    i = fx.ideal_constants(CELL, 1.0, 1.0)
    assert f"{i.increment_nA:.7f}" == "0.9063462"
    assert i.exp_TC == math.exp(-0.01)


def test_refractory_ticks():
    assert fx.chip_constants(dict(CELL, tau_refrac=0.1), 1.0, 1.0).T_refract == 1
    assert fx.chip_constants(dict(CELL, tau_refrac=2.0), 1.0, 1.0).T_refract == 2
    assert fx.chip_constants(dict(CELL, tau_refrac=2.5), 1.0, 1.0).T_refract == 3


def test_weight_quantisation():
    assert fx.quantise_weight(1.0, 1) == 16384
    assert fx.quantise_weight(0.3, 1) == round(0.3 * 2**14)
    with pytest.raises(ValueError):
        fx.quantise_weight(5.0, 1)


def test_expk_saturation_and_known_points():
    assert fx.expk(0) == 32768
    assert fx.expk(32768) == int(math.e * 2**32) >> 17
    assert fx.expk(-400000) == 0
    assert fx.expk(400000) == fx.INT32_MAX
    for n in (-1, -327, -6553, -20000, -32768, -100000):
        assert abs(fx.expk(n) / 32768 - math.exp(n / 32768)) < 2 / 32768
