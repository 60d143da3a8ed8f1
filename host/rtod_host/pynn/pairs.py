"""A network script that is the two-neuron network replicated (injector
neuron j -> IF_curr_exp neuron j, one to one, nothing else: the paper's
network per sonar, networks/tri_sonar.py, or once, networks/two_neuron.py)
runs on the reference arithmetic instead of the replica's engine
(snn.bank.ReferenceBank): the same results tick for tick, far cheaper per
tick, and with the host stack's bulk paths (run_idle with the injectors'
schedules, first_spike; with the emulator's native loop all neurons in
one call), so the lockstep scheduler runs the host across its injections
and predicts its output spikes as it does for the reference backend.

`pair_bank` decides from the built engine itself, not from the script's
text: two groups (the injector, one IF_curr_exp output), one static block
i -> i with one weight and one delay, the same constants for every output
neuron and equal to the reference backend's for the network's spec, no
current sources, no recording but the backend's own probe, no Poisson
control, and no live-connection callbacks (user code that could look at
the engine while it runs). Anything else (or reduce_pairs=False) keeps the
replica's engine.
"""
from __future__ import annotations

import numpy as np

from ..snn.bank import ReferenceBank
from ..snn.network import CELL_KEYS, NetworkError, NetworkSpec


def _uniform(a, n: int):
    """The one value of a per-neuron column, or None when they differ."""
    v = np.broadcast_to(np.asarray(a), (n,))
    return v[0].item() if (v == v[0]).all() else None


def _topology(state, net, neurons) -> str:
    """"" when the built network is replicated pairs, else why not."""
    from . import engine as E
    from .standardmodels import IF_curr_exp

    eng = state.engine
    inj, outs = net.injector, [q for q, _ in net.outputs]
    if len(outs) != 1 or outs[0] is inj:
        return f"{len(outs)} live-output populations"
    out = outs[0]
    g_in, g_out = inj._group, out._group
    if not isinstance(out.celltype, IF_curr_exp) or not isinstance(g_out, E.NeuronGroup):
        return "the output is not IF_curr_exp"
    if (g_out.model, g_out.neuron, g_out.syn) != ("curr", "lif", "exp") or g_out.n != g_in.n:
        return "the output is not one IF_curr_exp neuron per injector neuron"
    if len(eng.groups) != 2 or eng.groups[0] is not g_in or eng.groups[1] is not g_out:
        return f"{len(eng.groups)} populations"
    if len(state.projections) != 1 or len(eng.blocks) != 1 or type(eng.blocks[0]) is not E.SynapseBlock:
        return f"{len(eng.blocks)} synapse blocks"
    b = eng.blocks[0]
    n = g_out.n
    if b.pre is not g_in or b.post is not g_out or b.receptor != E.EXC:
        return "the projection is not injector -> output, excitatory"
    if not (np.array_equal(b.indptr, np.arange(n + 1)) and np.array_equal(b.target, np.arange(n))):
        return "the projection is not one to one"
    if b.const_delay is None or _uniform(b.weight, len(b)) is None:
        return "the connections' weights or delays differ"
    if g_out.sources or state.current_sources or state.poisson_controls:
        return "current sources or Poisson control"
    if g_in.record_spikes or g_out.record_spikes or any(s.idx.size for s in g_out.signals.values()):
        return "a population is recorded"
    for conn in state.bound_connections:
        for table in (conn._init, conn._recv, conn._recv_no_time):
            if any(table.values()):
                return "a live connection has callbacks"
    if len(set(int(j) for j in neurons)) != len(neurons):
        return "the host injects one neuron twice in a tick"
    return ""


def _reduce(state, net, neurons, mode: str, record: bool) -> tuple[ReferenceBank | None, str]:
    """(a ReferenceBank in the engine's state, "") or (None, why not)."""
    why = _topology(state, net, neurons)
    if why:
        return None, why
    from . import engine as E

    out = net.outputs[0][0]
    g, b = out._group, state.engine.blocks[0]
    n = g.n
    cell = {}
    for k in CELL_KEYS:
        v = _uniform(out._parameters[k], n)
        if v is None:
            return None, f"the output neurons' {k} differ"
        cell[k] = float(v)
    w_raw = _uniform(b.weight, len(b))
    fixed = mode == "fixed"
    try:
        spec = NetworkSpec(cell=cell, weight_nA=abs(float(state.projections[0]._values["weight"][0])),
                           delay_ms=float(b.const_delay) * state.dt, dt_ms=float(state.dt),
                           weight_shift=int(g.shift[E.EXC]) if fixed else NetworkSpec().weight_shift)
    except NetworkError as e:
        return None, f"no reference network: {e}"
    bank = ReferenceBank(n, spec, mode=mode, record=record, inject_default=[int(j) for j in neurons])
    c = bank._consts
    # the engine's constants per neuron, in the reference's order
    # (R, eTC, dec, init, v_rest, v_reset, v_th, i_off, T_ref)
    mine = (g.R, g.eTC, g.dec[E.EXC], g.init[E.EXC], g._v_rest, g._v_reset, g._v_thresh, g._i_offset, g.T_ref)
    if any(_uniform(have, n) != want for want, have in zip(c[:9], mine)):
        return None, "the engine's neuron constants are not the reference's"
    # ring units (fixed) or nA (float64) per spike, and the delay in ticks
    if (c[13:15] if fixed else c[10:12]) != (w_raw, b.const_delay):
        return None, "the engine's synapse is not the reference's"
    if g.Ii.any() or g.rings.any():
        return None, "input pending or an inhibitory current"
    bank.set_raw_states(state.engine.tick, g.V.tolist(), g.Ie.tolist(), g.rt.tolist())
    return bank, ""


def why_not(state, net, neurons, mode: str = "fixed") -> str:
    """"" when the built network runs on a ReferenceBank, else why not."""
    return _reduce(state, net, neurons, mode, False)[1]


def pair_bank(state, net, neurons, mode: str, record: bool) -> ReferenceBank | None:
    """A ReferenceBank in the engine's state for the built network, or None
    (why_not says why)."""
    return _reduce(state, net, neurons, mode, record)[0]

