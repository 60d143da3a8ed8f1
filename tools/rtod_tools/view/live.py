"""Live view of a running run (`rtod emu|host --view [--web]`).

Off the tick path: the run only appends to its own timelines, as it does
without a view (the trace's record list, the HostStack's arrays). Those
append-only timelines are the queue: a daemon thread reads what is new
behind a cursor every PERIOD_S and logs it to the viewer, so the tick path
gains no work at all (not even a queue put), and a slow viewer delays only
the thread. Two timelines: rig_time (the run's clock) and wall_time.
"""
from __future__ import annotations

import struct
import threading
import time
import urllib.parse

import numpy as np

from .desktop import free_port, has_display
from .live_args import check_args  # the commands' options live in view/live_args.py
from .record import ARENA_RGB, TIMELINE, new_recording

PERIOD_S = 0.1
WALL = "wall_time"


class ViewError(Exception):
    """The viewer could not be opened (one line for the user)."""


class LiveView:
    """A viewer (spawned native window, or with `web` the web viewer served
    on 127.0.0.1: `url`) fed by a thread from a run's timelines."""

    def __init__(self, name: str, web: bool = False, web_port: int = 0):
        import rerun as rr

        from .blueprint import blueprint

        self.rec = new_recording(name)
        self.url: str | None = None
        if web:
            relay = self.rec.serve_relay(bind_ip="127.0.0.1", grpc_port=free_port(), default_blueprint=blueprint())
            port = web_port or free_port()
            rr.serve_web_viewer(bind_ip="127.0.0.1", web_port=port, open_browser=False, connect_to=relay)
            self.url = f"http://127.0.0.1:{port}/?url={urllib.parse.quote(relay, safe=':/')}"
        else:
            if not has_display():
                raise ViewError("no display for the viewer window (DISPLAY is not set): use --view --web")
            self.rec.spawn(default_blueprint=blueprint())
        self._sources: list = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="rtod-live-view", daemon=True)
        self.logged = 0

    # ---- what to follow
    def follow_trace(self, trace, world=None, arena=None) -> None:
        """A robot's event trace (rig time in ns); `world`: its world model,
        whose pose is read at each poll; `arena`: drawn once."""
        import rerun as rr

        if arena is not None and arena.boxes:
            strips = [b.corners() + [b.corners()[0]] for b in arena.boxes]
            self.rec.log("world/arena", rr.LineStrips2D(strips, labels=[b.name for b in arena.boxes],
                                                        colors=[ARENA_RGB] * len(strips), radii=0.01), static=True)
        self._sources.append(_TraceSource(trace, world))

    def follow_host(self, stack) -> None:
        """A HostStack's timelines (host ticks: ms of its clock)."""
        self._sources.append(_HostSource(stack))

    # ---- running
    def start(self) -> "LiveView":
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        self._poll()   # the tail
        self.rec.flush()

    def _loop(self) -> None:
        while not self._stop.wait(PERIOD_S):
            self._poll()

    def _poll(self) -> None:
        wall = time.time_ns()
        for s in self._sources:
            self.logged += s.poll(self.rec, wall)


def _send(rec, entity: str, t_ns, wall_ns: int, columns) -> None:
    import rerun as rr

    t = np.asarray(t_ns, dtype=np.int64)
    rec.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=t.astype("timedelta64[ns]")),
                                      rr.TimeColumn(WALL, timestamp=np.full(len(t), wall_ns).astype("datetime64[ns]"))],
                     columns=columns)


def _scalars(rec, entity, t_ns, wall_ns, values) -> int:
    import rerun as rr

    if not len(t_ns):
        return 0
    _send(rec, entity, t_ns, wall_ns, rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))
    return len(t_ns)


class _TraceSource:
    def __init__(self, trace, world):
        self.trace, self.world, self.n = trace, world, 0

    def poll(self, rec, wall_ns: int) -> int:
        import rerun as rr

        from rtod_emu.models.motors import MOTOR_CODES
        from rtod_link.protocol import MsgType
        from rtod_link.trace import Kind

        recs = self.trace.records
        new = recs[self.n:len(recs)]
        self.n += len(new)
        by: dict[int, list] = {}
        for t, k, d in new:
            by.setdefault(k, []).append((t, d))
        n = 0
        g = lambda k: by.get(k, [])   # noqa: E731
        n += _scalars(rec, "tof/echo_us", [t for t, _ in g(Kind.SENSOR)], wall_ns,
                      [struct.unpack_from("<I", d)[0] for _, d in g(Kind.SENSOR)])
        tof = [(t, struct.unpack_from("<H", d, 3)[0]) for t, d in g(Kind.UDP_UP)
               if d and d[0] == MsgType.TOF and len(d) >= 5]
        n += _scalars(rec, "tof/sent_us", [a for a, _ in tof], wall_ns, [b for _, b in tof])
        n += _scalars(rec, "spikes/input", [t for t, _ in g(Kind.HOST_INJECT)], wall_ns, np.zeros(len(g(Kind.HOST_INJECT))))
        n += _scalars(rec, "spikes/output", [t for t, _ in g(Kind.HOST_SPIKE)], wall_ns,
                      [float(d[4]) if len(d) > 4 else 0.0 for _, d in g(Kind.HOST_SPIKE)])
        n += _scalars(rec, "spike_line/pulses", [t for t, _ in g(Kind.SPIKE_PULSE)], wall_ns,
                      [struct.unpack_from("<I", d)[0] / 1e3 for _, d in g(Kind.SPIKE_PULSE)])
        motor = g(Kind.MOTOR)
        if motor:
            names = {v: k for k, v in MOTOR_CODES.items()}
            _send(rec, "motors/state", [t for t, _ in motor], wall_ns,
                  rr.StateChange.columns(state=[names.get(d[0], "other") for _, d in motor]))
            n += len(motor)
            stops = [t for t, d in motor if d[0] == MOTOR_CODES["stopped"]]
            n += _scalars(rec, "failsafe/stops", stops, wall_ns, np.ones(len(stops)))
        if self.world is not None and new:
            x, y, h = tuple(self.world.pose)[:3]
            t = max(r[0] for r in new)
            _send(rec, "world/robot", [t], wall_ns, rr.Points2D.columns(positions=[[x, y]]))
            _send(rec, "world/robot/heading", [t], wall_ns,
                  rr.Arrows2D.columns(origins=[[x, y]], vectors=[[0.12 * np.cos(h), 0.12 * np.sin(h)]]))
            n += 1
        return n


class _HostSource:
    """A HostStack's arrays; its tick T is at T ms on rig_time."""

    def __init__(self, stack):
        self.stack = stack
        self.cur = {"tof": 0, "inj": 0, "out": 0}

    def _take(self, key: str, *arrays):
        n = len(arrays[0])
        a = self.cur[key]
        self.cur[key] = n
        return [np.asarray(arr[a:n], dtype=np.int64) for arr in arrays]

    def poll(self, rec, wall_ns: int) -> int:
        s = self.stack
        tof_t, tof_us = self._take("tof", s.tof_t, s.tof_us)
        (inj,) = self._take("inj", s.inj_t)
        out_t, out_n = self._take("out", s.out_t, s.out_neuron)
        ms = 1_000_000
        return (_scalars(rec, "tof/received_us", tof_t * ms, wall_ns, tof_us)
                + _scalars(rec, "spikes/input", inj * ms, wall_ns, np.zeros(len(inj)))
                + _scalars(rec, "spikes/output", out_t * ms, wall_ns, out_n))


def open_from_args(args, name: str, prog: str):
    """The LiveView that --view asks for (None without it); ViewError with
    the one line to print when it cannot be opened."""
    import sys

    err = check_args(args)
    if err:
        raise ViewError(err)
    if not args.view:
        return None
    v = LiveView(name, web=args.web)
    if v.url:
        print(f"{prog}: live view at {v.url}", file=sys.stderr, flush=True)
    return v
