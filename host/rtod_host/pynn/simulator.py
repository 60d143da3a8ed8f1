"""Simulator state of `rtod_host.pynn`: the clock, the network's populations
and projections, the engine built from them, and the live I/O hub (the
replica's stand-in for sPyNNaker's database handshake, EIEIO packets and
live packet gatherer).

Time: `tick` counts computed time steps; `t = tick * dt` (ms), as PyNN
expects. `run_until(t)` computes the ticks up to t, either as fast as
possible or - when a live connection is bound to the network, or
setup(realtime=True) - paced by the wall clock (one tick per dt of wall
time, the schedule of rtod_host.runtime.RealtimeRunner), as a board does.

Live input timing (spynnaker-if-curr-exp.md): a spike that reaches the
injector during tick T is written to slot T + delay of its targets. Spikes
sent from other threads while the simulation runs are collected at the top
of each tick and stamped with the tick during which they arrived (the
previous one); spikes sent between two run() calls arrive during the last
computed tick; the host stack's adapter (hosted.py) injects into the tick it
is about to compute.
"""
from __future__ import annotations

import collections
import threading
import warnings

import numpy as np
from pyNN import common

from . import engine as E

name = "rtod_host.pynn"
DEFAULT_POISSON_SEED = 0x52544F44  # "RTOD"


class ConfigurationError(ValueError):
    """A live-I/O or network set-up the replica cannot honour (bad label...)."""


class HandOver(BaseException):
    """Raised by run() while a network script is being loaded by the host
    stack (hosted mode): the script has built its network, the rig takes
    over from here. A BaseException so that a script's `except Exception`
    does not swallow it."""


class ID(int, common.IDMixin):
    def __init__(self, n):
        int.__init__(n)
        common.IDMixin.__init__(self)


class State(common.control.BaseState):

    def __init__(self):
        super().__init__()
        self.mpi_rank = 0
        self.num_processes = 1
        self.dt = 0.1
        self.min_delay = "auto"
        self.max_delay = "auto"
        self.mode = "fixed"
        self.realtime = None  # None: real time iff a live connection is bound
        self.hosted = False  # set while the host stack executes a network script (hosted.py)
        self.override_mode = None  # the host stack's --mode wins over the script's setup(mode=...)
        self._dispatcher = None
        self.poisson_seed = DEFAULT_POISSON_SEED
        self.setup_count = 0  # bumped by every setup(): which network a live connection was made in
        self.segment_counter = -1
        self.clear()

    # ---------------------------------------------------------------- network
    def clear(self) -> None:
        self.populations = []
        self.projections = []
        self.recorders = set()
        self.write_on_end = []
        self.live_outputs = []  # populations activated for live output, in order
        self.current_sources = []  # electrodes.* made since setup()
        self.poisson_controls = {}  # label -> population under live rate control
        self.id_counter = 0
        self.engine = None
        self._param_dirty = set()
        self._init_dirty = {}  # population -> initial values set since the last build
        self._structure_dirty = True
        self.inbox = collections.deque()
        self.rate_inbox = collections.deque()
        self.stop_requested = threading.Event()
        self.runner = None
        self.bound_connections = []
        self.notify_ports = set()
        self.segment_counter = -1
        self.reset()

    def reset(self) -> None:
        self.running = False
        self.t_start = 0
        self.segment_counter += 1
        self.inbox.clear()
        if self.engine is not None:
            self.engine.reset()
            for pop in self.populations:
                self._apply_initial(pop)

    @property
    def t(self) -> float:
        return self.tick * self.dt

    @property
    def tick(self) -> int:
        return self.engine.tick if self.engine is not None else 0

    def register_population(self, pop) -> None:
        self.populations.append(pop)
        self._param_dirty.add(pop)
        self._init_dirty[pop] = None  # all of them
        if self.engine is not None:
            self._add_group(pop)

    def unregister_population(self, pop) -> None:
        """Undo register_population (a Population whose construction failed)."""
        self.populations.remove(pop)
        self._param_dirty.discard(pop)
        self._init_dirty.pop(pop, None)
        for rec in list(self.recorders):
            if rec.population is pop:
                self.recorders.discard(rec)
        if self.engine is not None and pop._group in self.engine.groups:
            self.engine.groups.remove(pop._group)

    def register_projection(self, prj) -> None:
        self.projections.append(prj)
        self._structure_dirty = True

    def params_changed(self, pop) -> None:
        self._param_dirty.add(pop)

    def initial_changed(self, pop, variable: str) -> None:
        """initialize(): applied to the current state at the next build (only
        that variable), and kept for reset()."""
        names = self._init_dirty.get(pop, set())
        if names is not None:
            self._init_dirty[pop] = names | {variable}

    def structure_changed(self) -> None:
        self._structure_dirty = True

    def population_by_label(self, label: str):
        found = [p for p in self.populations if p.label == label]
        if not found:
            raise ConfigurationError(f"no population labelled {label!r} (labels: "
                                     f"{', '.join(repr(p.label) for p in self.populations) or 'none'})")
        if len(found) > 1:
            raise ConfigurationError(f"{len(found)} populations are labelled {label!r}; labels must be unique")
        return found[0]

    # ---------------------------------------------------------------- build
    def _add_group(self, pop) -> None:
        g = pop._make_group(self.engine)
        pop._group = g
        self.engine.groups.append(g)

    def _apply_initial(self, pop, only=None) -> None:
        g = pop._group
        if g is not None and g.is_neuron:
            iv = pop._initial_arrays()
            if only is not None:
                iv = {k: v for k, v in iv.items() if k in only}
            ie = iv.get("isyn_exc", iv.get("gsyn_exc"))
            ii = iv.get("isyn_inh", iv.get("gsyn_inh"))
            g.set_state(v=iv.get("v"), isyn_exc=ie, isyn_inh=ii, u=iv.get("u"))

    def build(self):
        """Bring the engine up to date with the network (called before each
        run and by the host stack's adapter)."""
        if self.engine is None:
            self.engine = E.Engine(self.dt, self.mode)
            for pop in self.populations:
                self._add_group(pop)
            for rec in self.recorders:
                rec._sync()
        eng = self.engine
        for pop in list(self._param_dirty):
            pop._push_parameters(eng.tick)
        self._param_dirty.clear()
        for pop, only in list(self._init_dirty.items()):
            self._apply_initial(pop, only)
        self._init_dirty.clear()
        if self._structure_dirty:
            from .projections import build_blocks
            for prj in self.projections:
                prj._sync_weights()
            eng.set_blocks(build_blocks(self))
            self._structure_dirty = False
        return eng

    # ---------------------------------------------------------------- running
    def _ticks_until(self, tstop: float) -> int:
        return max(0, int(round((tstop - self.t) / self.dt)))

    def run_until(self, tstop: float) -> None:
        self.run_ticks(self._ticks_until(tstop))

    def run(self, simtime: float) -> None:
        self.run_ticks(max(0, int(round(simtime / self.dt))))

    def run_ticks(self, n: int | None) -> None:
        """n ticks (None: until request_stop, real time only)."""
        if self.hosted:
            raise HandOver()
        self.build()
        self.running = True
        live = self.bind_live()
        realtime = self.realtime if self.realtime is not None else bool(live)
        if n is None and not realtime:
            raise ConfigurationError("run_forever() needs real-time mode (a live connection, or setup(realtime=True))")
        self.stop_requested.clear()
        self._notify_start(n)
        try:
            if realtime:
                self._run_realtime(n)
            else:
                self._dispatcher = None
                stop = self.stop_requested
                for _ in range(n):
                    self.tick_once(late=True)
                    if stop._flag:  # Event.is_set() without its call (a tick of a small network is a few us)
                        break
        finally:
            self._notify_stop()

    def tick_once(self, late: bool = True) -> list:
        """Drain live input, compute one tick, deliver live output."""
        eng = self.engine
        if self.inbox:
            stamp = max(eng.tick - 1, 0) if late else eng.tick
            self._drain_inbox(stamp)
        while self.rate_inbox:
            label, pairs = self.rate_inbox.popleft()
            self.poisson_controls[label]._group.set_rates(pairs)
        out = eng.step()
        if self.live_outputs and out:
            self._dispatch(out, eng.tick - 1)
        return out

    def _drain_inbox(self, stamp: int) -> None:
        eng = self.engine
        while self.inbox:
            label, ids = self.inbox.popleft()
            pop = self.population_by_label(label)
            eng.inject(pop._group, ids, stamp)

    def _run_realtime(self, n: int | None) -> None:
        from ..runtime import RealtimeRunner

        state = self

        class _Clock:
            @property
            def t_ms(self):
                return state.engine.tick

            def tick(self):
                state.tick_once(late=True)

        self._dispatcher = _Dispatcher()
        runner = RealtimeRunner(_Clock(), tick_ns=int(round(self.dt * 1e6)))
        self.runner = runner
        duration = None if n is None else n * self.dt / 1000.0
        try:
            if n == 0:
                return
            runner.run(duration_s=duration, stop_event=self.stop_requested)
        finally:
            self.runner = None
            self._dispatcher.close()
            self._dispatcher = None

    # ---------------------------------------------------------------- live I/O
    def bind_live(self, connections=None) -> list:
        """Check and bind every open live connection (or those given: a
        hosted script's own) to this network (the database handshake's
        role): send labels must be SpikeInjector populations, receive labels
        populations activated for live output."""
        from .external_devices import open_connections

        bound = []
        for conn in (open_connections() if connections is None else connections):
            if conn._bind(self):
                bound.append(conn)
        self.bound_connections = bound
        return bound

    def _notify_start(self, n, start_callbacks: bool = True) -> None:
        run_ms = None if n is None else n * self.dt
        for conn in self.bound_connections:
            conn._on_run_start(run_ms, self.dt, threaded=start_callbacks)

    def _notify_stop(self) -> None:
        for conn in self.bound_connections:
            conn._on_run_stop()

    def send(self, label: str, ids) -> None:
        """Queue live spikes (thread-safe); checked against the population now."""
        pop = self.population_by_label(label)
        from .standardmodels import SpikeInjector

        if not isinstance(pop.celltype, SpikeInjector):
            raise ConfigurationError(f"population {label!r} is not a SpikeInjector; live spikes can only be "
                                     f"sent to SpikeInjector populations")
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        bad = ids[(ids < 0) | (ids >= pop.size)]
        if bad.size:
            raise ValueError(f"neuron id {int(bad[0])} is outside population {label!r} (size {pop.size})")
        self.inbox.append((label, ids))

    def send_rates(self, label: str, pairs) -> None:
        """Queue live Poisson rate changes (thread-safe), applied at the next tick."""
        pop = self.poisson_controls.get(label)
        if pop is None:
            raise ConfigurationError(f"population {label!r} is not under add_poisson_live_rate_control")
        for i, r in pairs:
            if not 0 <= i < pop.size:
                raise ValueError(f"neuron id {i} is outside population {label!r} (size {pop.size})")
            if not (r >= 0 and np.isfinite(r)):
                raise ValueError(f"rate {r} for neuron {i} of {label!r} must be finite and >= 0")
        if self.engine is None or pop._group is None:
            # before the first run: a change of the population's parameter
            rates = np.array(np.broadcast_to(pop._parameters["rate"], (pop.size,)), dtype=np.float64)
            for i, r in pairs:
                rates[i] = r
            pop._check_and_store({"rate": rates})
            return
        self.rate_inbox.append((label, list(pairs)))

    def _dispatch(self, out, tick: int) -> None:
        by_group = {id(g): idx for g, idx in out}
        for pop in self.live_outputs:
            idx = by_group.get(id(pop._group))
            if idx is None:
                continue
            ids = [int(i) for i in np.unique(idx)]
            for conn in self.bound_connections:
                conn._deliver(pop.label, tick, ids, self._dispatcher)


class _Dispatcher:
    """Runs receive callbacks on their own thread in real-time mode, so a
    slow callback does not hold up the simulation's clock (on a board the
    callbacks run on the connection's listener thread)."""

    def __init__(self):
        import queue

        self.q = queue.Queue()
        self.thread = threading.Thread(target=self._loop, name="rtod-pynn-live-output", daemon=True)
        self.thread.start()

    def _loop(self):
        while True:
            item = self.q.get()
            if item is None:
                return
            fn, args = item
            try:
                fn(*args)
            except Exception as e:  # noqa: BLE001 - a user callback must not kill the dispatcher
                warnings.warn(f"live output callback {fn!r} raised {type(e).__name__}: {e}")

    def call(self, fn, *args) -> None:
        self.q.put((fn, args))

    def close(self) -> None:
        self.q.put(None)
        self.thread.join(timeout=10)


state = State()
