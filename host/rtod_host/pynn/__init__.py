"""rtod_host.pynn: the rig's bit-faithful SpiNNaker replica as a PyNN backend,
"sPyNNaker without a board".

    import rtod_host.pynn as sim        # instead of: import pyNN.spiNNaker as sim

    sim.setup(timestep=1.0)             # mode="fixed" (s16.15, default) | "float64"
    inj = sim.Population(1, sim.external_devices.SpikeInjector(), label="injector")
    out = sim.Population(1, sim.IF_curr_exp(tau_m=100.0, v_thresh=-59.5, tau_refrac=0.0), label="output")
    sim.Projection(inj, out, sim.OneToOneConnector(), sim.StaticSynapse(weight=1.0, delay=1.0))
    sim.external_devices.activate_live_output_for(out)
    ...

Built on pyNN.common like PyNN's own backends. sPyNNaker 7.4.1's models
in its fixed-point arithmetic: IF_curr_exp, IF_cond_exp, IF_curr_alpha,
IF_curr_delta, Izhikevich, IZK_cond_exp (extra_models.Izhikevich_cond),
SpikeSourceArray, SpikeSourcePoisson (live rate control), SpikeInjector;
DCSource, ACSource, StepCurrentSource, NoisyCurrentSource; every PyNN
connector; StaticSynapse and STDPMechanism (SpikePairRule with Additive /
MultiplicativeWeightDependence); record spikes, v, u, gsyn_exc, gsyn_inh;
get_data() as neo Blocks; sPyNNaker's own calls (name(), get_machine(),
set_number_of_neurons_per_core, ..., utilities.neo_convertor). The
arithmetic is the reference backend's (rtod_host.snn.fixed), with
sPyNNaker's ring-buffer weight scaling (shifts.py) and integer-tick delays
of any length.

setup() takes sPyNNaker's arguments plus:
  mode="fixed" | "float64"  arithmetic (default fixed);
  realtime=None | True | False  pace run() by the wall clock (None: when a
      live connection is bound, as on a board);
  rng_seed=int  base seed of SpikeSourcePoisson populations.
The default time step is PyNN's 0.1 ms, as in sPyNNaker 7.4.1 (which warns
about it); the rig's networks use timestep=1.0.

docs/snn.md ("The replica as a PyNN backend") lists what is implemented, what
raises NotImplementedError, and the PyNN system-test results.
"""
from __future__ import annotations

import math
import warnings

from pyNN import common, errors, random, space  # noqa: F401
from pyNN.common.control import DEFAULT_TIMESTEP
from pyNN.connectors import *  # noqa: F403
from pyNN.network import Network  # noqa: F401
from pyNN.random import GSLRNG, NumpyRNG, RandomDistribution  # noqa: F401
from pyNN.recording import get_io
# the structures and distance sPyNNaker re-exports from pyNN.space (scripts
# write `structure=sim.Grid2D(...)`)
from pyNN.space import Cuboid, Grid2D, Grid3D, Line, RandomStructure, Space, Sphere, distance  # noqa: F401
from pyNN.standardmodels import StandardCellType

from . import external_devices  # noqa: F401
from . import extra_models  # noqa: F401
from . import simulator
from . import utilities  # noqa: F401
from .engine import MODES, EngineError  # noqa: F401
from .populations import Assembly, Population, PopulationView  # noqa: F401
from .projections import Projection
from .simulator import ConfigurationError, state  # noqa: F401
from .standardmodels import *  # noqa: F403
from .standardmodels import StaticSynapse



def name() -> str:
    """The simulator's name (a function, as in sPyNNaker: `sim.name()`)."""
    return simulator.name


def SpiNNakerProjection(*args, **kwargs):  # noqa: N802
    """sPyNNaker's alias of Projection."""
    return Projection(*args, **kwargs)


def setup(timestep=None, min_delay="auto", max_delay=None, database_socket_addresses=None,
          time_scale_factor=None, n_chips_required=None, n_boards_required=None, mode="fixed", realtime=None,
          rng_seed=None, **extra_params):
    """Start a new network (any existing one is discarded). Returns the MPI
    rank (0). Time step and delays in ms."""
    if timestep is None:
        warnings.warn(f"setup(): no timestep given, using PyNN's default {DEFAULT_TIMESTEP} ms as sPyNNaker 7.4.1 "
                      "does (the rig's networks use timestep=1.0)", stacklevel=2)
        timestep = DEFAULT_TIMESTEP
    elif timestep == "auto":
        timestep = 1.0
    try:
        timestep = float(timestep)
    except (TypeError, ValueError):
        raise ValueError(f"setup(): timestep must be a number of ms, got {timestep!r}") from None
    if not math.isfinite(timestep) or timestep <= 0:
        raise ValueError(f"setup(): timestep must be > 0 ms, got {timestep}")
    if round(timestep * 32768) < 1:
        raise ValueError(f"setup(): timestep {timestep} ms is below the chip's s16.15 resolution")
    if mode not in MODES:
        raise ValueError(f"setup(): unknown mode {mode!r}; choose from {', '.join(MODES)}")
    if realtime not in (None, True, False):
        raise ValueError(f"setup(): realtime must be None, True or False, got {realtime!r}")
    if min_delay != "auto" and not isinstance(min_delay, (int, float)):
        raise ValueError(f"setup(): min_delay must be a number of ms or 'auto', got {min_delay!r}")
    common.setup(timestep, timestep if min_delay == "auto" else min_delay, **extra_params)
    st = simulator.state
    st.clear()
    st.setup_count += 1
    st.dt = timestep
    st.min_delay = min_delay
    st.max_delay = "auto" if max_delay in (None, "auto") else float(max_delay)
    st.mode = st.override_mode or mode
    st.realtime = realtime
    st.poisson_seed = simulator.DEFAULT_POISSON_SEED if rng_seed is None else int(rng_seed)
    return 0


def end(compatible_output=True):
    """Write data requested with a filename. The network and its
    recordings stay readable."""
    st = simulator.state
    for population, variables, filename in st.write_on_end:
        population.write_data(get_io(filename), variables)
    st.write_on_end = []


run, run_until = common.build_run(simulator)
run_for = run
reset = common.build_reset(simulator)
initialize = common.initialize


def get_current_time():
    """Current simulation time (ms)."""
    return simulator.state.t


def get_time_step():
    """The time step (ms)."""
    return simulator.state.dt


def get_min_delay():
    """The minimum delay (ms); with min_delay='auto', the shortest delay in
    the network (one time step if there are no connections)."""
    st = simulator.state
    if st.min_delay != "auto":
        return st.min_delay
    delays = [float(p._values["delay"].min()) for p in st.projections if len(p)]
    return min(delays) if delays else st.dt


def get_max_delay():
    """The maximum delay (ms): any number of time steps works."""
    st = simulator.state
    if st.max_delay != "auto":
        return st.max_delay
    delays = [float(p._values["delay"].max()) for p in st.projections if len(p)]
    return max(delays) if delays else float("inf")


def num_processes():
    return 1


def rank():
    return 0


create = common.build_create(Population)
connect = common.build_connect(Projection, FixedProbabilityConnector, StaticSynapse)  # noqa: F405
record = common.build_record(simulator)


def record_v(source, filename):
    return record(["v"], source, filename)


def record_gsyn(source, filename):
    return record(["gsyn_exc", "gsyn_inh"], source, filename)


def set_number_of_neurons_per_core(neuron_type, max_permitted):
    """sPyNNaker's core-splitting hint; accepted and ignored (no cores here).
    As on sPyNNaker, the neuron type must be a class, not a string."""
    if isinstance(neuron_type, str):
        raise TypeError("set_number_of_neurons_per_core expects the neuron type as a class, not a str "
                        "(as sPyNNaker 7 does)")


def set_number_of_synapse_cores(neuron_type, n_synapse_cores):
    """sPyNNaker's synapse-core hint; accepted and ignored (no cores here)."""


def set_allow_delay_extensions(neuron_type, allow_delay_extensions):
    """sPyNNaker's delay-extension switch; accepted and ignored (any delay
    works here, as it does on a board with delay extensions)."""


def NativeRNG(seed_value=None, **kwargs):  # noqa: N802
    """sPyNNaker's on-board RNG stub (it is not implemented there either)."""
    raise NotImplementedError("NativeRNG is not implemented by rtod_host.pynn (nor by sPyNNaker 7.4.1); "
                              "use NumpyRNG")


class ReplicaMachine:
    """What get_machine() returns: the replica has no SpiNNaker machine. Its
    size attributes say so (0 chips); any other attribute of sPyNNaker's
    Machine raises NotImplementedError naming it."""

    n_chips = 0
    width = 0
    height = 0
    total_cores = 0
    chips = ()
    ethernet_connected_chips = ()

    def __getattr__(self, attr):
        raise NotImplementedError(f"get_machine().{attr}: rtod_host.pynn runs without a SpiNNaker machine")

    def __repr__(self):
        return "ReplicaMachine(no SpiNNaker machine: rtod_host.pynn computes on the host)"


def get_machine():
    """sPyNNaker's get_machine(): here a ReplicaMachine (0 chips)."""
    return ReplicaMachine()


from .unsupported import install as _install  # noqa: E402

# sPyNNaker-only features the replica does not have (NotImplementedError naming them)
_install(globals(), ("StructuralMechanismStatic", "StructuralMechanismSTDP", "LastNeuronSelection", "RandomSelection",
                     "DistanceDependentFormation", "RandomByWeightElimination"), "", "structural plasticity")
_install(globals(), ("Convolution", "ConvolutionConnector", "PoolDense", "PoolDenseConnector"), "",
         "sPyNNaker's local-only (convolution) synapses")
_install(globals(), ("KernelConnector",), "", "sPyNNaker's 2D kernel connector; FromListConnector with the "
         "kernel's connection list gives the same network")


def list_standard_models():
    """The names of the StandardCellType classes this backend implements."""
    from .standardmodels import IMPLEMENTED_CELLS

    return [n for n in IMPLEMENTED_CELLS if isinstance(globals().get(n), type)
            and issubclass(globals()[n], StandardCellType)]
