"""Network scripts for the host stack: a user's PyNN script (written for
pyNN.spiNNaker, with `import rtod_host.pynn as sim`) as the rig's network.

Loading a script (`load_script`): the file is executed with
`__name__ == "__rtod_network__"` while the simulator is in hosted mode.
The script builds its network as it would for a board; a `sim.run(...)`
call ends the script there (HandOver), and everything under
`if __name__ == "__main__":` is skipped. Then:

- the injector is the script's SpikeInjector population (if it has several:
  the one labelled "injector", or the one named by `injector=`);
- the outputs are the populations it activates for live output
  (`activate_live_output_for`), in that order; output neuron ids are
  numbered across them (first population 0..n-1, the next from n);
- `ScriptBackend` is the rig's `snn.base.Backend` on it: `inject()` during
  host tick T makes the injector's neurons (default: neuron 0, the robot's
  one sensor) spike in tick T (so they act at T + delay), `step()` computes
  tick T and returns the ids of output neurons that spiked, and calls the
  script's receive callbacks (label, T, ids) synchronously. The script's
  init callbacks run once; its start/resume callbacks do not (the rig's
  encoder is the spike source); pause/stop callbacks run at close();
  a network that is the two-neuron network replicated (one injector
  neuron -> one IF_curr_exp neuron per sonar, no callbacks or recording)
  runs on the reference arithmetic instead, with the host stack's bulk
  paths (pairs.py; the same results tick for tick);
- `script_spec` describes the script as a NetworkSpec (what the reference,
  nest and spinnaker backends run) when it is the two-neuron topology:
  one SpikeInjector neuron -> one excitatory connection -> one IF_curr_exp
  neuron activated for live output, 1 ms time step. Other scripts give a
  spec with reducible=False that only backend pynn-rtod accepts.

The default network is `networks/two_neuron.py` beside this file (also
examples/two_neuron.py): default_network.toml is what it describes to
(host/tests/test_pynn_hosted.py checks that), so the reference backend's
default network comes from the script without running PyNN on the rig's
default path.
"""
from __future__ import annotations

import os
import runpy
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..snn.base import Recording
from ..snn.network import CELL_KEYS, NetworkError, NetworkSpec
from .pairs import pair_bank

DEFAULT_SCRIPT = Path(__file__).resolve().parent / "networks" / "two_neuron.py"
RUN_NAME = "__rtod_network__"


class ScriptError(NetworkError):
    """A network script that cannot be loaded or does not fit the rig."""


@dataclass(frozen=True)
class ScriptNetworkSpec(NetworkSpec):
    """A NetworkSpec that came from a PyNN script. `reducible` is False when
    the script is not the two-neuron topology (then only backend pynn-rtod
    can run it; `reason` says why)."""

    script: str = ""
    reducible: bool = True
    reason: str = ""


@dataclass
class LoadedNetwork:
    path: Path
    injector: object  # Population
    outputs: list  # [(Population, first output id)]
    connections: list
    namespace: dict


def _sim():
    import rtod_host.pynn as sim  # noqa: PLC0415 - heavy (PyNN), only when a script is used

    return sim


def load_script(path: str | os.PathLike | None = None, mode: str | None = None, injector: str | None = None):
    """Execute a network script in hosted mode (only while it runs: a later
    sim.run() is an ordinary run again); returns a LoadedNetwork."""
    sim = _sim()
    from . import external_devices as ext
    from .simulator import HandOver, state
    from .standardmodels import SpikeInjector

    p = Path(path) if path is not None else DEFAULT_SCRIPT
    if not p.is_file():
        raise ScriptError(f"network script not found: {p}")
    if mode is not None and mode not in sim.MODES:
        raise ScriptError(f"unknown mode {mode!r}; choose from {', '.join(sim.MODES)}")
    first_conn = ext.last_serial()
    state.hosted = True
    state.override_mode = mode
    sim.setup(timestep=1.0)  # a clean state; the script's own setup() replaces it
    ns: dict = {}
    try:
        ns = runpy.run_path(str(p), run_name=RUN_NAME)
    except HandOver:
        pass
    except SystemExit as e:
        _close_connections(ext.open_connections(since=first_conn))
        raise ScriptError(f"{p}: the script exited while building its network (SystemExit {e.code})") from None
    except Exception as e:  # noqa: BLE001 - any failure of a user's script is reported with its file
        _close_connections(ext.open_connections(since=first_conn))
        raise ScriptError(f"{p}: {type(e).__name__}: {e}") from e
    release()
    conns = ext.open_connections(since=first_conn)
    if not state.populations:
        _close_connections(conns)
        raise ScriptError(f"{p}: the script built no populations")
    injectors = [q for q in state.populations if isinstance(q.celltype, SpikeInjector)]
    if injector is not None:
        chosen = [q for q in injectors if q.label == injector]
        if not chosen:
            _close_connections(conns)
            raise ScriptError(f"{p}: no SpikeInjector population labelled {injector!r} "
                              f"(SpikeInjector populations: {', '.join(repr(q.label) for q in injectors) or 'none'})")
        inj = chosen[0]
    elif len(injectors) == 1:
        inj = injectors[0]
    else:
        named = [q for q in injectors if q.label == "injector"]
        if len(named) != 1:
            _close_connections(conns)
            raise ScriptError(f"{p}: the host stack feeds one SpikeInjector population; the script has "
                              f"{len(injectors)} ({', '.join(repr(q.label) for q in injectors) or 'none'}) - "
                              f"label one 'injector' or pass injector=LABEL")
        inj = named[0]
    if not state.live_outputs:
        _close_connections(conns)
        raise ScriptError(f"{p}: the script activates no population for live output "
                          f"(sim.external_devices.activate_live_output_for(population)); the host stack "
                          f"sends the spikes of those populations to the robot")
    if abs(state.dt - 1.0) > 1e-12:
        _close_connections(conns)
        raise ScriptError(f"{p}: setup(timestep={state.dt}) - the host stack runs 1 ms ticks, the script "
                          f"must use timestep=1.0")
    outputs, first = [], 0
    for q in state.live_outputs:
        outputs.append((q, first))
        first += q.size
    return LoadedNetwork(p, inj, outputs, conns, ns)


def release() -> None:
    from .simulator import state

    state.hosted = False
    state.override_mode = None


def _close_connections(conns) -> None:
    """The live connections a script opened, closed with its network: left
    open, the next network the process loads binds them (bind_live), their
    callbacks and all, and is no longer reduced to the reference bank."""
    release()
    for conn in conns:
        conn.close()


# --------------------------------------------------------------------------- description

def _describe(net: LoadedNetwork) -> tuple[dict | None, str]:
    """(NetworkSpec fields, "") for the two-neuron topology, else (None, reason)."""
    from .simulator import state
    from .standardmodels import IF_curr_exp

    pops = state.populations
    if len(pops) != 2:
        return None, f"{len(pops)} populations (the two-neuron network has an injector and an output)"
    out = [q for q, _ in net.outputs]
    if len(out) != 1 or out[0] is net.injector:
        return None, f"{len(out)} live-output populations"
    o = out[0]
    if not isinstance(o.celltype, IF_curr_exp) or o.size != 1 or net.injector.size != 1:
        return None, "the output must be one IF_curr_exp neuron fed by one injector neuron"
    if len(state.projections) != 1:
        return None, f"{len(state.projections)} projections"
    prj = state.projections[0]
    if prj.pre is not net.injector or prj.post is not o or len(prj) != 1 or prj.receptor_type != "excitatory":
        return None, "the projection must be one excitatory connection injector -> output"
    cell = {k: float(np.asarray(o._parameters[k]).reshape(-1)[0]) for k in CELL_KEYS}
    eng = state.build()
    shift = int(o._group.shift[0]) if eng.mode == "fixed" else _fixed_shift(state)
    return {"cell": cell, "weight_nA": float(abs(prj._values["weight"][0])),
            "delay_ms": float(prj._values["delay"][0]), "dt_ms": float(state.dt), "weight_shift": shift}, ""


def _fixed_shift(state) -> int:
    from . import shifts as S

    prj = state.projections[0]
    wv = prj.synapse_type.parameter_space["weight"].base_value
    dv = prj.synapse_type.parameter_space["delay"].base_value
    st = S.projection_stats(prj._connector, wv, dv, prj.pre.size, prj.post.size, prj._post,
                            prj._values["weight"], prj._values["delay"])
    return S.shift_for(S.max_weight([st], 1.0))


def script_spec(path: str | os.PathLike, overrides=None) -> ScriptNetworkSpec:
    """The NetworkSpec a script describes (load_network(SCRIPT.py) ends here)."""
    net = load_script(path)
    try:
        fields, reason = _describe(net)
    finally:
        _close_network(net.connections)
    if fields is None:
        if overrides:
            raise ScriptError(f"{path}: --param overrides need the two-neuron network; this script has {reason}")
        return ScriptNetworkSpec(script=str(Path(path)), reducible=False, reason=reason)
    try:
        spec = ScriptNetworkSpec(**fields, script=str(Path(path)))
    except NetworkError as e:
        raise ScriptError(f"{path}: {e}") from None
    return spec.with_overrides(overrides) if overrides else spec


def _close_network(connections=()) -> None:
    sim = _sim()
    _close_connections(connections)
    sim.end()
    sim.setup(timestep=1.0)


# --------------------------------------------------------------------------- backend

class ScriptBackend:
    """snn.base.Backend running a network script on the replica (backend
    name "pynn-rtod")."""

    name = "pynn-rtod"

    def __init__(self, spec: NetworkSpec | None = None, mode: str = "fixed", script: str | None = None,
                 injector: str | None = None, injector_neurons=(0,), record: bool = True, reduce_pairs: bool = True):
        from .simulator import state

        if script is None:
            script = getattr(spec, "script", "") or None
        self._net = net = load_script(script, mode=mode, injector=injector)
        self.script = str(net.path)
        self.mode = state.mode
        try:
            if spec is not None and getattr(spec, "reducible", True):
                self._apply_spec(spec)
            self._neurons = np.asarray(list(injector_neurons), dtype=np.int64)
            if self._neurons.size == 0 or self._neurons.min() < 0 or self._neurons.max() >= net.injector.size:
                raise ScriptError(f"{self.script}: injector_neurons {list(injector_neurons)} outside population "
                                  f"{net.injector.label!r} (size {net.injector.size})")
            self._sonars = _sonars_of(net)
            self._engine = state.build()
            # its own connections only: another backend's open ones stay with their network
            state.bind_live(net.connections)
            state._notify_start(None, start_callbacks=False)  # the rig's encoder is the spike source
        except Exception:
            _close_network(net.connections)
            raise
        self._state = state
        # the simulator holds one network at a time (as a PyNN backend does):
        # this backend's is the one of this setup() until another is loaded
        self._network = state.setup_count
        self._inj_group = net.injector._group
        self._out_groups = {id(q._group): (q, first) for q, first in net.outputs}
        self.record = record
        self._times: list[int] = []
        self._v: list[float] = []
        self._g: list[float] = []
        self._spikes: list[int] = []
        self._inputs: list[int] = []
        first_out = net.outputs[0][0]._group
        if record and first_out.is_neuron:
            def probe(tick, v, g):
                self._times.append(tick)
                self._v.append(v)
                self._g.append(g)
            first_out.probe = probe
        # the two-neuron network (replicated per sonar) on the reference
        # arithmetic, with its bulk paths (pairs.py; reduce_pairs=False: the engine)
        self._bank = pair_bank(state, net, self._neurons.tolist(), self.mode, record) if reduce_pairs else None
        if self._bank is not None:
            bank = self._bank
            self.run_idle, self.first_spike, self.quiet = bank.run_idle, bank.first_spike, bank.quiet
            self.spikes_ahead = bank.spikes_ahead
            self.set_accelerator = bank.set_accelerator
        self._closed = False

    def _apply_spec(self, spec: NetworkSpec) -> None:
        """Put the spec's values (e.g. --param overrides) on the script's
        network; only for the two-neuron topology."""
        fields, reason = _describe(self._net)
        if fields is None:
            if isinstance(spec, ScriptNetworkSpec) and str(Path(spec.script)) == self.script:
                return
            raise ScriptError(f"{self.script}: cannot apply a two-neuron network description to it ({reason})")
        want = spec.as_dict()
        if want == fields:
            return
        if abs(want["dt_ms"] - 1.0) > 1e-12:
            raise ScriptError("the host stack runs 1 ms ticks (dt_ms must be 1.0)")
        out = self._net.outputs[0][0]
        prj = _sim().state.projections[0]
        out.set(**want["cell"])
        prj.set(weight=want["weight_nA"], delay=want["delay_ms"])
        if want["weight_shift"] != fields["weight_shift"]:
            out._forced_shifts[0] = int(want["weight_shift"])
            _sim().state.structure_changed()

    @property
    def injector(self):
        return self._net.injector

    @property
    def sonars(self) -> int:
        """How many sonars the network takes: the script's module-level
        `SONARS` (the network replicated per sensor, e.g. networks/tri_sonar.py:
        the host stack feeds injector neuron i with sonar i's rate code and
        output neuron i's spikes go to the robot as sonar i's), else 1."""
        return self._sonars

    @property
    def outputs(self) -> list:
        return [q for q, _ in self._net.outputs]

    def _holds_network(self) -> bool:
        """The simulator still holds this backend's network (no network
        script loaded in this process since it was built)."""
        return self._state.setup_count == self._network

    def _check_network(self) -> None:
        if not self._holds_network():
            raise ScriptError(f"{self.script}: another network was loaded in this process since this backend was "
                              f"built, and the replica's simulator holds one network at a time (as a PyNN "
                              f"backend does): close this backend before building another, or build it again")

    @property
    def reduced(self) -> bool:
        """The network runs on the reference arithmetic (pairs.py)."""
        return self._bank is not None

    @property
    def t_ms(self) -> int:
        return self._engine.tick if self._bank is None else self._bank.t_ms

    def inject(self) -> None:
        """One spike of the injector's neurons during the current tick."""
        if self._bank is not None:
            return self._bank.inject()
        self._check_network()
        t = self._engine.tick
        self._engine.inject(self._inj_group, self._neurons, t)
        self._inputs.append(t)

    def inject_neurons(self, neurons) -> None:
        """Spikes of the given injector neurons during the current tick."""
        if self._bank is not None:
            return self._bank.inject_neurons(neurons)
        self._check_network()
        t = self._engine.tick
        self._engine.inject(self._inj_group, np.asarray(neurons, dtype=np.int64), t)
        self._inputs.append(t)

    def step(self) -> list[int]:
        if self._bank is not None:
            return self._bank.step()
        self._check_network()
        t = self._engine.tick
        out = self._state.tick_once(late=False)
        ids: list[int] = []
        for g, idx in out:
            hit = self._out_groups.get(id(g))
            if hit is not None:
                first = hit[1]
                ids.extend(int(first + i) for i in np.unique(idx))
        if ids:
            self._spikes.extend([t] * len(ids))
        return ids

    def recording(self) -> Recording:
        if self._bank is not None:
            return self._bank.recording()
        return Recording(times_ms=np.asarray(self._times, dtype=np.int64), v=np.asarray(self._v, dtype=np.float64),
                         gsyn_exc=np.asarray(self._g, dtype=np.float64),
                         spikes_ms=np.asarray(self._spikes, dtype=np.int64),
                         input_spikes_ms=np.asarray(self._inputs, dtype=np.int64))

    def run_train(self, input_spike_ticks, duration_ms: int) -> Recording:
        from ..snn.reference import run_train_on

        return run_train_on(self, input_spike_ticks, duration_ms)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if not self._holds_network():
            _close_connections(self._net.connections)   # the simulator is another network's now: left to it
            return
        self._state._notify_stop()
        _close_network(self._net.connections)   # its live connections end with its network


def _sonars_of(net: LoadedNetwork) -> int:
    """A script's SONARS (default 1), checked against its injector."""
    n = net.namespace.get("SONARS", 1)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ScriptError(f"{net.path}: SONARS must be a whole number >= 1, got {n!r}")
    if n > 1 and net.injector.size != n:
        raise ScriptError(f"{net.path}: SONARS = {n} needs an injector population of {n} neurons (one per sonar), "
                          f"{net.injector.label!r} has {net.injector.size}")
    return n


def make_backend(spec: NetworkSpec | None = None, mode: str = "fixed", **options) -> ScriptBackend:
    """registry factory for "pynn-rtod"."""
    return ScriptBackend(spec, mode=mode, **options)


__all__ = ["ScriptBackend", "ScriptNetworkSpec", "ScriptError", "load_script", "script_spec", "release",
           "DEFAULT_SCRIPT", "make_backend"]
