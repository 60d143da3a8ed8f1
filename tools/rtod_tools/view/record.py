"""A finished rig run as a Rerun recording (entity paths: docs/view.md).

Built after the run from what the run already keeps -- the event trace
(`rig.trace`), the host's timelines (`rig.host`), the sampled path
(`rig.path_xy`), the decisions and the summary -- so recording costs the run
nothing on its tick path. Time is the rig's virtual time, the `rig_time`
timeline, in nanoseconds from the robot's start.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

TIMELINE = "rig_time"
APPLICATION_ID = "rtod"
RATE_WINDOW_NS = 1_000_000_000    # spike rates: spikes in the last second ...
RATE_STEP_NS = 100_000_000        # ... every 100 ms
ARENA_RGB = (122, 90, 42)         # walls and boxes (cardboard)
MOVING_M = 0.0005                 # a path step longer than this is the robot driving (its heading)


@dataclass
class RunData:
    """What a recording is made of: plain data taken from a finished run
    (a LockstepRig, or a replay's rig without an arena)."""
    name: str
    end_ns: int
    records: list                      # the event trace: (t_ns, kind, data)
    arena_boxes: list = field(default_factory=list)   # world Box objects (walls and boxes)
    path_xy: list = field(default_factory=list)       # (x, y) m, sample k at (k + 1) * path_every_ns
    path_every_ns: int = 0
    start_heading: float | None = None                # rad, the scenario's
    final_pose: tuple | None = None                   # (x m, y m, heading rad), the world's at end_ns
    sensor: dict = field(default_factory=dict)        # the scenario's [sensor] table
    sensor_offset_m: float = 0.0
    host_timelines: dict = field(default_factory=dict)   # HostStack.timelines()
    telemetry: list = field(default_factory=list)     # HostStack.tlm: (tick ms, type name, values)
    decisions: list = field(default_factory=list)     # rtod_emu.decisions.Decision
    losses: dict = field(default_factory=dict)        # summary["losses"]
    console: dict = field(default_factory=dict)       # board name -> [(t_ns, text)]
    divergence: dict | None = None                    # a replay's first divergence (replay.diff), its words in "text"


class ConsoleLog:
    """A board's console as timestamped text lines, fed as a LockstepRig's
    console_sink (the HUZZAH32's USB console). A line takes the rig time at
    which the kernel handed over its last byte (`clock`: the rig's t_ns);
    capturing it leaves the run's trace byte-identical."""

    def __init__(self, board: str = "huzzah32", clock=lambda: 0):
        self.board, self.clock = board, clock
        self.lines: list[tuple[int, str]] = []
        self._buf = b""

    def feed(self, data: bytes) -> None:
        self._buf += bytes(data)
        *done, self._buf = self._buf.split(b"\n")
        t = int(self.clock())
        self.lines += [(t, ln.rstrip(b"\r").decode("utf-8", "replace")) for ln in done]

    def as_dict(self) -> dict:
        tail = [(int(self.clock()), self._buf.decode("utf-8", "replace"))] if self._buf.strip() else []
        return {self.board: self.lines + tail}


def from_rig(rig, summary: dict | None = None, console: "ConsoleLog | dict | None" = None) -> RunData:
    """The RunData of a LockstepRig after its run (`summary`: rig.summary(),
    computed when not given)."""
    from rtod_emu.robot import PATH_EVERY_NS

    s = summary if summary is not None else rig.summary()
    robot = rig.robot
    world = robot.world
    scn = rig.scn
    try:
        decisions = list(rig.decisions())
    except Exception:   # noqa: BLE001 - a rig without the Romeo's observations: the trace's DECISION records
        decisions = []
    r = scn.data.get("robot", {})
    return RunData(
        name=scn.name, end_ns=int(rig.t_ns), records=list(rig.trace.records),
        arena_boxes=list(robot.arena.boxes) if world is not None else [],
        path_xy=list(rig.path_xy), path_every_ns=PATH_EVERY_NS if rig.path_xy else 0,
        start_heading=math.radians(float(r["heading_deg"])) if "heading_deg" in r else None,
        final_pose=tuple(float(v) for v in tuple(world.pose)[:3]) if world is not None else None,
        sensor=dict(scn.data.get("sensor", {})), sensor_offset_m=float(r.get("sensor_offset_m", 0.0)),
        host_timelines=rig.host.timelines(), telemetry=list(rig.host.tlm), decisions=decisions,
        losses=dict(s.get("losses", {})),
        console=console.as_dict() if isinstance(console, ConsoleLog) else dict(console or {}),
    )


def from_replay(run, result=None) -> RunData:
    """The RunData of a replay (replay.replayer.ReplayRun: the replayed
    robot's trace, no arena) and, when it was compared (a ReplayResult),
    its first divergence."""
    d = None
    if result is not None and result.diff.first is not None:
        d = dict(result.diff.first, text=result.diff.describe_first(), labels=list(result.diff.labels))
    s = run.summary
    return RunData(name=str(s.get("scenario") or "replay"), end_ns=int(round(float(s.get("sim_time_s", 0)) * 1e9)),
                   records=list(run.trace.records), divergence=d)


# ------------------------------------------------------------------ helpers
def _td(t_ns) -> np.ndarray:
    return np.asarray(t_ns, dtype=np.int64).astype("timedelta64[ns]")


def _columns(rec, entity: str, t_ns, columns) -> None:
    import rerun as rr

    rec.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=_td(t_ns))], columns=columns)


def _scalars(rec, entity: str, t_ns, values) -> None:
    import rerun as rr

    if len(t_ns):
        _columns(rec, entity, t_ns, rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))


def path_times_ns(n: int, every_ns: int) -> np.ndarray:
    """The instants of the path's samples: the kernel samples the pose at the
    end of each quantum that closes a PATH_EVERY_NS window (emu/kernel/robot.cpp
    sample_path), so sample k is at (k + 1) * every_ns."""
    return (np.arange(n, dtype=np.int64) + 1) * int(every_ns)


def path_headings(xy: np.ndarray, start: float | None, end: float | None) -> np.ndarray:
    """The robot's heading at each path sample, from the direction it drove
    (a differential drive drives along its heading); while it turns in place
    the heading is interpolated between the one before and the one after;
    the last sample takes the world's final heading."""
    n = len(xy)
    h = np.full(n, np.nan)
    if n >= 2:
        d = np.diff(xy, axis=0)
        step = np.hypot(d[:, 0], d[:, 1])
        moving = step > MOVING_M
        h[1:][moving] = np.arctan2(d[moving, 1], d[moving, 0])
    if start is not None and math.isnan(h[0]):
        h[0] = start
    if end is not None:
        h[-1] = end
    known = ~np.isnan(h)
    if not known.any():
        return np.zeros(n)
    idx = np.nonzero(known)[0]
    return np.interp(np.arange(n), idx, np.unwrap(h[idx]))


def spike_rate(t_ns, end_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """Spikes per second over the last RATE_WINDOW_NS, every RATE_STEP_NS:
    (instants ns, rates Hz)."""
    grid = np.arange(RATE_STEP_NS, max(end_ns, RATE_STEP_NS) + 1, RATE_STEP_NS, dtype=np.int64)
    t = np.sort(np.asarray(t_ns, dtype=np.int64))
    n = np.searchsorted(t, grid, side="right") - np.searchsorted(t, grid - RATE_WINDOW_NS, side="right")
    return grid, n / (RATE_WINDOW_NS / 1e9)


# ------------------------------------------------------------------ logging
def log_run(rec, run: RunData) -> None:
    """Every entity of docs/view.md that the run has, into `rec`."""
    import rerun as rr

    from rtod_emu.models.hcsr04 import speed_of_sound
    from rtod_emu.models.motors import MOTOR_CODES
    from rtod_link.protocol import BRIDGE_STATUS_FIELDS, ROMEO_STATUS_FIELDS, MsgType
    from rtod_link.trace import Kind

    by_kind: dict[int, list] = {}
    for t, k, d in sorted(run.records, key=lambda r: r[0]):
        by_kind.setdefault(k, []).append((t, d))

    # events (not signals) as points, not joined lines
    for ent in ("spikes/input", "spikes/output", "spike_line/pulses", "maxhits/decisions", "failsafe/stops"):
        rec.log(ent, rr.SeriesPoints(marker_sizes=3.0), static=True)
    if run.arena_boxes:
        strips = [b.corners() + [b.corners()[0]] for b in run.arena_boxes]
        rec.log("world/arena", rr.LineStrips2D(strips, labels=[b.name for b in run.arena_boxes],
                                               colors=[ARENA_RGB] * len(strips), radii=0.01), static=True)

    # the robot: pose over time, heading, the path coloured by time
    if run.path_xy:
        xy = np.asarray(run.path_xy, dtype=np.float64)
        t = path_times_ns(len(xy), run.path_every_ns)
        head = path_headings(xy, run.start_heading, run.final_pose[2] if run.final_pose else None)
        if run.final_pose is not None:
            # the world's pose at the end of the run (the last sample when the run ends on the grid)
            if t[-1] != run.end_ns:
                xy = np.vstack([xy, run.final_pose[:2]])
                t = np.append(t, run.end_ns)
                head = np.append(head, run.final_pose[2])
            xy[-1] = run.final_pose[:2]
        _columns(rec, "world/robot", t, rr.Points2D.columns(positions=xy, radii=np.full(len(xy), 0.03)))
        _scalars(rec, "world/robot/heading_rad", t, head)
        vec = 0.12 * np.column_stack([np.cos(head), np.sin(head)])
        _columns(rec, "world/robot/heading", t, rr.Arrows2D.columns(origins=xy, vectors=vec))
        frac = (t - t[0]) / max(1, t[-1] - t[0])
        colors = (np.asarray(_viridis(frac)) * 255).astype(np.uint8)
        segs = [xy[i:i + 2] for i in range(len(xy) - 1)]
        rec.log("world/path", rr.LineStrips2D(segs, colors=colors[1:], radii=0.006), static=True)
    else:
        xy = t = head = None

    # the sonar: echo widths, the ray that came back and its distance, the cone
    sensor = by_kind.get(Kind.SENSOR, [])
    if sensor:
        ts = np.asarray([t_ for t_, _ in sensor], dtype=np.int64)
        echo = np.asarray([struct.unpack_from("<I", d)[0] for _, d in sensor], dtype=np.float64)
        no_echo = np.asarray([d[4] if len(d) > 4 else 0 for _, d in sensor], dtype=bool)
        c = speed_of_sound(float(run.sensor.get("temperature_c", 20.0)))
        dist = np.where(no_echo, np.nan, echo * 1e-6 * c / 2)
        _scalars(rec, "tof/echo_us", ts, echo)
        _scalars(rec, "world/sonar/distance_m", ts[~no_echo], dist[~no_echo])
        if xy is not None:
            px = np.interp(ts, t, xy[:, 0])
            py = np.interp(ts, t, xy[:, 1])
            ph = np.interp(ts, t, head)
            sx = px + run.sensor_offset_m * np.cos(ph)
            sy = py + run.sensor_offset_m * np.sin(ph)
            rng = np.where(no_echo, float(run.sensor.get("max_range_m", 4.0)), dist)
            rays = [np.array([[x0, y0], [x0 + r * math.cos(a), y0 + r * math.sin(a)]])
                    for x0, y0, r, a in zip(sx, sy, rng, ph)]
            col = np.where(no_echo[:, None], [[150, 150, 150]], [[230, 60, 40]]).astype(np.uint8)
            _columns(rec, "world/sonar/ray", ts, rr.LineStrips2D.columns(strips=rays, colors=col).partition(
                np.ones(len(rays), dtype=np.int32)))
            half = math.radians(float(run.sensor.get("cone_half_deg", 15.0)))
            cones = [np.array([[x0, y0], [x0 + r * math.cos(a - half), y0 + r * math.sin(a - half)],
                               [x0 + r * math.cos(a + half), y0 + r * math.sin(a + half)], [x0, y0]])
                     for x0, y0, r, a in zip(sx, sy, rng, ph)]
            _columns(rec, "world/sonar/cone", ts, rr.LineStrips2D.columns(strips=cones).partition(
                np.ones(len(cones), dtype=np.int32)))
    tof = [(t_, struct.unpack_from("<H", d, 3)[0]) for t_, d in by_kind.get(Kind.UDP_UP, [])
           if d and d[0] == MsgType.TOF and len(d) >= 5]
    _scalars(rec, "tof/sent_us", [a for a, _ in tof], [b for _, b in tof])

    # the Romeo's decisions: maxHits hits accepted (1) or rejected (0), the others per kind
    decs = run.decisions or _trace_decisions(by_kind.get(Kind.DECISION, []))
    for kind in sorted({d.kind for d in decs}):
        ds = [d for d in decs if d.kind == kind]
        ent = "maxhits/decisions" if kind == "maxhits" else f"decisions/{kind}"
        _scalars(rec, ent, [d.t_ns for d in ds], [1.0 if d.outcome else 0.0 for d in ds])
        _scalars(rec, f"{ent}/margin_us", [d.t_ns for d in ds], [d.margin_us for d in ds])

    # spikes: one event per spike (its neuron), and as rates
    inj = np.asarray([t_ for t_, _ in by_kind.get(Kind.HOST_INJECT, [])], dtype=np.int64)
    out = by_kind.get(Kind.HOST_SPIKE, [])
    out_t = np.asarray([t_ for t_, _ in out], dtype=np.int64)
    _scalars(rec, "spikes/input", inj, np.zeros(len(inj)))
    _scalars(rec, "spikes/output", out_t, [float(d[4]) if len(d) > 4 else 0.0 for _, d in out])
    for name, ts in (("input", inj), ("output", out_t)):
        g, r = spike_rate(ts, run.end_ns)
        _scalars(rec, f"spikes/{name}_rate_hz", g, r)
    pulses = by_kind.get(Kind.SPIKE_PULSE, [])
    _scalars(rec, "spike_line/pulses", [t_ for t_, _ in pulses],
             [struct.unpack_from("<I", d)[0] / 1e3 for _, d in pulses])   # width, us

    # the host network's recorded state (host ticks are rig milliseconds)
    tl = run.host_timelines
    if "rec_times_ms" in tl and len(tl["rec_times_ms"]):
        tt = np.asarray(tl["rec_times_ms"], dtype=np.int64) * 1_000_000
        for name, key in (("neuron/v", "rec_v"), ("neuron/i", "rec_gsyn_exc")):
            v = np.asarray(tl.get(key, []), dtype=np.float64)
            if len(v) == len(tt):
                keep = ~np.isnan(v)
                _scalars(rec, name, tt[keep], v[keep])

    # motors and the failsafe's stops (the motors' ground truth)
    motor = by_kind.get(Kind.MOTOR, [])
    names = {v: k for k, v in MOTOR_CODES.items()}
    if motor:
        mt = [t_ for t_, _ in motor]
        _columns(rec, "motors/state", mt, rr.StateChange.columns(state=[names.get(d[0], "other") for _, d in motor]))
        _scalars(rec, "motors/code", mt, [d[0] for _, d in motor])
        duty = np.asarray([struct.unpack_from("<hh", d, 1) for _, d in motor], dtype=np.float64)
        _scalars(rec, "motors/left_duty", mt, duty[:, 0])
        _scalars(rec, "motors/right_duty", mt, duty[:, 1])
        stops = [t_ for t_, d in motor if d[0] == MOTOR_CODES["stopped"]]
        _scalars(rec, "failsafe/stops", stops, np.arange(1, len(stops) + 1))
    coll = by_kind.get(Kind.COLLISION, [])
    if coll:
        cx = np.asarray([struct.unpack_from("<hh", d)[0:2] for _, d in coll], dtype=np.float64) / 1e3
        _columns(rec, "world/collisions", [t_ for t_, _ in coll],
                 rr.Points2D.columns(positions=cx, colors=np.tile([[255, 0, 0]], (len(cx), 1))))

    # the links: each link's losses (run totals, at the end) and the boards' own counters over time
    for link, n in run.losses.items():
        _scalars(rec, f"links/{link}/losses", [0, run.end_ns], [0.0, float(n)])
    for type_name, fields_ in (("BRIDGE_STATUS", BRIDGE_STATUS_FIELDS), ("ROMEO_STATUS", ROMEO_STATUS_FIELDS)):
        rows = [(T, v) for T, nm, v in run.telemetry if nm == type_name]
        board = "bridge" if type_name == "BRIDGE_STATUS" else "romeo"
        for i, f in enumerate(fields_):
            pts = [(T * 1_000_000, float(v[i])) for T, v in rows if i < len(v)]
            _scalars(rec, f"links/{board}/{f}", [a for a, _ in pts], [b for _, b in pts])
    wifi = by_kind.get(Kind.WIFI, [])
    _scalars(rec, "links/wifi/up", [t_ for t_, _ in wifi], [float(d[0]) if d else 0.0 for _, d in wifi])

    # a replay's first divergence: one event at its instant, the recorded and the replayed value
    d = run.divergence
    if d is not None:
        a_lab, b_lab = d.get("labels", ("recorded", "replayed"))
        side = lambda v: "-" if v is None else f"{v[0] / 1e9:.9f} s {v[1]}"   # noqa: E731
        rec.set_time(TIMELINE, duration=np.timedelta64(int(d["t_ns"]), "ns"))
        rec.log("replay/divergence", rr.TextLog(f"first divergence: {d['text']} | {a_lab}: {side(d['a'])} | "
                                                f"{b_lab}: {side(d['b'])}", level="ERROR"))
        rec.reset_time()

    # the boards' consoles
    for board, lines in run.console.items():
        if lines:
            _columns(rec, f"console/{board}", [a for a, _ in lines], rr.TextLog.columns(text=[b for _, b in lines]))


def _trace_decisions(recs: list) -> list:
    """Decisions from DECISION trace records (those near their threshold)."""
    from rtod_emu import decisions as dec

    kinds = {v: k for k, v in dec.KIND_ID.items()}
    out = []
    for t, d in recs:
        if len(d) >= 6:
            out.append(dec.Decision(t, kinds.get(d[0], "maxhits"), len(out), bool(d[1]),
                                    int.from_bytes(d[2:6], "little") / 1e3))
    return out


def _viridis(frac: np.ndarray) -> np.ndarray:
    from matplotlib import colormaps

    return colormaps["viridis"](np.clip(frac, 0.0, 1.0))[:, :3]


# ------------------------------------------------------------------ files
def new_recording(name: str):
    from ..arrow import without_pandas

    without_pandas()
    import rerun as rr

    return rr.RecordingStream(APPLICATION_ID, recording_id=name, send_properties=False)


def available() -> bool:
    """Whether rerun-sdk (the `view` extra) is installed."""
    import importlib.util

    return importlib.util.find_spec("rerun") is not None


def write_rrd(run: RunData, path: str | Path) -> Path:
    """The run as a Rerun file at `path`, complete or not at all
    (rtod_link.atomic); it opens on view.blueprint's layout."""
    from rtod_link.atomic import atomic_path

    p = Path(path)
    with atomic_path(p) as tmp:
        _save(run, tmp)
    return p


def _save(run: RunData, path: Path) -> None:
    from .blueprint import blueprint

    rec = new_recording(run.name)
    rec.save(str(path), default_blueprint=blueprint())
    log_run(rec, run)
    rec.flush()
    rec.disconnect()


def write_run_rrd(rig, out: Path, writer, console: ConsoleLog | None = None) -> dict:
    """An output folder's run.rrd (`writer`: the run's OutputWriter); none,
    with a note, where rerun-sdk is not installed."""
    import sys

    if not available():
        print("rtod: run.rrd not written: rerun-sdk is not installed (pip install -e '.[view]')", file=sys.stderr)
        return {}
    path = out / "run.rrd"
    with writer.file("recording", path) as tmp:
        _save(from_rig(rig, console=console), tmp)
    return {"recording": str(path)}
