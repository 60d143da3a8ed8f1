"""Figures of a rig run (matplotlib, no display needed)."""
from __future__ import annotations

import struct
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from rtod_link.trace import Kind  # noqa: E402
from rtod_link.protocol import MsgType  # noqa: E402

MOTOR_NAMES = {0: "forward", 1: "turn right", 2: "stopped", 3: "turn left", 4: "backward", 5: "other"}


RASTER_MAX_SPIKES = 400   # more input spikes than this make a solid raster at the figure's width: a rate instead


def tof_threshold_us(spec=None, mode: str = "fixed", accelerator=None) -> float:
    """The ToF below which the host network fires: the ToF whose injector
    ISI (rtod_host.encoder) is the network's threshold ISI (`accelerator`:
    the reference neuron's native tick loop, or None: threshold_isi)."""
    from rtod_host.encoder import TOF_FULL_SCALE_US
    from rtod_host.snn.windows import threshold_isi

    isi_ms = threshold_isi(spec, mode=mode, accelerator=accelerator)
    return TOF_FULL_SCALE_US * ((isi_ms - 1) / 1000.0) ** 0.5


def run_figure(trace, path: str | Path, title: str = "", duration_s: float | None = None,
               arena=None, path_xy=None, tof_threshold_us: float | None = None) -> Path:
    """ToF (with the network's threshold when given), input spikes (a rate
    where a raster would be solid), output spikes and motor state over
    time (+ the robot's path in the arena, coloured by time, when given)."""
    from rtod_emu.robot import PATH_EVERY_NS

    from .view.record import spike_rate
    s = 1e-9
    sensor = [(t * s, struct.unpack_from("<I", d)[0], d[4]) for t, d in trace.of(Kind.SENSOR)]
    tof_up = [(t * s, struct.unpack_from("<H", d, 3)[0]) for t, d in trace.of(Kind.UDP_UP)
              if d and d[0] == MsgType.TOF and len(d) >= 5]
    inj = [t * s for t, _ in trace.of(Kind.HOST_INJECT)]
    out = [t * s for t, _ in trace.of(Kind.HOST_SPIKE)]
    pulses = [t * s for t, _ in trace.of(Kind.SPIKE_PULSE)]
    motor = [(t * s, d[0]) for t, d in trace.of(Kind.MOTOR)]
    collisions = [t * s for t, _ in trace.of(Kind.COLLISION)]

    with_map = arena is not None and path_xy
    fig = plt.figure(figsize=(13 if with_map else 10, 7.5))
    if with_map:
        gs = fig.add_gridspec(4, 2, width_ratios=[2.2, 1], hspace=0.15)
        axes = [fig.add_subplot(gs[i, 0]) for i in range(4)]
        axmap = fig.add_subplot(gs[:, 1])
    else:
        axes = list(fig.subplots(4, 1, sharex=True))
    for a in axes[1:]:
        a.sharex(axes[0])
    ax = axes[0]
    if sensor:
        ax.plot([p[0] for p in sensor], [min(p[1], 6000) for p in sensor], ".", ms=2, color="0.6",
                label="sensor echo (us)")
    if tof_up:
        ax.step([p[0] for p in tof_up], [p[1] for p in tof_up], where="post", color="C0",
                label="ToF sent (maxHits)")
    if tof_threshold_us is not None:
        ax.axhline(tof_threshold_us, color="C3", ls="--", lw=0.9,
                   label=f"network threshold {tof_threshold_us:.0f} us (below: output spikes)")
    ax.set_ylabel("ToF [us]")
    ax.legend(loc="upper right", fontsize=8)
    if len(inj) > RASTER_MAX_SPIKES:
        g, r = spike_rate([int(t / s) for t in inj], int((duration_s or (inj[-1] + 1)) / s))
        axes[1].plot(g * s, r, color="C1", lw=1)
        axes[1].set_ylabel(f"input [Hz]\n{len(inj)} spikes")
    else:
        axes[1].eventplot([inj], colors="C1", lineoffsets=0, linelengths=0.8)
        axes[1].set_yticks([])
        axes[1].set_ylabel(f"input\n{len(inj)} spikes")
    axes[2].eventplot([out, pulses], colors=["C3", "C2"], lineoffsets=[0.5, -0.5], linelengths=0.8)
    axes[2].set_yticks([0.5, -0.5], ["host out", "spike line"])
    axes[2].set_ylabel(f"output\n{len(out)} spikes")
    if motor:
        xs, ys = [], []
        for t, code in motor:
            xs.append(t)
            ys.append(code)
        end = duration_s if duration_s else (xs[-1] + 1)
        axes[3].step(xs + [end], ys + [ys[-1]], where="post", color="C4")
    axes[3].set_yticks(sorted(set(MOTOR_NAMES) & (set(c for _, c in motor) | {0, 1})),
                       [MOTOR_NAMES[c] for c in sorted(set(MOTOR_NAMES) & (set(c for _, c in motor) | {0, 1}))])
    for t in collisions:
        for a in axes:
            a.axvline(t, color="red", lw=0.8)
    axes[3].set_xlabel("rig time [s]")
    if duration_s:
        axes[0].set_xlim(0, duration_s)
    for a in axes[:-1]:
        plt.setp(a.get_xticklabels(), visible=False)
    if with_map:
        for b in arena.boxes:
            cs = b.corners() + [b.corners()[0]]
            axmap.fill([c[0] for c in cs], [c[1] for c in cs], color="#c8a36a", ec="#7a5a2a")
        from matplotlib.collections import LineCollection

        pts = [(p[0], p[1]) for p in path_xy]
        times = [(k + 1) * PATH_EVERY_NS * s for k in range(len(pts))]   # the path's samples (view.record)
        lc = LineCollection([pts[i:i + 2] for i in range(len(pts) - 1)], cmap="viridis", lw=1.5)
        lc.set_array(times[1:])
        axmap.add_collection(lc)
        fig.colorbar(lc, ax=axmap, orientation="horizontal", fraction=0.05, pad=0.08, label="rig time [s]")
        axmap.plot(path_xy[0][0], path_xy[0][1], "go", ms=5, label="start")
        axmap.plot(path_xy[-1][0], path_xy[-1][1], "ks", ms=5, label="end")
        axmap.set_aspect("equal")
        axmap.set_title("robot path", fontsize=10)
        axmap.legend(fontsize=8, loc="upper right")
    fig.suptitle(title)
    p = Path(path)
    fig.savefig(p, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return p


def divergence_figure(recorded, replayed, kinds: list[int], at_ns: int, path: str | Path, span_ns: int = 300_000_000,
                      title: str = "", marks: tuple = ()) -> Path:
    """Both timelines around one instant (a replay's first divergence): one
    row per event kind, the recorded run's events above the replayed run's,
    `at_ns` a vertical line and `marks` [(t_ns, kind, side)] the events that
    differ, circled (side 0: recorded, 1: replayed)."""
    lo, hi = at_ns - span_ns, at_ns + span_ns
    rows = [k for k in kinds]
    fig, ax = plt.subplots(figsize=(11, 0.55 * len(rows) + 1.6))
    for y, k in enumerate(reversed(rows)):
        for recs, dy, color, label in ((recorded, 0.18, "C0", "recorded"), (replayed, -0.18, "C3", "replayed")):
            xs = [(t - at_ns) / 1e6 for t, kk, _ in recs if kk == k and lo <= t <= hi]
            ax.eventplot([xs], lineoffsets=y + dy, linelengths=0.3, colors=color,
                         label=label if y == 0 else None)
    names = [Kind(k).name if k in Kind._value2member_map_ else f"0x{k:03x}" for k in reversed(rows)]
    ax.set_yticks(range(len(rows)), names)
    ax.axvline(0.0, color="k", lw=0.8, ls="--")
    for t, k, side in marks:
        if k in rows and lo <= t <= hi:
            y = len(rows) - 1 - rows.index(k) + (0.18 if side == 0 else -0.18)
            ax.plot([(t - at_ns) / 1e6], [y], "o", mfc="none", mec="k", ms=11)
    ax.set_xlim(-span_ns / 1e6, span_ns / 1e6)
    ax.set_ylim(-0.6, len(rows) - 0.4)
    ax.set_xlabel(f"ms from {at_ns / 1e9:.6f} s")
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    ax.set_title(title, fontsize=10)
    p = Path(path)
    fig.savefig(p, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return p
