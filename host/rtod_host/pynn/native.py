"""The engine's tick path in C++: `rtod_host._pynn` (host/pynn_kernel,
built with the rig's other native modules and rebuilt when stale, like the
co-simulation kernel).

What runs there, for every population and projection it covers:

- the neuron update of LIF neurons with exponential synapses (IF_curr_exp,
  IF_cond_exp; fixed and float64 mode): ring input, the closed-form update
  or refractory countdown, threshold and reset, synaptic decay
  (`NeuronGroup.update`; recording samples, the host stack's probe and
  current sources stay in Python, between the kernel's input and update);
- the delivery of static synapses into the targets' ring buffers
  (`SynapseBlock.deliver`; any neuron build, any delays).

The numpy path of rtod_host.pynn.engine is the oracle it was ported from:
the same integer operations (numpy's wrapping int64 products, fixed.py's
32-bit wraps) and, in float64 mode, the same IEEE operations in the same
order. host/tests/test_pynn_native.py runs random networks through both and
asserts identical spikes and state. The numpy path also runs what the
kernel does not cover (Izhikevich, alpha and delta synapses, STDP blocks,
the scalar path of groups of up to SMALL_N neurons).

`RTOD_PYNN_NATIVE=0` in the environment (read at import) or
`native.ENABLED = False` before a network is built selects the numpy path.
"""
from __future__ import annotations

import os

import numpy as np

ENV = "RTOD_PYNN_NATIVE"
ENABLED = os.environ.get(ENV, "1") != "0"
_KERNEL = None


def kernel():
    """The native module (loaded once; rtod_link.native checks it against
    the sources and rebuilds it when stale)."""
    global _KERNEL
    if _KERNEL is None:
        from rtod_link.native import load_rig_module

        _KERNEL = load_rig_module("pynn")
    return _KERNEL


def _col(value, dtype) -> np.ndarray:
    return np.ascontiguousarray(np.atleast_1d(np.asarray(value, dtype=dtype)))


def lif_kernel(g):
    """The kernel object of neuron group `g` (its constants as they are now),
    or False when `g` takes the numpy path."""
    if not ENABLED or g.neuron != "lif" or g.syn != "exp":
        return False
    k = kernel()
    dt = np.int64 if g.fixed else np.float64
    cond = g.model == "cond"
    cols = (g.R, g.eTC, g.T_ref, g._v_rest, g._v_reset, g._v_thresh, g._i_offset, g.init[0], g.init[1],
            g.dec[0], g.dec[1], g._e_rev_E if cond else 0, g._e_rev_I if cond else 0)
    params = [_col(c, np.int64 if i == 2 else dt) for i, c in enumerate(cols)]
    cls = k.FixedLif if g.fixed else k.FloatLif
    return cls(g.n, cond, bool(g.refractory_possible), params)


def lif_tick(g, nat, tick: int):
    """NeuronGroup.update of tick `tick` through the kernel: one call, or
    input / sample and probe / update when the tick is sampled, probed or
    has current sources."""
    k = tick & g.mask
    sh = g.shift
    probe = g.probe
    if probe is None and not g.sources and not any(s.idx.size and tick % s.step == 0 for s in g._logs):
        return nat.step(g.rings, k, g.V, g.Ie, g.Ii, g.rt, sh[0], sh[1])
    nat.input(g.rings, k, g.Ie, g.Ii, sh[0], sh[1])
    V = g.V
    g.sample(tick, V, g.Ie, g.Ii)
    if probe is not None:
        e, _ = g.gsyn(g.Ie[:1], g.Ii[:1])
        probe(tick, float(g.v_float(V[:1])[0]), float(e[0]))
    cs = g._source_offset(tick) if g.sources else None
    return nat.update(V, g.Ie, g.Ii, g.rt, cs)


def synapse_kernel(b):
    """The kernel object of static synapse block `b`, or False when it
    takes the numpy path (64-bit indices: more than 2^31 synapses)."""
    if not ENABLED or b.idx_dtype != np.int32:
        return False
    fixed = bool(b.post.fixed)
    if fixed:
        weight = b.const_weight if b.const_weight is not None else b.weight
        if not np.isscalar(weight) and weight.dtype != np.int32:
            return False
    else:
        weight = b.weight
        if weight.dtype != np.float64:
            return False
    delay = b.const_delay if b.const_delay is not None else b.delay
    if not np.isscalar(delay) and delay.dtype != np.int32:
        return False
    return kernel().Synapses(fixed, np.ascontiguousarray(b.indptr), np.ascontiguousarray(b.target),
                             weight if np.isscalar(weight) else np.ascontiguousarray(weight),
                             delay if np.isscalar(delay) else np.ascontiguousarray(delay), b.post.n)
