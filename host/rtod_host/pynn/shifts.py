"""The ring-buffer left shift of each (population, receptor), chosen from the
network's weights the way sPyNNaker 7.4.1 chooses it
(`PopulationVertex.get_ring_buffer_shifts` and its `_Stats`), re-derived
here from that description:

- per incoming projection: n = the connector's bound on connections into one
  neuron, mean / variance / maximum of |weight| (times the model's global
  weight scale: 1 for current input, 1024 for conductance input) and the
  variance of the delays;
- if no projection into that receptor has varying delays, the bound is
  max(sum over projections of max|w| * n, largest max|w|) (every source is
  taken to spike at most once a tick: sPyNNaker 7.4.1 asks the application
  vertex for a rate, and none of its application vertices gives one, so the
  default 30 spikes/s and one spike per tick apply);
- otherwise a statistical bound: mean + sigma (5) standard deviations of the
  sum of n Poisson (30 Hz) sources with that weight distribution, clipped to
  the deterministic bound above and to at least the largest weight;
- shift = ceil(log2(bound)) (>= 0), plus one when 2**shift <= bound.

Weights are then stored as round-half-even(|w| * scale * 2**(15 - shift))
in 16 bits: 1.0 nA over one synapse gives shift 1, 2**14 units (docs/snn.md).

Connector bounds (sPyNNaker's): OneToOne 1; AllToAll n_pre;
FixedProbability the binomial 1 - 1e-4 / (n_pre n_post) quantile of
n_pre trials; FixedNumberPre n; FromList the largest count of one target.
Other PyNN connectors use the largest realised in-degree. RandomDistribution
weights ('uniform', 'normal', 'normal_clipped', 'exponential') use
sPyNNaker's distribution statistics (scipy.stats); any other non-constant
weight or delay uses the realised values (sPyNNaker does the same for
explicit lists).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SPIKES_PER_SECOND = 30.0  # sPyNNaker's [Simulation] spikes_per_second
RING_BUFFER_SIGMA = 5.0  # [Simulation] ring_buffer_sigma
POISSON_SIGMA_SUMMATION_LIMIT = 3.0
MAX_SHIFT = 15  # (units << shift) * init must stay inside int64; weights >= 2**15 nA do not fit s16.15


@dataclass(frozen=True)
class ProjectionStats:
    n_conns: int  # bound on connections into one neuron
    w_mean: float  # of |w|
    w_var: float
    w_max: float
    d_var: float


class _Pooled:
    """Pooled mean / sample variance of groups given by their statistics."""

    def __init__(self):
        self.n = 0
        self.mean = 0.0
        self.m2 = 0.0

    def add(self, mean: float, var: float, n: int) -> None:
        if n <= 0:
            return
        tot = self.n + n
        d = mean - self.mean
        self.m2 = self.m2 + var * (n - 1.0) + d * d * self.n * n / tot
        self.mean = (self.n * self.mean + n * mean) / tot
        self.n = tot

    @property
    def var(self) -> float:
        return 0.0 if self.n <= 1 else self.m2 / (self.n - 1.0)


def expected_upper_bound(w_mean: float, w_std: float, rate_hz: float, n_syn: int, sigma: float,
                         steps_per_second: float) -> float:
    """Upper bound of one ring-buffer slot: n_syn Poisson sources at rate_hz
    with weights of the given mean / sd, mean + sigma sd of the sum."""
    from scipy import special

    lam = n_syn * rate_hz / steps_per_second
    poisson_var = lam * w_mean ** 2
    upper = int(round(lam + POISSON_SIGMA_SUMMATION_LIMIT * math.sqrt(lam)))
    w_var = 0.0
    if w_std > 0 and lam > 0:
        big = math.log(lam) * upper - special.gammaln(1 + upper)
        if -701.0 < big < 701.0 and big != 0.0:
            g = special.gammaincc(1 + upper, lam)
            w_var = math.exp(-lam + math.log(lam) + 2.0 * math.log(w_std) + math.log(math.exp(lam) * g - math.exp(big)))
    return lam * w_mean + sigma * math.sqrt(poisson_var + w_var)


def max_weight(stats: list[ProjectionStats], w_scale: float = 1.0, spikes_per_second: float = SPIKES_PER_SECOND,
               sigma: float = RING_BUFFER_SIGMA, dt_ms: float = 1.0) -> float:
    """The bound on one slot (in scaled weight units) for one receptor."""
    w = _Pooled()
    d = _Pooled()
    total = 0.0
    biggest = 0.0
    for s in stats:
        w.add(s.w_mean * w_scale, s.w_var * w_scale ** 2, s.n_conns)
        d.add(0.0, s.d_var, s.n_conns)
        biggest = max(biggest, s.w_max * w_scale)
        # sPyNNaker adds the unscaled maximum here (the scale is 1 for current input)
        total += 1.0 * s.w_max * s.n_conns
    if d.var == 0.0:
        return max(total, biggest)
    bound = expected_upper_bound(w.mean, math.sqrt(w.var), spikes_per_second, w.n, sigma, 1000.0 / dt_ms)
    return max(min(bound, total), biggest)


def shift_for(bound: float) -> int:
    if bound <= 0:
        return 0
    s = int(math.ceil(max(0.0, math.log2(bound))))
    if 2 ** s <= bound:
        s += 1
    return s


# --------------------------------------------------------------------------- PyNN side

def _binom_max(n_total: int, n_trials: int, p: float, chance: float) -> float:
    from scipy.stats import binom

    v = binom.ppf(1.0 - chance / float(n_total), n_trials, p)
    if math.isnan(v):
        raise ValueError(f"no probable maximum of {n_trials} trials at p = {p}")
    return float(v)


def _dist_stats(dist):
    """(mean, var, ppf, low, high) of a PyNN RandomDistribution as sPyNNaker
    computes them, or None for distributions it has no closed form for here."""
    from scipy import stats as st

    p = dist.parameters
    name = dist.name
    if name == "uniform":
        d = st.uniform(p["low"], p["high"] - p["low"])
        return d.mean(), d.var(), d.ppf, p["low"], p["high"]
    if name == "normal":
        d = st.norm(p["mu"], p["sigma"])
        return d.mean(), d.var(), d.ppf, None, None
    if name in ("normal_clipped", "normal_clipped_to_boundary"):
        a = (p["low"] - p["mu"]) / p["sigma"]
        b = (p["high"] - p["mu"]) / p["sigma"]
        d = st.truncnorm(a, b, p["mu"], p["sigma"])
        return d.mean(), d.var(), d.ppf, p["low"], p["high"]
    if name == "exponential":
        d = st.expon(p["beta"])  # sPyNNaker 7.4.1 passes beta as the location
        return d.mean(), d.var(), d.ppf, None, None
    return None


def _weight_max_of(dist, n_items: int) -> float:
    mean, _var, ppf, low, high = _dist_stats(dist)
    if mean < 0:
        v = ppf(0.01 / float(n_items))
        return abs(v if low is None else max(v, low))
    v = ppf(1.0 - 0.01 / float(n_items))
    return abs(v if high is None else min(v, high))


def projection_stats(connector, weight_value, delay_value, n_pre: int, n_post: int,
                     targets: np.ndarray, weights: np.ndarray, delays: np.ndarray) -> ProjectionStats:
    """sPyNNaker's statistics of one projection. `weight_value` /
    `delay_value` are the synapse type's parameters as given (number,
    RandomDistribution, ...); `targets` / `weights` / `delays` the realised
    connections (post index, weight as given, delay in ms)."""
    from pyNN import connectors as C
    from pyNN.random import RandomDistribution

    realised_n = int(np.bincount(targets).max()) if len(targets) else 0
    n_items = max(1, n_pre * n_post)
    if isinstance(connector, C.FromListConnector):
        n_conns, weight_n = realised_n, max(1, len(targets))
    elif isinstance(connector, C.OneToOneConnector):
        n_conns, weight_n = 1, max(n_pre, n_post, 1)
    elif isinstance(connector, C.AllToAllConnector):
        n_conns, weight_n = n_pre, n_items
    elif isinstance(connector, C.FixedProbabilityConnector):
        p = float(connector.p_connect)
        n_conns = int(math.ceil(_binom_max(n_items, n_pre, p, 1e-4)))
        weight_n = max(1, int(_binom_max(n_items, n_items, p, 0.01)))
    elif isinstance(connector, C.FixedNumberPreConnector) and isinstance(connector.n, (int, np.integer)):
        n_conns, weight_n = int(connector.n), max(1, int(connector.n) * n_post)
    else:
        n_conns, weight_n = realised_n, max(1, len(targets))

    aw = np.abs(np.asarray(weights, dtype=np.float64))
    list_weights = isinstance(connector, C.FromListConnector) and "weight" in getattr(connector, "column_names", ())
    if not list_weights and np.isscalar(weight_value) and not isinstance(weight_value, str):
        w_mean = w_max = abs(float(weight_value))
        w_var = 0.0
    elif not list_weights and isinstance(weight_value, RandomDistribution) and _dist_stats(weight_value):
        mean, var, _ppf, _lo, _hi = _dist_stats(weight_value)
        w_mean, w_var, w_max = abs(float(mean)), float(var), float(_weight_max_of(weight_value, weight_n))
    else:
        w_mean = float(aw.mean()) if aw.size else 0.0
        w_var = float(aw.var()) if aw.size else 0.0
        w_max = float(aw.max()) if aw.size else 0.0

    list_delays = isinstance(connector, C.FromListConnector) and "delay" in getattr(connector, "column_names", ())
    if not list_delays and np.isscalar(delay_value) and not isinstance(delay_value, str):
        d_var = 0.0
    elif not list_delays and isinstance(delay_value, RandomDistribution) and _dist_stats(delay_value):
        d_var = float(_dist_stats(delay_value)[1])
    else:
        d_var = float(np.var(np.asarray(delays, dtype=np.float64))) if len(delays) else 0.0
    return ProjectionStats(n_conns=int(n_conns), w_mean=w_mean, w_var=w_var, w_max=w_max, d_var=d_var)


__all__ = ["ProjectionStats", "max_weight", "shift_for", "projection_stats", "expected_upper_bound",
           "SPIKES_PER_SECOND", "RING_BUFFER_SIGMA", "MAX_SHIFT"]
