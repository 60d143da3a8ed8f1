"""Making recordings (docs/replay.md).

`record_emu`: a lockstep emulator run. The emulator sees every input at its
exact instant: the echoes from the pin log (TRIG and ECHO taps), the
datagrams the network hands the HUZZAH32 (LockstepRig.on_robot_datagrams),
the host's own datagrams (its link's tap), the scripted WiFi link events
and the spike-line pulses at the Romeo's pin.

`record_bench` (bench.py) makes one through the bench code, from what the
host, the HUZZAH32's console and the Romeo's test-build telemetry report.
"""
from __future__ import annotations

import bisect
import shlex
import sys

from .recording import Ping, Recording

# what a replay of a recording is compared on, by default: the robot's
# outputs (open loop: the host's datagrams are inputs)
ROBOT_OUTPUT_KINDS = ("UART_UP", "UART_DOWN", "UDP_UP", "SPIKE_PULSE", "MOTOR", "SENSOR")


def pings_from_pins(trig: list[tuple[int, int]], echo: list[tuple[int, int]]) -> list[Ping]:
    """The accepted measurements of a run from its TRIG and ECHO level logs
    (rtod_emu EmulatedRobot.pin_log): each ECHO pulse belongs to the last
    TRIG fall before its rise."""
    falls = [t for i, (t, v) in enumerate(trig) if not v and (i == 0 or trig[i - 1][1])]
    out: list[Ping] = []
    rise = None
    for t, v in echo:
        if v:
            rise = t
            continue
        if rise is None:
            continue
        k = bisect.bisect_left(falls, rise) - 1
        if k < 0:
            raise ValueError(f"echo at {rise} ns with no trigger before it")
        out.append(Ping(len(out), falls[k], rise - falls[k], t - rise))
        rise = None
    return out


def pulses_from_pin(edges: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """(rise, width) of each HIGH pulse of a level log."""
    out, rise = [], None
    for t, v in edges:
        if v:
            rise = t
        elif rise is not None:
            out.append((rise, t - rise))
            rise = None
    return out


def board_meta(board) -> dict:
    m = board.manifest
    return {"image": board.image, "firmware_id": f"{board.firmware_id:08x}",
            "module_hash": (m.get("module_hash") or "")[:16]}


def made_by(argv: list[str] | None = None) -> str:
    return "rtod " + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))


def record_emu(scn, duration_s: float | None = None, fast_forward: bool = True, name: str | None = None,
               note: str = "", on_run=None) -> Recording:
    """Run `scn` on the lockstep emulator and record its stimulus and trace
    (`on_run(rig)`: called after the run, its path sampled, e.g. for a Rerun
    recording of it)."""
    from rtod_tools.cosim import LockstepRig

    from ..cli import version

    rig = LockstepRig(scn, trace=True, fast_forward=fast_forward, sample_path=on_run is not None)
    udp_in: list[tuple[int, str, int, bytes]] = []
    host_tx: list[tuple[int, bytes]] = []
    rig.on_robot_datagrams = lambda items: udp_in.extend((t, src[0], int(src[1]), bytes(p)) for t, src, p in items)
    tr = rig.transport

    def tap(direction, data, peer, verdict):
        if direction == "tx":   # sent at the tick the lockstep transport's clock is at
            host_tx.append((tr.now_ns // 1_000_000, bytes(data)))

    rig.host.link.tap = tap
    end_s = scn.duration_s if duration_s is None else float(duration_s)
    rig.run(end_s)
    if on_run is not None:
        on_run(rig)
    log = rig.robot.pin_log
    pings = pings_from_pins(log["trig"], log["echo"]) if "echo" in log else []
    meta = {
        "name": name or scn.name,
        "target": "emu",
        "made_by": made_by(),
        "note": note,
        "rig_version": version(),
        "scenario": scn.data,
        "scenario_source": scn.source,
        "duration_ns": rig.t_ns,
        "quantum_ns": rig.quantum_ns,
        "fast_forward": rig.fast_forward,
        "boards": {"romeo": board_meta(rig.robot.romeo), "huzzah32": board_meta(rig.robot.huzzah)},
        "spike_line": "live",
        "trig_tolerance_ns": 0,
        "compare": {"kinds": list(ROBOT_OUTPUT_KINDS), "tolerance_us": 0.0, "from_ns": 0},
        "counters": {"pings": len(pings), "sensor_pings": rig.robot.counters()["sensor"]["pings"]},
    }
    if meta["counters"]["sensor_pings"] not in (None, len(pings)):
        raise RuntimeError(f"the pin log shows {len(pings)} pings, the sensor counted "
                           f"{meta['counters']['sensor_pings']}: please report this")
    return Recording(meta=meta, pings=pings, udp_in=udp_in, host_tx=host_tx,
                     wifi=[(float(t), ev == "wifi_up") for t, ev, _board in rig.robot.declaration.events],
                     spikes=pulses_from_pin(log.get("spike_line", [])),
                     events=list(rig.trace.records))
