"""Population, PopulationView and Assembly of `rtod_host.pynn` (pyNN.common
subclasses). A Population keeps its parameters as arrays (PyNN names and
units) and owns one engine group; views and assemblies address it."""
from __future__ import annotations

import warnings

import numpy as np
from pyNN import common, errors
from pyNN.parameters import LazyArray, ParameterSpace, Sequence, simplify
from pyNN.standardmodels import StandardCellType

from . import engine as E
from . import simulator
from .recording import Recorder
from .poisson_variable import SpikeSourcePoissonVariable, VariablePoissonGroup
from .standardmodels import NEURON_TYPES, SpikeInjector, SpikeSourceArray, SpikeSourcePoisson

# additional_parameters the replica uses; sPyNNaker's others (splitter,
# n_steps_per_timestep, drop_late_spikes, ...) are accepted and ignored; any
# other name is warned about and ignored, as sPyNNaker 7.4.1 does
ADDITIONAL_PARAMETERS = ("seed", "spikes_per_second", "ring_buffer_sigma", "max_rate")
SPYNNAKER_ADDITIONAL = ("splitter", "n_steps_per_timestep", "drop_late_spikes", "incoming_spike_buffer_size",
                        "n_synapse_cores", "allow_delay_extensions", "neurons_per_core", "max_expected_summed_weight",
                        "virtual_key", "reserve_reverse_ip_tag", "receive_port", "receive_sdp_port", "receive_tag",
                        "receive_rate", "board_address", "notify", "max_atoms_per_core", "rate_update_port")


def _keys_of(ct) -> tuple:
    model, neuron, syn = ct.engine_build
    base = E.IZK_KEYS if neuron == "izk" else E.LIF_KEYS
    return base + (() if syn == "delta" else ("tau_syn_E", "tau_syn_I")) + (
        ("e_rev_E", "e_rev_I") if model == "cond" else ())


def _times_of(seq) -> np.ndarray:
    """One neuron's spike times (a Sequence, list, array or number) as a 1-d array."""
    v = getattr(seq, "value", seq)
    return np.asarray(v, dtype=np.float64).reshape(-1)


class Assembly(common.Assembly):
    _simulator = simulator

    @property
    def receptor_types(self):
        """Receptor types common to all populations, in the first one's order
        (PyNN 0.13 returns a set's order, so an Assembly's default receptor
        could be 'inhibitory' depending on the process's hash seed)."""
        common_rts = set.intersection(*(set(p.celltype.receptor_types) for p in self.populations))
        return [r for r in self.populations[0].celltype.receptor_types if r in common_rts]


def _native_of(pop, names):
    ct = pop.celltype
    if any(n in ct.computed_parameters() for n in names):
        names = ct.get_native_names()
    else:
        names = ct.get_native_names(*names)
    return names


class _ViewInitialValues(dict):
    """initialize() on a view stores through _set_initial_value_array; what
    PyNN then writes here is dropped, reads come from the grandparent."""

    def __init__(self, view):
        super().__init__()
        gp = view.grandparent
        idx = view._gp_indices()
        for k, v in gp._initial.items():
            dict.__setitem__(self, k, np.asarray(v)[idx])

    def __setitem__(self, key, value):
        pass


class PopulationView(common.PopulationView):
    _assembly_class = Assembly
    _simulator = simulator

    def _get_view(self, selector, label=None):
        return PopulationView(self, selector, label)

    def _gp_indices(self) -> np.ndarray:
        return np.asarray(self.index_in_grandparent(np.arange(self.size)), dtype=np.int64)

    def _get_parameters(self, *names):
        gp = self.grandparent
        idx = self._gp_indices()
        native = {n: simplify(np.asarray(gp._parameters[n])[idx]) for n in _native_of(gp, names)}
        return self.celltype.reverse_translate(ParameterSpace(native, shape=(self.size,)))

    def _set_parameters(self, parameter_space):
        gp = self.grandparent
        idx = self._gp_indices()
        parameter_space.evaluate(simplify=False)
        new = {name: np.array(gp._parameters[name], copy=True) for name in parameter_space.keys()}
        for name, value in parameter_space.items():
            new[name][idx] = value
        gp._check_and_store(new)

    def _set_initial_value_array(self, variable, initial_values):
        gp = self.grandparent
        gp._store_initial(variable, initial_values, self._gp_indices())

    @property
    def initial_values(self):
        """The view's initial values, from the grandparent's (PyNN 0.13's
        PopulationView has none, so view.initialize() failed)."""
        return _ViewInitialValues(self)


class Population(common.Population):
    __doc__ = common.Population.__doc__
    _simulator = simulator
    _recorder_class = Recorder
    _assembly_class = Assembly

    def __init__(self, size, cellclass, cellparams=None, structure=None, initial_values={}, label=None,
                 additional_parameters=None, **additional_kwargs):
        extra = dict(additional_parameters or {})
        extra.update(additional_kwargs)
        unknown = sorted(set(extra) - set(ADDITIONAL_PARAMETERS) - set(SPYNNAKER_ADDITIONAL))
        if unknown:
            warnings.warn(f"Population {label!r}: additional parameter(s) {unknown} are not known and are ignored "
                          f"(as on sPyNNaker); rtod_host.pynn uses {', '.join(ADDITIONAL_PARAMETERS)}", stacklevel=2)
        self._additional = {k: v for k, v in extra.items() if k in ADDITIONAL_PARAMETERS}
        self._group = None
        self._initial = {}
        self._forced_shifts = {}  # receptor -> ring-buffer shift, set by the host stack's --param weight_shift
        if not isinstance(cellclass, (type, StandardCellType)) and callable(cellclass):
            # sPyNNaker's factories (external_devices.SpikeInjector) given like a class
            cellclass, cellparams = cellclass(**(cellparams or {})), None
        elif cellparams is None and isinstance(cellclass, type):
            cellparams = {}  # a class without parameters: its defaults, as sPyNNaker builds it
        st = simulator.state
        counter = st.id_counter
        try:
            super().__init__(size, cellclass, cellparams=cellparams, structure=structure,
                             initial_values=initial_values, label=label)
            ctor_init = getattr(self.celltype, "initial_from_constructor", None)
            if ctor_init:
                self.initialize(**{k: v for k, v in ctor_init.items() if k not in (initial_values or {})})
        except BaseException:
            # no half-built population: a failed Population leaves the network as it was
            if self in st.populations:
                st.unregister_population(self)
            st.id_counter = counter
            raise

    def set_max_atoms_per_core(self, max_atoms_per_core) -> None:
        """sPyNNaker's core-splitting hint; accepted and ignored (no cores here)."""

    def record(self, variables, to_file=None, sampling_interval=None, locations=None, indexes=None):
        """PyNN's record(), plus sPyNNaker's `indexes` (record only those neurons)."""
        if indexes is not None:
            return self[list(indexes)].record(variables, to_file, sampling_interval, locations)
        return super().record(variables, to_file, sampling_interval, locations)

    def get_max_atoms_per_core(self):
        """sPyNNaker's core-splitting hint: every population is one 'core' here."""
        return self.size

    def add_placement_constraint(self, x, y, p=None) -> None:
        """sPyNNaker's placement constraint; accepted and ignored (no chips here)."""

    def spinnaker_get_data(self, variable, as_matrix=False, view_indexes=None):
        """sPyNNaker's numpy form of get_data: spikes as rows (id, time),
        a signal as rows (id, time, value), or with as_matrix a (time x
        neuron) matrix (utilities.neo_convertor)."""
        from .utilities import neo_convertor

        if isinstance(variable, (list, tuple)):
            if len(variable) != 1:
                raise ValueError("spinnaker_get_data takes one variable")
            variable = variable[0]
        pop = self if view_indexes is None else self[list(view_indexes)]
        block = pop.get_data(variable)
        if variable == "spikes":
            return neo_convertor.convert_spikes(block)
        if as_matrix:
            return np.asarray(block.segments[0].filter(name=variable)[0].magnitude)
        return neo_convertor.convert_data(block, variable)

    # ---------------------------------------------------------------- cells
    def _create_cells(self):
        ct = self.celltype
        if not isinstance(ct, NEURON_TYPES + (SpikeSourceArray, SpikeSourcePoisson, SpikeInjector,
                                              SpikeSourcePoissonVariable)):
            raise NotImplementedError(
                f"cell type {type(ct).__module__}.{type(ct).__name__} is not supported by rtod_host.pynn; "
                f"use rtod_host.pynn's {', '.join(t.__name__ for t in NEURON_TYPES)}, SpikeSourceArray, "
                f"SpikeSourcePoisson or external_devices.SpikeInjector")
        st = simulator.state
        if self.size < 1:
            raise ValueError(f"population {self.label!r}: size must be >= 1, got {self.size}")
        first = st.id_counter
        self.all_cells = np.array([simulator.ID(i) for i in range(first, first + self.size)], dtype=simulator.ID)
        for cell in self.all_cells:
            cell.parent = self
        self._mask_local = np.ones(self.size, dtype=bool)
        ps = ct.native_parameters
        ps.shape = (self.size,)
        ps.evaluate(simplify=False)
        self._parameters = {}
        self._check_and_store(dict(ps.items()), register=False)
        st.id_counter += self.size
        self._index = len(st.populations)
        st.register_population(self)

    def _check_and_store(self, new: dict, register: bool = True) -> None:
        params = dict(self._parameters)
        for name, value in new.items():
            if isinstance(value, Sequence) or (isinstance(value, np.ndarray) and value.dtype == object
                                               and value.ndim == 0):
                # one Sequence for the whole population (PyNN evaluates a
                # population of one to a bare Sequence): one per neuron
                seq = value.item() if isinstance(value, np.ndarray) else value
                arr = np.empty(self.size, dtype=object)
                for i in range(self.size):
                    arr[i] = seq
                params[name] = arr
                continue
            arr = np.asarray(value)
            if arr.dtype != object:
                arr = np.array(np.broadcast_to(arr, (self.size,)), dtype=np.float64)
            params[name] = arr
        ct = self.celltype
        if isinstance(ct, NEURON_TYPES):
            E.check_cell_parameters(params, self.size, self.label, simulator.state.dt, _keys_of(ct))
        elif isinstance(ct, SpikeSourcePoissonVariable) and not hasattr(self, "_schedule"):
            self._schedule = ct.schedule(self.size, self.label)  # checked here: a bad one builds nothing
        elif isinstance(ct, SpikeSourceArray):
            for i, seq in enumerate(params["spike_times"]):
                times = _times_of(seq)
                if times.size and (np.diff(times) < 0).any():
                    raise errors.InvalidParameterValueError(
                        f"population {self.label!r}: spike_times of neuron {i} are not in increasing order")
        self._parameters = params
        if register:
            simulator.state.params_changed(self)

    def _make_group(self, engine):
        ct = self.celltype
        n, label = self.size, self.label
        if isinstance(ct, NEURON_TYPES):
            model, neuron, syn = ct.engine_build
            return E.NeuronGroup(n, label, model, engine.mode, engine.dt, neuron=neuron, syn=syn)
        if isinstance(ct, SpikeSourceArray):
            return E.SpikeArrayGroup(n, label, engine.dt)
        if isinstance(ct, (SpikeSourcePoisson, SpikeSourcePoissonVariable)):
            seed = self._additional.get("seed")
            if seed is None:
                seed = int(np.random.SeedSequence([simulator.state.poisson_seed, self._index]).generate_state(1)[0])
            if isinstance(ct, SpikeSourcePoissonVariable):
                return VariablePoissonGroup(n, label, engine.dt, seed)
            return E.PoissonGroup(n, label, engine.dt, seed)
        return E.InjectorGroup(n, label)

    def _push_parameters(self, now_tick: int) -> None:
        g = self._group
        if isinstance(g, E.SpikeArrayGroup):
            g.set_spike_times(self._parameters["spike_times"], now_tick)
        elif isinstance(g, VariablePoissonGroup):
            g.set_schedule(self._schedule)
        elif isinstance(g, (E.NeuronGroup, E.PoissonGroup)):
            g.set_parameters(self._parameters)
        if isinstance(g, E.NeuronGroup):
            g.sources = [(src, np.asarray(src._injected[self], dtype=np.int64))
                         for src in simulator.state.current_sources if self in src._injected]

    # ---------------------------------------------------------------- initial values
    def _store_initial(self, variable, initial_values, idx=None) -> None:
        if isinstance(initial_values, LazyArray):
            n = self.size if idx is None else len(idx)
            initial_values.shape = (n,)
            vals = initial_values.evaluate(simplify=False)
        else:
            vals = initial_values
        vals = np.array(np.broadcast_to(np.asarray(vals, dtype=np.float64), (self.size if idx is None else len(idx),)))
        if not np.isfinite(vals).all():
            raise ValueError(f"population {self.label!r}: initial {variable} must be finite")
        cur = self._initial.get(variable)
        if cur is None:
            cur = np.zeros(self.size)
        cur = np.array(cur, copy=True)
        if idx is None:
            cur[:] = vals
        else:
            cur[idx] = vals
        self._initial[variable] = cur
        simulator.state.initial_changed(self, variable)

    def _set_initial_value_array(self, variable, initial_values):
        self._store_initial(variable, initial_values)

    def _initial_arrays(self) -> dict:
        return dict(self._initial)

    # ---------------------------------------------------------------- parameters
    def _get_view(self, selector, label=None):
        return PopulationView(self, selector, label)

    def _get_parameters(self, *names):
        native = {n: simplify(self._parameters[n]) for n in _native_of(self, names)}
        return self.celltype.reverse_translate(ParameterSpace(native, shape=(self.local_size,)))

    def _get_native_parameters(self, *names):
        return ParameterSpace({n: simplify(self._parameters[n]) for n in names}, shape=(self.local_size,))

    def _set_parameters(self, parameter_space):
        parameter_space.evaluate(simplify=False, mask=self._mask_local)
        self._check_and_store(dict(parameter_space.items()))
