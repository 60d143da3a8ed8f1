"""Projection of `rtod_host.pynn` and the step that turns all projections
into the engine's synapse blocks (weights scaled and quantised per target
population and receptor as sPyNNaker does, delays in whole ticks).

Connections are made by PyNN's own connector algorithms (so a script with a
seeded RNG gets the same connections here as on pyNN.nest), except
OneToOneConnector, which is done here directly (PyNN 0.13's fails on 1 -> 1
projections with numpy >= 2.1).
"""
from __future__ import annotations

import numpy as np
from pyNN import common, connectors, errors
from pyNN.space import Space

from . import engine as E
from . import shifts as S
from . import simulator
from .plasticity import PairRule, STDPMechanism
from .standardmodels import StaticSynapse

RECEPTOR_INDEX = {"excitatory": E.EXC, "inhibitory": E.INH}


class Connection(common.Connection):
    """One connection of a projection; weight and delay can be read and set."""

    def __init__(self, projection, i):
        self._prj = projection
        self._i = i

    @property
    def presynaptic_index(self):
        return int(self._prj._pre[self._i])

    @property
    def postsynaptic_index(self):
        return int(self._prj._post[self._i])

    def _get(self, name):
        self._prj._sync_weights()
        return float(self._prj._values[name][self._i])

    def _set(self, name, value):
        self._prj._assign(name, np.asarray([self._i]), np.asarray([value], dtype=np.float64))

    weight = property(lambda self: self._get("weight"), lambda self, v: self._set("weight", v))
    delay = property(lambda self: self._get("delay"), lambda self, v: self._set("delay", v))

    def as_tuple(self, *attribute_names):
        return tuple(getattr(self, name) for name in attribute_names)


class Projection(common.Projection):
    __doc__ = common.Projection.__doc__
    _simulator = simulator
    _static_synapse_class = StaticSynapse

    def __init__(self, presynaptic_population, postsynaptic_population, connector, synapse_type=None,
                 source=None, receptor_type=None, space=Space(), label=None):
        if synapse_type is not None and not isinstance(synapse_type, (StaticSynapse, STDPMechanism)):
            raise NotImplementedError(
                f"synapse type {type(synapse_type).__name__} is not implemented by rtod_host.pynn; "
                f"use rtod_host.pynn's StaticSynapse or STDPMechanism")
        if source is not None:
            raise NotImplementedError("rtod_host.pynn: a Projection's `source` (multicompartment cells) is not supported")
        common.Projection.__init__(self, presynaptic_population, postsynaptic_population, connector,
                                   synapse_type, source, receptor_type, space, label)
        if self.label is None:
            self.label = f"projection{len(simulator.state.projections)}"
        for side, pop in (("pre", self.pre), ("post", self.post)):
            for p in _populations_of(pop):
                if p.__class__.__module__ != "rtod_host.pynn.populations":
                    raise errors.ConnectionError(f"projection {self.label!r}: {side}synaptic population {p.label!r} "
                                                 f"is not an rtod_host.pynn population")
        self._chunks: list[tuple] = []
        self._plastic_blocks: list = []  # engine PlasticBlocks of an STDP projection (weights read back)
        if isinstance(connector, connectors.OneToOneConnector):
            self._one_to_one()
        else:
            connector.connect(self)
        self._finalise()
        simulator.state.register_projection(self)

    # ---------------------------------------------------------------- making connections
    def _one_to_one(self):
        if self.pre.size != self.post.size:
            raise errors.ConnectionError(
                f"projection {self.label!r}: OneToOneConnector needs pre and post of the same size "
                f"({self.pre.size} != {self.post.size})")
        idx = np.arange(self.pre.size)
        ps = self._connector._parameters_from_synapse_type(self)
        values = {}
        for name, larr in ps.items():
            values[name] = (larr.evaluate(simplify=True) if larr.is_homogeneous
                            else np.asarray(larr[idx, idx], dtype=np.float64))
        if self._connector.safe:
            for pname, check in self.synapse_type.parameter_checks.items():
                if pname in values:
                    check(values[pname], self)
        self._chunks.append((idx, idx, values))

    def _convergent_connect(self, presynaptic_indices, postsynaptic_index, location_selector=None,
                            **connection_parameters):
        if location_selector is not None:
            raise NotImplementedError("rtod_host.pynn does not support multicompartment location selectors")
        pre = np.asarray(presynaptic_indices, dtype=np.int64).reshape(-1)
        post = np.full(pre.size, int(postsynaptic_index), dtype=np.int64)
        self._chunks.append((pre, post, dict(connection_parameters)))

    def _finalise(self):
        pres, posts = [], []
        values = {"weight": [], "delay": []}
        for pre, post, params in self._chunks:
            pres.append(pre)
            posts.append(post)
            for name in values:
                v = params.get(name, 0.0 if name == "weight" else self.synapse_type._get_minimum_delay())
                values[name].append(np.broadcast_to(np.asarray(v, dtype=np.float64), pre.shape))
        self._chunks = []
        self._pre = np.concatenate(pres) if pres else np.zeros(0, dtype=np.int64)
        self._post = np.concatenate(posts) if posts else np.zeros(0, dtype=np.int64)
        self._values = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in values.items()}
        self._values["delay"] = self._round_delays(self._values["delay"])

    def _round_delays(self, d):
        dt = simulator.state.dt
        return E.tick_times(E.ticks_of_delay(d, dt), dt)

    def _assign(self, name, idx, values):
        if name not in self._values:
            raise NotImplementedError(f"rtod_host.pynn: synapses can set weight and delay, not {name!r}")
        self._sync_weights()
        v = np.array(self._values[name], copy=True)
        v[idx] = values
        if name == "weight":
            self.synapse_type.parameter_checks["weight"](v, self)
        else:
            v = self._round_delays(v)
        self._values[name] = v
        simulator.state.structure_changed()

    @property
    def plastic(self) -> bool:
        return isinstance(self.synapse_type, STDPMechanism)

    def _sync_weights(self) -> None:
        """Copy learnt weights from the engine into the projection's values
        (in PyNN units: the 16-bit weight x its resolution, sign kept)."""
        if not self._plastic_blocks:
            return
        w = np.array(self._values["weight"], copy=True)
        sign = -1.0 if (w < 0).any() else 1.0
        for block in self._plastic_blocks:
            g = block.post
            scale = E.COND_WEIGHT_SCALE if g.model == "cond" else 1.0
            w[block.rows] = sign * block.weight.astype(np.float64) / float(1 << (15 - g.shift[block.receptor])) / scale
        self._values["weight"] = w

    # ---------------------------------------------------------------- PyNN API
    def __len__(self):
        return int(self._pre.size)

    def __getitem__(self, i):
        if not -len(self) <= i < len(self):
            raise IndexError(f"connection {i} out of range ({len(self)} connections)")
        return Connection(self, i % len(self))

    @property
    def connections(self):
        return (Connection(self, i) for i in range(len(self)))

    def set(self, **attributes):
        common.Projection.set(self, **attributes)

    def _set_attributes(self, parameter_space):
        parameter_space.evaluate(simplify=True)
        for name, value in parameter_space.items():
            if name not in self._values:
                raise NotImplementedError(f"rtod_host.pynn: Projection.set({name}=...) is not implemented "
                                          f"(weight and delay are)")
            arr = np.asarray(value, dtype=np.float64)
            vals = arr if arr.ndim == 0 else arr[self._pre, self._post]
            self._assign(name, slice(None), np.broadcast_to(vals, self._pre.shape))

    def _set_initial_value_array(self, variable, initial_value):
        raise NotImplementedError("rtod_host.pynn: static synapses have no state variables")

    def _attribute(self, name) -> np.ndarray:
        """One value per connection: weight, delay, or (STDP) a rule parameter."""
        if name in self._values:
            return self._values[name]
        st = self.synapse_type
        if self.plastic and name in st.get_parameter_names():
            for comp in (st.timing_dependence, st.weight_dependence):
                if name in comp.get_parameter_names():
                    v = float(comp.parameter_space[name].base_value)
                    return np.full(len(self), v)
            if name == "dendritic_delay_fraction":
                return np.full(len(self), float(st.dendritic_delay_fraction))
        known = ["weight", "delay"] + (st.get_parameter_names()[2:] if self.plastic else [])
        raise ValueError(f"synapses of projection {self.label!r} have no attribute {name!r} ({', '.join(known)})")

    def _get_attributes_as_list(self, names):
        self._sync_weights()
        cols = []
        for name in names:
            if name == "presynaptic_index":
                cols.append(self._pre)
            elif name == "postsynaptic_index":
                cols.append(self._post)
            else:
                cols.append(self._attribute(name))
        return [tuple(float(c[i]) if not n.endswith("index") else int(c[i]) for c, n in zip(cols, names))
                for i in range(len(self))]

    def _get_attributes_as_arrays(self, names, multiple_synapses="sum"):
        self._sync_weights()
        ops = {"sum": np.add, "min": np.minimum, "max": np.maximum}
        out = []
        for name in names:
            name = name[:-1] if name.endswith("s") and name[:-1] in self._values else name
            vals = self._attribute(name)
            a = np.full((self.pre.size, self.post.size), np.nan)
            if multiple_synapses in ("first", "last"):
                order = np.arange(len(self))
                if multiple_synapses == "first":
                    order = order[::-1]
                a[self._pre[order], self._post[order]] = vals[order]
            else:
                seen = np.zeros(a.shape, dtype=bool)
                seen[self._pre, self._post] = True
                acc = np.full(a.shape, {"sum": 0.0, "min": np.inf, "max": -np.inf}[multiple_synapses])
                ops[multiple_synapses].at(acc, (self._pre, self._post), vals)
                a[seen] = acc[seen]
            out.append(a)
        return out


def _populations_of(p):
    if isinstance(p, common.Assembly):
        return [q.grandparent if hasattr(q, "grandparent") else q for q in p.populations]
    return [p.grandparent if hasattr(p, "grandparent") else p]


# --------------------------------------------------------------------------- engine blocks

def _split_by_population(st, side, idx):
    """Projection-space indices -> (population, local index) for each population touched."""
    ids = np.asarray(side.all_cells, dtype=np.int64)[idx]
    starts = np.asarray([int(p.first_id) for p in st.populations], dtype=np.int64)
    which = np.searchsorted(starts, ids, side="right") - 1
    out = {}
    for k in np.unique(which):
        sel = which == k
        pop = st.populations[int(k)]
        out[pop] = (np.flatnonzero(sel), ids[sel] - int(pop.first_id))
    return out


def build_blocks(st) -> list:
    """All projections -> synapse blocks (one per pre group, post group,
    receptor), with the ring-buffer shifts of every target set first."""
    mode = st.engine.mode
    dt = st.dt
    pieces = []  # (prj, pre_pop, post_pop, receptor, pre_local, post_local, weight, delay_ms)
    for prj in st.projections:
        if not len(prj):
            continue
        r = RECEPTOR_INDEX.get(prj.receptor_type)
        if r is None:
            raise errors.ConnectionError(f"projection {prj.label!r}: receptor type {prj.receptor_type!r} "
                                         f"(rtod_host.pynn has excitatory and inhibitory)")
        pre_parts = _split_by_population(st, prj.pre, prj._pre)
        for pre_pop, (sel_a, pre_local) in pre_parts.items():
            post_parts = _split_by_population(st, prj.post, prj._post[sel_a])
            for post_pop, (sel_b, post_local) in post_parts.items():
                rows = sel_a[sel_b]
                pieces.append((prj, pre_pop, post_pop, r, pre_local[sel_b], post_local,
                               prj._values["weight"][rows], prj._values["delay"][rows], rows))
    # ring-buffer shifts per (post population, receptor), from whole projections
    stats: dict = {}
    for prj, pre_pop, post_pop, r, _pl, post_local, _w, _d, _rows in pieces:
        key = (post_pop, r)
        seen = stats.setdefault(key, {})
        if id(prj) in seen:
            continue
        wv = prj.synapse_type.parameter_space["weight"].base_value
        dv = prj.synapse_type.parameter_space["delay"].base_value
        ps = S.projection_stats(prj._connector, wv, dv, prj.pre.size, prj.post.size, prj._post,
                                prj._values["weight"], prj._values["delay"])
        if prj.plastic:
            # a plastic weight can grow to the rule's w_max (sPyNNaker's
            # synapse dynamics report max(w_max, the initial weights))
            wm = max(ps.w_max, abs(prj.synapse_type.w_max))
            ps = S.ProjectionStats(n_conns=ps.n_conns, w_mean=max(ps.w_mean, wm), w_var=ps.w_var, w_max=wm,
                                   d_var=ps.d_var)
        seen[id(prj)] = ps
    for pop in st.populations:
        g = pop._group
        if not g.is_neuron:
            continue
        scale = E.COND_WEIGHT_SCALE if g.model == "cond" else 1.0
        sps = float(pop._additional.get("spikes_per_second", S.SPIKES_PER_SECOND))
        sigma = float(pop._additional.get("ring_buffer_sigma", S.RING_BUFFER_SIGMA))
        for r in (E.EXC, E.INH):
            bound = S.max_weight(list(stats.get((pop, r), {}).values()), scale, sps, sigma, dt)
            sh = pop._forced_shifts.get(r, S.shift_for(bound))
            if sh > S.MAX_SHIFT:
                raise errors.ConnectionError(
                    f"population {pop.label!r}: its {'excitatory' if r == E.EXC else 'inhibitory'} input can sum "
                    f"to {bound / scale:g}, beyond what the chip's 16-bit weights with a shift <= {S.MAX_SHIFT} hold")
            g.shift[r] = sh
    blocks: dict = {}
    plastic = []
    for prj in st.projections:
        prj._plastic_blocks = []
    for prj, pre_pop, post_pop, r, pre_local, post_local, w, d, rows in pieces:
        g = post_pop._group
        ticks = E.ticks_of_delay(d, dt)
        if ticks.size and ticks.min() < 1:
            bad = d[ticks < 1][0]
            raise errors.ConnectionError(
                f"projection {prj.label!r}: delay {bad} ms is shorter than one time step ({dt} ms); "
                f"the chip needs at least one step")
        aw = np.abs(w)
        if mode == "fixed":
            scale = E.COND_WEIGHT_SCALE if g.model == "cond" else 1.0
            units = np.rint(aw * scale * float(1 << (15 - g.shift[r]))).astype(np.int64)
            if units.size and units.max() > E.RING_MAX:
                raise errors.ConnectionError(f"projection {prj.label!r}: weight {aw.max()} does not fit 16 bits "
                                             f"with shift {g.shift[r]}")
            wv = units
        else:
            wv = aw
        if prj.plastic:
            if mode != "fixed":
                raise NotImplementedError("rtod_host.pynn: STDP runs in fixed mode only (setup(mode='fixed'))")
            scale = E.COND_WEIGHT_SCALE if g.model == "cond" else 1.0
            rule = PairRule(prj.synapse_type, dt, scale, g.shift[r])
            b = E.PlasticBlock(pre_pop._group, g, r, pre_local, post_local, wv, ticks, rule, rows)
            prj._plastic_blocks.append(b)
            plastic.append(b)
            continue
        key = (id(pre_pop), id(post_pop), r)
        blocks.setdefault(key, [pre_pop._group, g, r, [], [], [], []])
        b = blocks[key]
        b[3].append(pre_local)
        b[4].append(post_local)
        b[5].append(wv)
        b[6].append(ticks)
    out = []
    for pre_g, post_g, r, a, b, w, d in blocks.values():
        out.append(E.SynapseBlock(pre_g, post_g, r, np.concatenate(a), np.concatenate(b), np.concatenate(w),
                                  np.concatenate(d)))
    return out + plastic


__all__ = ["Projection", "Connection", "build_blocks"]
