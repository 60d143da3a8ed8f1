"""sPyNNaker's `extra_models` that the replica runs (the rest raise
NotImplementedError naming the model): IFCurDelta (= IF_curr_delta),
Izhikevich_cond (IZK_cond_exp), SpikeSourcePoissonVariable (poisson_variable.py)."""
from __future__ import annotations

from .poisson_variable import SpikeSourcePoissonVariable
from .standardmodels import IF_curr_delta, IZK_cond_exp

IFCurDelta = IF_curr_delta
Izhikevich_cond = IZK_cond_exp

_NOT = ("IFCurrExpCa2Adaptive", "IFCondExpStoc", "IF_curr_dual_exp", "IF_curr_exp_sEMD", "Izhikevich_cond_dual",
        "IFCurrDeltaCa2Adaptive", "Neuromodulation", "WeightDependenceAdditiveTriplet", "PfisterSpikeTriplet",
        "SpikeNearestPairRule", "RecurrentRule", "Vogels2011Rule", "StocExp",
        "StocExpStable", "StocSigma", "IFCurrDeltaFixedProb", "IFTruncDelta", "AllButMeConnector",
        "OneToOneOffsetConnector", "WeightChangeable", "WeightChanger")


from .unsupported import install  # noqa: E402

install(globals(), _NOT, "extra_models", "implemented extra models: IFCurDelta, Izhikevich_cond, "
        "SpikeSourcePoissonVariable")

__all__ = ["IFCurDelta", "Izhikevich_cond", "SpikeSourcePoissonVariable"] + list(_NOT)
