"""STDP of `rtod_host.pynn`: STDPMechanism with SpikePairRule and
AdditiveWeightDependence or MultiplicativeWeightDependence, in sPyNNaker
7.4.1's fixed-point arithmetic (neural_modelling/src/neuron/plasticity/stdp:
synapse_dynamics_stdp_mad_impl.c, timing_pair_impl.h,
weight_additive_one_term_impl.h, weight_multiplicative_impl.h, maths.h, and
the Python side that writes the parameters: stdp/common.py,
timing_dependence_spike_pair.py, weight_dependence_*.py).

Traces: STDP fixed point, 11 fractional bits (1.0 = 2048), int16 on the chip.
Decays come from look-up tables written by the host:
LUT[k] = floor(exp(-k dt / tau) * 2048) for k < size, size the even number
>= ln(2048) / (dt / tau); beyond the table the decay is 0. A trace decays
as (trace * LUT[dt]) >> 11 (16 x 16 multiply) and a spike adds 2048.

The rule parameters are s16.15 (round-half-even): w_min, w_max (times the
model's weight scale, 1024 for conductance input), A_plus, A_minus (times
the weight scale for the additive rule, as given for the multiplicative
one). A synapse's weight is its 16-bit ring-buffer weight w; the rule works
on the accum w << shift (the target's ring-buffer shift) and writes back
bits >> shift (floor), so the weight resolution is the ring buffer's,
2^-(15 - shift) (nA or uS x 1024).

Processing (all delays dendritic, as sPyNNaker's standard synapses): a
presynaptic spike at tick t, for each of its synapses (delay d, post neuron
p): first potentiation by every post spike of p at tp with
last_pre - d < tp <= t - d: dw+ from the previous pre trace decayed over
tp + d - last_pre (if > 0); then depression by p's last post spike at or
before t - d: dw- from its post trace decayed over t - (tp + d) (if > 0);
then the new weight goes to the ring buffer (slot t + d). Additive:
w += a2+ * r (<= w_max), w -= a2- * o (>= w_min); multiplicative:
w += ((w_max - w) * a2+) * r, w -= ((w - w_min) * a2-) * o, where x * r
is the accum times the trace << 4 (mul_accum_fixed), all flooring.
Weights read after a run (Projection.get("weight")) are the updated ones.
"""
from __future__ import annotations

import math

import numpy as np
from pyNN.standardmodels import build_translations, synapses

from ..snn import fixed as fx

STDP_FIXED_POINT = 11
STDP_ONE = 1 << STDP_FIXED_POINT
S1615_TO_STDP_SHIFT = 15 - STDP_FIXED_POINT


def _identity(*names):
    return build_translations(*[(n, n) for n in names])


class SpikePairRule(synapses.SpikePairRule):
    __doc__ = synapses.SpikePairRule.__doc__
    translations = _identity(*synapses.SpikePairRule.default_parameters)
    possible_models = {"stdp_pair"}


class AdditiveWeightDependence(synapses.AdditiveWeightDependence):
    __doc__ = synapses.AdditiveWeightDependence.__doc__
    translations = _identity(*synapses.AdditiveWeightDependence.default_parameters)
    possible_models = {"stdp_pair"}
    rule = "additive"


class MultiplicativeWeightDependence(synapses.MultiplicativeWeightDependence):
    __doc__ = synapses.MultiplicativeWeightDependence.__doc__
    translations = _identity(*synapses.MultiplicativeWeightDependence.default_parameters)
    possible_models = {"stdp_pair"}
    rule = "multiplicative"


class STDPMechanism(synapses.STDPMechanism):
    __doc__ = synapses.STDPMechanism.__doc__ + """
    rtod_host.pynn: SpikePairRule with AdditiveWeightDependence or
    MultiplicativeWeightDependence, sPyNNaker's fixed-point rule
    (rtod_host/pynn/plasticity.py); all delay dendritic."""
    base_translations = _identity("weight", "delay", "dendritic_delay_fraction")

    def __init__(self, timing_dependence=None, weight_dependence=None, voltage_dependence=None,
                 dendritic_delay_fraction=1.0, weight=0.0, delay=None, **spynnaker_only):
        if not isinstance(timing_dependence, SpikePairRule):
            raise NotImplementedError(
                f"STDPMechanism: timing dependence {type(timing_dependence).__name__} is not implemented by "
                f"rtod_host.pynn (SpikePairRule is)")
        if not isinstance(weight_dependence, (AdditiveWeightDependence, MultiplicativeWeightDependence)):
            raise NotImplementedError(
                f"STDPMechanism: weight dependence {type(weight_dependence).__name__} is not implemented by "
                f"rtod_host.pynn (AdditiveWeightDependence, MultiplicativeWeightDependence are)")
        if voltage_dependence is not None:
            raise NotImplementedError("STDPMechanism: voltage dependence is not implemented by rtod_host.pynn")
        if dendritic_delay_fraction != 1.0:
            raise NotImplementedError("STDPMechanism: only dendritic delays (dendritic_delay_fraction=1.0) are "
                                      "implemented, as on sPyNNaker's standard STDP builds")
        unknown = set(spynnaker_only) - {"pad_to_length", "backprop_delay", "delay_weight"}
        if unknown:
            raise TypeError(f"STDPMechanism: unexpected argument(s) {sorted(unknown)}")
        super().__init__(timing_dependence, weight_dependence, None, dendritic_delay_fraction, weight, delay)

    def _build_translations(self):
        # a copy: PyNN's version updates the class's dictionary in place
        self.translations = dict(self.__class__.base_translations)
        for component in (self.timing_dependence, self.weight_dependence):
            self.translations.update(component.translations)

    def _get_minimum_delay(self):
        from .simulator import state

        d = state.min_delay
        return state.dt if d == "auto" else d

    @property
    def w_max(self) -> float:
        return float(self.weight_dependence.parameter_space["w_max"].base_value)


def exp_lut(dt_ms: float, tau_ms: float) -> np.ndarray:
    """sPyNNaker's decay table (stdp/common.py get_exp_lut_array, shift 0)."""
    lam = dt_ms / float(tau_ms)
    size = math.log(STDP_ONE) / lam
    size, extra = divmod(size, 2)
    size = (int(size) + (extra > 0)) * 2
    a = np.floor(np.exp(np.arange(size) * -lam) * STDP_ONE)
    return a.astype(np.int64)


def _int16(x: int) -> int:
    return ((int(x) + 0x8000) & 0xFFFF) - 0x8000


def mul16(a: int, b: int) -> int:
    """STDP_FIXED_MUL_16X16: the low 16 bits of each, signed, multiplied, >> 11."""
    return (_int16(a) * _int16(b)) >> STDP_FIXED_POINT


def mul_accum_fixed(a: int, stdp: int) -> int:
    """accum x STDP fixed (11 bits): the trace moved to 15 bits, then accum x accum."""
    return fx.mul_kk(a, stdp << S1615_TO_STDP_SHIFT)


class PairRule:
    """The constants of one projection's rule for one target (shift)."""

    def __init__(self, mech: STDPMechanism, dt: float, weight_scale: float, shift: int):
        td = mech.timing_dependence.parameter_space
        wd = mech.weight_dependence.parameter_space
        g = lambda ps, k: float(ps[k].base_value)  # noqa: E731
        self.lut_plus = exp_lut(dt, g(td, "tau_plus"))
        self.lut_minus = exp_lut(dt, g(td, "tau_minus"))
        self.additive = mech.weight_dependence.rule == "additive"
        k = weight_scale if self.additive else 1.0
        self.a2_plus = fx.encode(g(td, "A_plus") * k)
        self.a2_minus = fx.encode(g(td, "A_minus") * k)
        self.w_min = fx.encode(g(wd, "w_min") * weight_scale)
        self.w_max = fx.encode(g(wd, "w_max") * weight_scale)
        self.shift = shift

    def decay_plus(self, dt: int) -> int:
        lut = self.lut_plus
        return int(lut[dt]) if 0 <= dt < lut.size else 0

    def decay_minus(self, dt: int) -> int:
        lut = self.lut_minus
        return int(lut[dt]) if 0 <= dt < lut.size else 0

    def potentiate(self, w: int, r1: int) -> int:
        if self.additive:
            return min(fx.add(w, mul_accum_fixed(self.a2_plus, r1)), self.w_max)
        scale = fx.mul_kk(fx.sub(self.w_max, w), self.a2_plus)
        return fx.add(w, mul_accum_fixed(scale, r1))

    def depress(self, w: int, o1: int) -> int:
        if self.additive:
            return max(fx.sub(w, mul_accum_fixed(self.a2_minus, o1)), self.w_min)
        scale = fx.mul_kk(fx.sub(w, self.w_min), self.a2_minus)
        return fx.sub(w, mul_accum_fixed(scale, o1))


__all__ = ["STDPMechanism", "SpikePairRule", "AdditiveWeightDependence", "MultiplicativeWeightDependence",
           "PairRule", "exp_lut", "mul16", "mul_accum_fixed", "STDP_ONE"]
