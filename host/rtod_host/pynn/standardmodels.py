"""Cell and synapse types of `rtod_host.pynn`.

Implemented: IF_curr_exp, IF_cond_exp, SpikeSourceArray, SpikeSourcePoisson,
SpikeInjector (sPyNNaker's live input; also as
`external_devices.SpikeInjector(...)`), StaticSynapse. Parameter names and
units are PyNN's (native names = PyNN names). Every other PyNN standard model
exists under its PyNN name and raises NotImplementedError when created, with
the list of what is implemented (docs/snn.md).

IF_curr_exp records 'spikes', 'v', 'gsyn_exc', 'gsyn_inh' as sPyNNaker does
(gsyn_* of a current-based neuron is its synaptic current, nA); IF_cond_exp
the same with conductances in uS.
"""
from __future__ import annotations

import numpy as np
from pyNN import errors
from pyNN.standardmodels import StandardCellType, build_translations, cells, synapses

from .simulator import state

IMPLEMENTED_CELLS = ("IF_curr_exp", "IF_cond_exp", "IF_curr_alpha", "IF_curr_delta", "Izhikevich", "IZK_cond_exp",
                     "SpikeSourceArray", "SpikeSourcePoisson", "SpikeInjector")
IMPLEMENTED_SYNAPSES = ("StaticSynapse", "STDPMechanism", "SpikePairRule", "AdditiveWeightDependence",
                        "MultiplicativeWeightDependence")
IMPLEMENTED_ELECTRODES = ("DCSource", "ACSource", "StepCurrentSource", "NoisyCurrentSource")


def _identity(*names):
    return build_translations(*[(n, n) for n in names])


class _NeuronType:
    """Mixin: the engine build of a neuron cell type, (input type, neuron
    model, synapse shaping) as in engine.NeuronGroup."""

    engine_build = ("curr", "lif", "exp")

    def __init__(self, **parameters):
        # sPyNNaker's cell types take initial values (v, u, isyn_exc, ...) as
        # constructor arguments too; the Population applies them
        init = {k: parameters.pop(k) for k in list(parameters)
                if k in self.default_initial_values and k not in self.default_parameters}
        super().__init__(**parameters)
        self.initial_from_constructor = init

    @property
    def engine_model(self) -> str:
        return self.engine_build[0]


class IF_curr_exp(_NeuronType, cells.IF_curr_exp):
    __doc__ = cells.IF_curr_exp.__doc__
    translations = _identity(*cells.IF_curr_exp.default_parameters)
    recordable = ["spikes", "v", "gsyn_exc", "gsyn_inh"]
    units = dict(cells.IF_curr_exp.units, gsyn_exc="nA", gsyn_inh="nA")
    engine_build = ("curr", "lif", "exp")


class IF_cond_exp(_NeuronType, cells.IF_cond_exp):
    __doc__ = cells.IF_cond_exp.__doc__
    translations = _identity(*cells.IF_cond_exp.default_parameters)
    engine_build = ("cond", "lif", "exp")


class IF_curr_alpha(_NeuronType, cells.IF_curr_alpha):
    __doc__ = cells.IF_curr_alpha.__doc__ + """
    rtod_host.pynn: sPyNNaker's alpha synapse (synapse_types_alpha_impl.h):
    gsyn_* records its response lin x exp (nA); initial isyn_* are not used."""
    translations = _identity(*cells.IF_curr_alpha.default_parameters)
    recordable = ["spikes", "v", "gsyn_exc", "gsyn_inh"]
    units = dict(cells.IF_curr_alpha.units, gsyn_exc="nA", gsyn_inh="nA")
    engine_build = ("curr", "lif", "alpha")


class IF_curr_delta(_NeuronType, cells.IF_curr_delta):
    __doc__ = cells.IF_curr_delta.__doc__ + """
    rtod_host.pynn: sPyNNaker's delta synapse: the tick's input, scaled by
    1/dt, is the current of that tick's update (gsyn_* records the input)."""
    translations = _identity(*cells.IF_curr_delta.default_parameters)
    recordable = ["spikes", "v", "gsyn_exc", "gsyn_inh"]
    units = dict(cells.IF_curr_delta.units, gsyn_exc="nA", gsyn_inh="nA")
    engine_build = ("curr", "lif", "delta")


_IZK_SYN = {"tau_syn_E": 5.0, "tau_syn_I": 5.0}


class Izhikevich(_NeuronType, cells.Izhikevich):
    __doc__ = cells.Izhikevich.__doc__ + """
    rtod_host.pynn: sPyNNaker's IZK_curr_exp (exponential current synapses,
    tau_syn_E / tau_syn_I, default 5 ms; threshold 30 mV; its RK2 midpoint
    step with the 1.85 x step after a spike)."""
    default_parameters = dict(cells.Izhikevich.default_parameters, **_IZK_SYN)
    default_initial_values = dict(cells.Izhikevich.default_initial_values, isyn_exc=0.0, isyn_inh=0.0)
    translations = _identity(*default_parameters)
    recordable = ["spikes", "v", "u", "gsyn_exc", "gsyn_inh"]
    units = dict(cells.Izhikevich.units, tau_syn_E="ms", tau_syn_I="ms", isyn_exc="nA", isyn_inh="nA",
                 gsyn_exc="nA", gsyn_inh="nA")
    engine_build = ("curr", "izk", "exp")


class IZK_cond_exp(_NeuronType, cells.Izhikevich):
    """sPyNNaker's Izhikevich neuron with exponential conductance synapses
    (extra_models.Izhikevich_cond, binary IZK_cond_exp)."""
    default_parameters = dict(cells.Izhikevich.default_parameters, e_rev_E=0.0, e_rev_I=-70.0, **_IZK_SYN)
    default_initial_values = dict(cells.Izhikevich.default_initial_values, isyn_exc=0.0, isyn_inh=0.0)
    translations = _identity(*default_parameters)
    recordable = ["spikes", "v", "u", "gsyn_exc", "gsyn_inh"]
    conductance_based = True
    units = dict(cells.Izhikevich.units, tau_syn_E="ms", tau_syn_I="ms", e_rev_E="mV", e_rev_I="mV",
                 isyn_exc="uS", isyn_inh="uS", gsyn_exc="uS", gsyn_inh="uS")
    engine_build = ("cond", "izk", "exp")


NEURON_TYPES = (IF_curr_exp, IF_cond_exp, IF_curr_alpha, IF_curr_delta, Izhikevich, IZK_cond_exp)


class SpikeSourceArray(cells.SpikeSourceArray):
    __doc__ = cells.SpikeSourceArray.__doc__
    translations = _identity("spike_times")


class SpikeSourcePoisson(cells.SpikeSourcePoisson):
    __doc__ = cells.SpikeSourcePoisson.__doc__ + """
    rtod_host.pynn: the random stream is numpy's PCG64, seeded per population
    (Population(..., additional_parameters={"seed": n}), otherwise from
    setup(rng_seed=...) and the population's creation index), not the
    SpiNNaker chip's generator: statistics agree, spike times do not."""
    translations = _identity(*cells.SpikeSourcePoisson.default_parameters)


class SpikeInjector(StandardCellType):
    """A live spike source (sPyNNaker's SpikeInjector): its neurons spike
    when a SpynnakerLiveSpikesConnection sends to the population's label, or
    when the host stack injects (rtod_host.pynn.hosted)."""

    default_parameters: dict = {}
    default_initial_values: dict = {}
    recordable = ["spikes"]
    injectable = False
    receptor_types = ()
    units: dict = {}
    translations = build_translations()

    def __init__(self, notify=True, database_notify_host=None, database_notify_port_num=None,
                 database_ack_port_num=None, **parameters):
        super().__init__(**parameters)
        self.database_notify_port_num = database_notify_port_num


class StaticSynapse(synapses.StaticSynapse):
    __doc__ = synapses.StaticSynapse.__doc__ + """
    rtod_host.pynn follows sPyNNaker: the magnitude of the weight is used,
    so inhibitory weights may be given positive (sPyNNaker's habit) or
    negative (PyNN's convention for current-based synapses), but all of one
    sign in a projection; excitatory weights must be >= 0. Delays are
    rounded to whole time steps (at least one)."""
    translations = _identity("weight", "delay")

    def _get_minimum_delay(self):
        d = state.min_delay
        return state.dt if d == "auto" else d


def _check_weights(weights, projection):
    w = np.asarray(weights, dtype=np.float64)
    if not np.isfinite(w).all():
        raise errors.ConnectionError(f"projection {projection.label!r}: weights must be finite")
    if projection.receptor_type == "excitatory" and (w < 0).any():
        raise errors.ConnectionError(
            f"projection {projection.label!r}: excitatory weights must be >= 0 (got {w[w < 0].flat[0]})")
    if (w < 0).any() and (w > 0).any():
        raise errors.ConnectionError(f"projection {projection.label!r}: weights must be all >= 0 or all <= 0")


StaticSynapse.parameter_checks = {"weight": _check_weights}


# --------------------------------------------------------------------------- not implemented

def _unsupported(base, kind: str):
    implemented = IMPLEMENTED_CELLS if kind == "cell type" else (
        IMPLEMENTED_SYNAPSES if kind == "synapse type" else ())

    def __init__(self, *args, **kwargs):
        what = ", ".join(implemented) if implemented else "none"
        raise NotImplementedError(
            f"{base.__name__} is not implemented by rtod_host.pynn (the sPyNNaker replica); "
            f"implemented {kind}s: {what} (docs/snn.md)")

    return type(base.__name__, (base,), {"__init__": __init__, "__doc__": base.__doc__})


_NOT_CELLS = ("IF_cond_alpha", "IF_cond_exp_gsfa_grr", "IF_facets_hardware1",
              "HH_cond_exp", "EIF_cond_alpha_isfa_ista", "EIF_cond_exp_isfa_ista", "GIF_cond_exp",
              "SpikeSourceGamma", "SpikeSourceInhGamma", "SpikeSourcePoissonRefractory", "PointNeuron")
_NOT_SYNAPSES = ("TsodyksMarkramSynapse", "ElectricalSynapse", "SimpleStochasticSynapse",
                 "StochasticTsodyksMarkramSynapse", "MultiQuantalSynapse",
                 "AdditivePotentiationMultiplicativeDepression",
                 "GutigWeightDependence", "Vogels2011Rule")
_NOT_ELECTRODES = ()
_NOT_COMPONENTS = ("AdExp", "LIF")  # components of PyNN's composed PointNeuron models
_NOT_RECEPTORS = ("CurrExpPostSynapticResponse", "CondExpPostSynapticResponse", "CondAlphaPostSynapticResponse",
                  "CondBetaPostSynapticResponse")

for _n in _NOT_CELLS:
    globals()[_n] = _unsupported(getattr(cells, _n), "cell type")
for _n in _NOT_SYNAPSES:
    globals()[_n] = _unsupported(getattr(synapses, _n), "synapse type")
from pyNN.standardmodels import electrodes as _electrodes  # noqa: E402

for _n in _NOT_ELECTRODES:
    globals()[_n] = _unsupported(getattr(_electrodes, _n), "current source")

for _n in _NOT_COMPONENTS:
    globals()[_n] = _unsupported(getattr(cells, _n), "cell type")
from pyNN.standardmodels import receptors as _receptors  # noqa: E402

for _n in _NOT_RECEPTORS:
    globals()[_n] = _unsupported(getattr(_receptors, _n), "post-synaptic response")

NOT_IMPLEMENTED = _NOT_CELLS + _NOT_SYNAPSES + _NOT_ELECTRODES + _NOT_COMPONENTS + _NOT_RECEPTORS

# re-exported through __all__ below (built from the IMPLEMENTED_* lists, so a
# checker cannot see the names in it)
from .plasticity import (AdditiveWeightDependence, MultiplicativeWeightDependence, SpikePairRule,  # noqa: E402,F401
                         STDPMechanism)
from .electrodes import ACSource, DCSource, NoisyCurrentSource, StepCurrentSource  # noqa: E402,F401

STDPMechanism.parameter_checks = {"weight": _check_weights}

__all__ = (list(IMPLEMENTED_CELLS) + list(IMPLEMENTED_SYNAPSES) + list(IMPLEMENTED_ELECTRODES)
           + list(NOT_IMPLEMENTED))
