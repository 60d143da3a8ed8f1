"""sPyNNaker's `extra_models` that the replica runs (the rest raise
NotImplementedError naming the model): IFCurDelta (= IF_curr_delta),
Izhikevich_cond (IZK_cond_exp), SpikeNearestPairRule is not implemented."""
from __future__ import annotations

from .standardmodels import IF_curr_delta, IZK_cond_exp

IFCurDelta = IF_curr_delta
Izhikevich_cond = IZK_cond_exp

_NOT = ("IFCurrExpCa2Adaptive", "IFCondExpStoc", "IF_curr_dual_exp", "IF_curr_exp_sEMD", "Izhikevich_cond_dual",
        "IFCurrDeltaCa2Adaptive", "Neuromodulation", "WeightDependenceAdditiveTriplet", "PfisterSpikeTriplet",
        "SpikeNearestPairRule", "RecurrentRule", "Vogels2011Rule", "SpikeSourcePoissonVariable", "StocExp",
        "StocExpStable", "StocSigma", "IFCurrDeltaFixedProb", "IFTruncDelta", "AllButMeConnector",
        "OneToOneOffsetConnector", "WeightChangeable", "WeightChanger")


def _missing(name: str):
    def __init__(self, *args, **kwargs):
        raise NotImplementedError(f"extra_models.{name} is not implemented by rtod_host.pynn (the sPyNNaker "
                                  f"replica); implemented extra models: IFCurDelta, Izhikevich_cond (docs/snn.md)")

    return type(name, (), {"__init__": __init__, "__doc__": f"sPyNNaker's {name}: not implemented here."})


for _n in _NOT:
    globals()[_n] = _missing(_n)

__all__ = ["IFCurDelta", "Izhikevich_cond"] + list(_NOT)
