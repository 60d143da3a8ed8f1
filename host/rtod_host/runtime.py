"""The host stack and its two runners.

Tick semantics (one host tick T = 1 ms of SNN time; T counts from the
stack's start, 0, 1, 2 ...). Tick T is taken to happen at instant
`T ms` after the start of the run. During tick T the stack:

0. the link sends what is due at T (a CMD_HEARTBEAT every 100 ticks, or a
   SESSION_OPEN retry while its session is not open: RobotLink.service);
1. drains the link: the datagrams waiting in the transport now are
   processed (at most `max_datagrams_per_tick`, and no longer than
   `rx_budget_us`: a flood cannot stall the ticks, the rest waits in the
   socket; the RealtimeRunner also cuts the budget to the time left before
   the next tick is due, so a late tick catching up does almost no receive
   work and the heartbeats stay on their grid); each accepted TOF sets the
   injector's ToF (so a ToF that arrived before tick T is used by tick T)
   and is recorded as (T, tof);
2. `injector.tick(T)`: if it fires, `backend.inject()` (recorded as T); the
   spike acts on the neuron at T + delay (1 ms), see snn/base.py;
3. `backend.step()` computes tick T; every output spike is sent at once as
   one SPIKE datagram stamped T (recorded as (T, neuron)).

`LockstepRunner` calls ticks when a caller's clock says so (the emulator's
scheduler; no sleeping, no wall clock). `RealtimeRunner` paces the same ticks
to the wall clock: tick T is due at `start + T - T0` ms (absolute schedule,
so it never drifts; late ticks run back to back until caught up).
"""
from __future__ import annotations

import bisect
import contextlib
import json
import os
import signal
import threading
import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .encoder import Injector, SonarInjectors
from .link import OutputSpike, Received, RobotLink
from rtod_link.atomic import OutputWriter
from rtod_link.protocol import BRIDGE_STATUS_FIELDS, PAYLOAD_STRUCTS, ROMEO_STATUS_FIELDS, TOF_TYPES, MsgType

_TOF_SONAR = MsgType.TOF_SONAR
_TYPE_NAMES = {t: t.name for t in MsgType}   # MsgType.name without the enum's property on every message
from rtod_link.signals import stop_on_signals


class HostStack:
    """Link + injector + backend + the run's timelines."""

    def __init__(self, link: RobotLink, backend, injector: Injector | None = None,
                 max_datagrams_per_tick: int = 1000, send_spikes: bool = True, rx_budget_us: int | None = None):
        self.link = link
        self.backend = backend
        self.t_ms = 0  # next tick to run
        # a network replicated per sonar (its injector population has one
        # neuron per sonar: backend.sonars > 1) gets one rate code per sonar
        self.sonars = int(getattr(backend, "sonars", 1) or 1)
        if injector is None:
            injector = Injector(start_ms=self.t_ms) if self.sonars == 1 else SonarInjectors(self.sonars, self.t_ms)
        self.injector = injector
        self.max_datagrams_per_tick = max_datagrams_per_tick
        # receive work per tick, wall time (None: count only; the lockstep
        # emulator, whose results must not depend on the machine's speed)
        self.rx_budget_ns = None if rx_budget_us is None else int(rx_budget_us) * 1000
        self.send_spikes = send_spikes
        # the clock the receive budget is measured on (the runner's; a test's simulated one)
        self.rx_clock: Callable[[], int] = time.perf_counter_ns
        # timelines (ticks are host ticks, int ms)
        self.tof_t = array("q")
        self.tof_us = array("l")
        self.tof_seq = array("l")       # robot (bridge) UDP sequence number of each TOF
        self.tof_sonar = array("l")     # the sonar of each (TOF: 0; TOF_SONAR: its index)
        self.tof_unrouted = 0           # TOF_SONARs of a sonar the network has no input for (counted, dropped)
        self.inj_t = array("q")
        self.out_t = array("q")
        self.out_neuron = array("l")
        self.tlm: list[tuple[int, str, tuple]] = []  # (T, type name, values): telemetry, status, hello
        self.tlm_seq: list[int] = []    # their sequence numbers
        self.last_tof: int | None = None
        self.on_message: Callable | None = None  # optional hook(T, Received)
        # optional clock(T): called before tick T's link traffic (a lockstep
        # transport that stamps what it sends with the tick's time)
        self.clock: Callable[[int], None] | None = None

    # ---- one tick
    def tick(self, rx_budget_ns: int | None = None) -> list[int]:
        """One tick; `rx_budget_ns` overrides the receive budget for this
        tick only (the RealtimeRunner's share of the time left)."""
        T = self.t_ms
        if self.clock is not None:
            self.clock(T)
        self.link.service(T)
        budget = self.rx_budget_ns if rx_budget_ns is None else rx_budget_ns
        # the accepted messages as (type, seq, values, src): a Received only for a hook
        for m in self.link.receive(self.max_datagrams_per_tick, budget, clock=self.rx_clock):
            mtype, seq, values = m[0], m[1], m[2]
            if mtype in TOF_TYPES:
                tof = values[0]
                sonar = values[2] if mtype == _TOF_SONAR else 0   # Received.sonar
                if sonar >= self.sonars:
                    self.tof_unrouted += 1
                else:
                    if self.sonars == 1:
                        self.injector.set_tof(tof)
                    else:
                        self.injector.set_tof(tof, sonar)
                    self.last_tof = tof
                    self.tof_t.append(T)
                    self.tof_us.append(tof)
                    self.tof_seq.append(seq)
                    self.tof_sonar.append(sonar if mtype == _TOF_SONAR else -1)
            else:
                self.tlm.append((T, _TYPE_NAMES[mtype], values))
                self.tlm_seq.append(seq)
            if self.on_message is not None:
                self.on_message(T, Received(*m))
        if self.injector.tick(T):
            if self.sonars == 1:
                self.backend.inject()
            else:
                self.backend.inject_neurons(self.injector.fired)
            self.inj_t.append(T)
        spikes = self.backend.step()
        for n in spikes:
            if self.send_spikes:
                self.link.send_spike(T, n)
            self.out_t.append(T)
            self.out_neuron.append(int(n))
        self.t_ms = T + 1
        return list(spikes)

    def run_idle(self, n: int) -> int:
        """Run up to n ticks in which nothing arrives and the injector does
        not fire (the caller knows: nothing in the transport, n ticks before
        injector.next_spike_ms()), as n calls of tick() would, but in one
        backend call where the backend has `run_idle`. Never runs into the
        link's next send (link.next_due_ms(): the caller stops there and
        runs that tick with tick()). Stops after the first tick with output
        spikes (sent as tick() sends them). Returns the number of ticks run."""
        T0 = self.t_ms
        n = min(n, self.link.next_due_ms() - T0)
        if n <= 0:
            return 0
        fn = getattr(self.backend, "run_idle", None)
        if fn is None:
            for i in range(n):
                if self.tick():
                    return i + 1
            return n
        hit = fn(n)
        ran = n if hit is None else hit[0] + 1
        self.injector.passed(T0 + ran - 1)
        self.t_ms = T0 + ran
        if hit is not None:
            self._sent_in_bulk(T0 + hit[0], hit[1])
        return ran

    @property
    def runs_injections(self) -> bool:
        """The backend runs ticks with the injector's spikes in one call
        (run_idle(n, inject=...), first_spike: the reference backend):
        run_scheduled and next_output_ms are available."""
        return callable(getattr(self.backend, "first_spike", None))

    def _schedule(self):
        """The injector's next spikes as tick offsets from now: (first,
        period), or one such per sonar (SonarInjectors)."""
        return self.injector.schedule(self.t_ms)

    def run_scheduled(self, n: int, through_sends: bool = False) -> int:
        """As run_idle, but across the injector's spikes: up to n ticks in
        which nothing arrives, the injector firing on its schedule (its ToF
        cannot change without an arrival), in one backend call
        (runs_injections). Stops before the link's next send and after the
        first tick with output spikes (sent as tick() sends them). With
        through_sends (a caller that need not stop at a send) it runs all n
        ticks, the link sending at their ticks as tick() would: its
        heartbeats, and the output spikes, each tick's after its heartbeat;
        one backend call per spike, in this call. Returns the number of
        ticks run."""
        T0 = self.t_ms
        link = self.link
        if not through_sends:
            n = min(n, link.next_due_ms() - T0)
        if n <= 0:
            return 0
        end = T0 + n
        backend, injector, inj_t = self.backend, self.injector, self.inj_t
        T = T0
        while True:
            hit = backend.run_idle(end - T, inject=self._schedule())
            if hit is None:
                last = end - 1
            else:
                last = T + hit[0]
            inj_t.extend(injector.fire_through(last))
            self.t_ms = T = last + 1
            if through_sends:
                while link.next_due_ms() <= last:   # its heartbeats (or SESSION_OPEN retries) in order
                    due = link.next_due_ms()
                    if self.clock is not None:
                        self.clock(due)
                    link.service(due)
            if hit is None:
                return T - T0
            self._sent_in_bulk(last, hit[1])
            if not through_sends or T >= end:
                return T - T0

    def next_output_ms(self, limit_ms: int) -> int | None:
        """The first tick before limit_ms at which the backend spikes when
        nothing arrives (the injector on its schedule), or None; nothing
        changes (runs_injections)."""
        n = limit_ms - self.t_ms
        if n <= 0:
            return None
        hit = self.backend.first_spike(n, inject=self._schedule())
        return None if hit is None else self.t_ms + hit

    def outputs_ahead(self, limit_ms: int, max_n: int) -> list[int] | None:
        """The first max_n ticks before limit_ms at which the backend spikes
        when nothing arrives (the injector on its schedule; next_output_ms
        continued past each spike), or None when the backend cannot tell
        (no spikes_ahead). With several sonars one entry per spike, an
        OutputSpike (its tick, and the neuron). Nothing changes."""
        fn = getattr(self.backend, "spikes_ahead", None)
        n = limit_ms - self.t_ms
        if fn is None:
            return None
        if n <= 0:
            return []
        hits = fn(n, self._schedule(), max_n)
        if hits is None or self.sonars == 1:
            return None if hits is None else [self.t_ms + h for h in hits]
        return [OutputSpike(self.t_ms + h, j) for h, j in hits]

    def _sent_in_bulk(self, T: int, neurons) -> None:
        """The output spikes of tick T, the last of a bulk run, sent as tick() sends them."""
        if self.clock is not None:
            self.clock(T)
        # the link's time at T, as tick() has it (a bulk run stops before the
        # link's next send, so nothing is due: its peer-silence count is the tick's)
        self.link.service(T)
        for nid in neurons:
            if self.send_spikes:
                self.link.send_spike(T, nid)
            self.out_t.append(T)
            self.out_neuron.append(int(nid))

    def adopt_followed(self, r: dict, neurons) -> None:
        """The stack after its ticks from t_ms up to r["tick"] ran in the
        lockstep emulator's kernel (HostBeats.follow + track,
        emu/kernel/host_beats.h; `r` its host_report(); tools/rtod_tools/cosim.py
        `_adopt_host`) instead of here: the link's state
        (RobotLink.adopt_followed), the injectors' (Injector.adopt_followed),
        the reference neurons' (`neurons`: the ReferenceBackend or
        ReferenceBank the backend runs, adopt_followed), and the timelines
        those ticks append to (ToFs, telemetry, injections, output spikes),
        exactly as tick() / run_scheduled() would have left them: the kernel
        runs the same ticks (a reference backend on its native tick loop,
        an open untagged session, no message hook)."""
        T0, T1 = self.t_ms, r["tick"]
        self.link.adopt_followed(r)
        _extend(self.tof_t, r["tof_t"])
        _extend(self.tof_us, r["tof_us"])
        _extend(self.tof_seq, r["tof_seq"])
        _extend(self.tof_sonar, r["tof_sonar"])
        self.tof_unrouted += r["unrouted"]
        if r["last_tof"] >= 0:
            self.last_tof = r["last_tof"]
        payload, off = r["tlm_payload"], 0
        tlm = self.tlm
        for T, code in zip(array("q", r["tlm_t"]), r["tlm_type"]):
            st = PAYLOAD_STRUCTS[code]
            tlm.append((T, _TYPE_NAMES[code], st.unpack_from(payload, off)))
            off += st.size
        self.tlm_seq.extend(array("q", r["tlm_seq"]))
        inj = [array("q", b) for b in r["inj"]]   # per sonar its firing ticks
        # one stamp per tick with any firing (tick() is True once per tick)
        inj_t = inj[0] if len(inj) == 1 else array("q", np.unique(np.concatenate(
            [np.frombuffer(b, dtype=np.int64) for b in r["inj"]])).tobytes())
        self.inj_t.extend(inj_t)
        out_t, out_n = array("q", r["out_t"]), array("q", r["out_n"])
        self.out_t.extend(out_t)
        _extend(self.out_neuron, r["out_n"])
        prev = T1 - 1 if T1 > T0 else None
        ran = [(last, len(f), None if tof < 0 else tof) for last, f, tof in zip(r["inj_last"], inj, r["sonar_tof"])]
        if self.sonars == 1:
            self.injector.adopt_followed(*ran[0], prev)
        else:
            L = r["last_rx_tick"]   # the last tick() run (a receipt's): its `fired`
            fired = None if L < 0 else [j for j, f in enumerate(inj) if _has(f, L)]
            self.injector.adopt_followed(ran, fired, prev)
        if self.sonars == 1:
            neurons.adopt_followed(r["states"][0], r["rings"][0], T0, r["rec_v"], r["rec_g"], out_t, inj_t)
        else:
            neurons.adopt_followed(r["states"], list(r["rings"]), T0, r["rec_v"], r["rec_g"],
                                   list(zip(out_t, out_n)), inj_t, inj[0])
        self.t_ms = T1

    # ---- reporting
    def summary(self) -> dict:
        c = self.link.counters()
        return {
            "ticks": self.t_ms,
            "tof_received": len(self.tof_t),
            **({"sonars": self.sonars, "tof_unrouted": self.tof_unrouted} if self.sonars > 1 else {}),
            "last_tof_us": self.last_tof,
            "injected": len(self.inj_t),
            "output_spikes": len(self.out_t),
            "first_output_ms": int(self.out_t[0]) if self.out_t else None,
            "last_output_ms": int(self.out_t[-1]) if self.out_t else None,
            "isi_ticks": self.injector.isi_ticks,
            "backend": getattr(self.backend, "name", type(self.backend).__name__),
            "robot": f"{self.link.robot[0]}:{self.link.robot[1]}",
            "bridge_status": _named(BRIDGE_STATUS_FIELDS, self.link.last_bridge_status),
            "romeo_status": _named(ROMEO_STATUS_FIELDS, self.link.last_romeo_status),
            "session": {"open": self.link.session_open, "nonce": f"{self.link.session:016x}",
                        "authenticated": self.link.key is not None},
            "hello": list(self.link.last_hello) if self.link.last_hello else None,
            "link": c,
        }

    def timelines(self) -> dict[str, np.ndarray]:
        d = {
            "tof_rx_t_ms": np.asarray(self.tof_t, dtype=np.int64),
            "tof_rx_us": np.asarray(self.tof_us, dtype=np.int64),
            "injected_t_ms": np.asarray(self.inj_t, dtype=np.int64),
            "output_t_ms": np.asarray(self.out_t, dtype=np.int64),
            "output_neuron": np.asarray(self.out_neuron, dtype=np.int64),
        }
        try:
            rec = self.backend.recording()
        except Exception:  # noqa: BLE001 - a backend without recording still saves timelines
            rec = None
        if rec is not None:
            for name in ("times_ms", "v", "gsyn_exc", "spikes_ms", "input_spikes_ms"):
                v = getattr(rec, name, None)
                if v is not None:
                    d[f"rec_{name}"] = np.asarray(v)
        return d

    def save(self, out_dir: str | os.PathLike, extra: dict | None = None,
             writer: "OutputWriter | None" = None) -> dict[str, str]:
        """Write timelines.npz, the host trace (host_events.tsv,
        host_trace.asc) and summary.json into out_dir, each complete or not
        at all (rtod_link.atomic; `writer` records which are done); returns
        the paths."""
        from rtod_link.trace import from_host

        w = writer if writer is not None else OutputWriter()
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        summary = self.summary()
        if extra:
            summary.update(extra)
        summary["telemetry"] = [[t, name, list(v)] for t, name, v in self.tlm]
        paths = {"timelines": out / "timelines.npz", "events": out / "host_events.tsv",
                 "trace": out / "host_trace.asc", "summary": out / "summary.json"}
        with w.file("host_timelines", paths["timelines"]) as tmp:
            np.savez_compressed(tmp, **self.timelines())
        tr = from_host(self)
        with w.file("host_events", paths["events"]) as tmp:
            tr.write_tsv(tmp)
        with w.file("host_trace", paths["trace"]) as tmp:
            tr.write_can(tmp)
        with w.file("host_summary", paths["summary"]) as tmp:
            tmp.write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
        return {k: str(v) for k, v in paths.items()}

    def close(self) -> None:
        try:
            self.backend.close()
        finally:
            self.link.close()


def _has(ticks: array, T: int) -> bool:
    """T among the ascending ticks."""
    i = bisect.bisect_left(ticks, T)
    return i < len(ticks) and ticks[i] == T


def _extend(arr: array, raw: bytes) -> None:
    """arr extended by int64 values given as their raw bytes (machine order)."""
    if arr.itemsize == 8:
        arr.frombytes(raw)
    else:
        arr.extend(array("q", raw))


def _named(names: tuple, values: tuple | None) -> dict | None:
    return dict(zip(names, values)) if values else None


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


class LockstepRunner:
    """Ticks the stack by a caller's clock: `advance_to(t)` runs every tick
    T < t that has not run yet. No sleeping, no wall clock."""

    def __init__(self, stack: HostStack):
        self.stack = stack

    @property
    def t_ms(self) -> int:
        return self.stack.t_ms

    def advance_to(self, t_ms: int) -> list[tuple[int, int]]:
        """Run ticks up to t_ms (exclusive); returns the (T, neuron) output
        spikes of those ticks."""
        out: list[tuple[int, int]] = []
        stack = self.stack
        while stack.t_ms < t_ms:
            T = stack.t_ms
            out.extend((T, n) for n in stack.tick())
        return out

    def run_ticks(self, n: int) -> list[tuple[int, int]]:
        return self.advance_to(self.stack.t_ms + n)


@dataclass
class RunStats:
    ticks: int = 0
    wall_s: float = 0.0
    lateness_p50_us: float | None = None
    lateness_p99_us: float | None = None
    lateness_max_us: float | None = None
    late_ticks: int = 0  # ticks that started >= 1 tick after they were due
    stopped_by: str = ""  # duration | stop_event | interrupt (SIGINT) | terminate (SIGTERM) | error
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("ticks", "wall_s", "lateness_p50_us", "lateness_p99_us",
                                          "lateness_max_us", "late_ticks", "stopped_by")}
        d.update(self.extra)
        return d


def lateness_stats(lateness_ns, tick_ns: int = 1_000_000) -> dict:
    a = np.asarray(lateness_ns, dtype=np.int64)
    if a.size == 0:
        return {"lateness_p50_us": None, "lateness_p99_us": None, "lateness_max_us": None, "late_ticks": 0}
    return {
        "lateness_p50_us": round(float(np.percentile(a, 50)) / 1000.0, 1),
        "lateness_p99_us": round(float(np.percentile(a, 99)) / 1000.0, 1),
        "lateness_max_us": round(float(a.max()) / 1000.0, 1),
        "late_ticks": int((a >= tick_ns).sum()),
    }


class RealtimeRunner:
    """Paces the stack's 1 ms ticks to the wall clock.

    Tick T is due at `start_ns + (T - T0) * tick_ns` (T0 = the stack's tick
    when run() starts). Lateness of a tick = the clock when it starts minus
    when it was due (>= 0). When late, ticks run back to back until the
    schedule is caught up; the schedule itself never moves, so there is no
    drift. Between ticks the runner sleeps (`time.sleep`) until
    `spin_ns` before the next due time, then busy-waits the rest (spin_ns=0:
    no busy-waiting, lowest CPU use).

    Stops on: the duration (a number of ticks), `stop_event.set()`, `stop()`
    from another thread, SIGINT or SIGTERM (`stop_on_signals`: a handler that
    just sets the stop flag is installed while running when called from the
    main thread, so a tick is never cut in half) or KeyboardInterrupt.
    """

    # what a tick needs besides receiving (injector, backend step, spikes out):
    # kept free of receive work in the time left before the next tick is due
    TICK_RESERVE_NS = 250_000

    def __init__(self, stack: HostStack, tick_ns: int = 1_000_000, spin_ns: int = 0,
                 clock: Callable[[], int] = time.perf_counter_ns, sleep: Callable[[float], None] = time.sleep):
        self.stack = stack
        self.sleep = sleep
        self.tick_ns = int(tick_ns)
        self.spin_ns = int(spin_ns)
        self.clock = clock
        self.lateness_ns = array("q")
        self._stop = threading.Event()
        self.stats: RunStats | None = None
        self.start_ns: int | None = None  # clock() when run() started; tick start_tick was due then
        self.start_tick = 0

    def stop(self) -> None:
        self._stop.set()

    def run(self, duration_s: float | None = None, stop_event: threading.Event | None = None,
            status: Callable[[HostStack, "RealtimeRunner"], None] | None = None,
            status_every_s: float | None = None, handle_sigint: bool = True) -> RunStats:
        stack = self.stack
        clock = self.clock
        tick_ns = self.tick_ns
        n_ticks = None if not duration_s else max(0, int(round(duration_s * 1e9 / tick_ns)))
        t0 = stack.t_ms
        stop_flag = self._stop
        stop_flag.clear()
        stopped_by = "duration"

        self._signal: int | None = None

        def _on_signal(signum):
            self._signal = signum
            stop_flag.set()

        status_ns = int(status_every_s * 1e9) if (status and status_every_s) else None
        start = clock()
        self.start_ns, self.start_tick = start, t0
        next_status = start + status_ns if status_ns else None
        lat = self.lateness_ns
        guard = stop_on_signals(_on_signal) if handle_sigint else contextlib.nullcontext()
        try:
            guard.__enter__()   # left in the finally below
            while True:
                if n_ticks is not None and stack.t_ms - t0 >= n_ticks:
                    stopped_by = "duration"
                    break
                if stop_flag.is_set() or (stop_event is not None and stop_event.is_set()):
                    stopped_by = ("stop_event" if self._signal is None else
                                  "interrupt" if self._signal == signal.SIGINT else "terminate")
                    break
                due = start + (stack.t_ms - t0) * tick_ns
                now = clock()
                wait = due - now
                if wait > 0:
                    sleep_ns = wait - self.spin_ns
                    if sleep_ns > 0:
                        self.sleep(sleep_ns / 1e9)
                    while clock() < due:
                        pass
                    continue  # re-check stop conditions after sleeping
                lat.append(-wait)
                budget = getattr(stack, "rx_budget_ns", None)
                if budget is None:
                    stack.tick()
                else:
                    # all receive work, catch-up included, within the time left:
                    # a late tick gets the minimum (a few datagrams) and the
                    # schedule catches up, whatever arrives
                    stack.tick(max(0, min(budget, due + tick_ns - now - self.TICK_RESERVE_NS)))
                if next_status is not None and now >= next_status:
                    status(stack, self)
                    next_status += status_ns
        except KeyboardInterrupt:
            stopped_by = "interrupt"
        finally:
            guard.__exit__(None, None, None)
        wall = (clock() - start) / 1e9
        ls = lateness_stats(lat, tick_ns)
        self.stats = RunStats(ticks=stack.t_ms - t0, wall_s=round(wall, 3), stopped_by=stopped_by, **ls)
        return self.stats

    def tick_started_ns(self, T: int) -> int | None:
        """Clock reading when tick T (of the last run) started, if it ran."""
        i = T - self.start_tick
        if self.start_ns is None or not 0 <= i < len(self.lateness_ns):
            return None
        return self.start_ns + i * self.tick_ns + self.lateness_ns[i]

    def lateness_so_far(self) -> dict:
        return lateness_stats(self.lateness_ns[-10000:], self.tick_ns)
