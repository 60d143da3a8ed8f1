"""Replaying a recording into firmware builds (docs/replay.md).

The robot of the recording's scenario (emu/rtod_emu/robot.py `declare`:
both boards, the UART channels, the spike line, the motor tracker) with its
sensor and arena taken out: the kernel's echo-replay part (emu/kernel/
echo_replay.h, the C++ port of parts.py `EchoReplay`) drives the Romeo's
ECHO pin from the recorded pings (the recorded echoes are the sensor; no
arena, no sensor model). Then either

* **open loop**: the HUZZAH32 receives the recorded datagrams at their
  recorded instants, whatever the robot sends: the replay answers "what does
  this build do with exactly the inputs the robot saw";
* **closed loop**: the host stack runs live (the network model and SNN of
  the recording's scenario, the recorded commands at their recorded ticks):
  the robot's outputs change what the host sends, as on the robot.

With `spike_line="recorded"` the Romeo's interrupt pin is driven from the
recorded spike-line pulses instead of the HUZZAH32's output (a bench
recording's TLM_SPIKE stamps are more precise than its datagram timing); the
HUZZAH32's own pulses are then observed at its pin.
"""
from __future__ import annotations

import struct
import time
from dataclasses import dataclass, field
from pathlib import Path

from rtod_emu.images import ROMEO_CORES
from rtod_link.trace import Kind, Trace

from .parts import EchoReplay, PinReplay
from .recording import Recording


class ReplayError(RuntimeError):
    """A replay that cannot run as asked (the message says why)."""


@dataclass
class ReplayRun:
    """What a replay did: its trace (robot time), counters and timing."""
    trace: Trace
    summary: dict = field(default_factory=dict)
    pin_log: dict = field(default_factory=dict)


def resolve_image(spec: str | None, recorded: str, board: str) -> tuple[str, Path | None]:
    """(image, module file or None) for --romeo-image / --huzzah-image:
    None: the recorded image, built from this tree; an image name; a built
    native module (.so); or a sketch folder, built as a variant of the
    recorded image (rtod_emu.native.build_variant)."""
    from rtod_emu.native import build_variant
    from rtod_link import native
    from rtod_emu.images import IMAGES

    if spec is None:
        spec = recorded
    if spec in IMAGES:
        return spec, None
    p = Path(spec).expanduser()
    if p.is_dir():
        try:
            return recorded, build_variant(p, like=recorded)
        except (native.FirmwareBuildError, native.NativeModuleMissing, native.StaleFirmware) as e:
            raise ReplayError(f"{board} image {spec}: {e}") from None
    if p.is_file():
        if native.read_manifest(p) is None:
            raise ReplayError(f"{board} image {spec}: a native module needs its manifest beside it")
        return recorded, p
    raise ReplayError(f"{board} image {spec!r}: not an image ({', '.join(IMAGES)}), a sketch folder or a "
                      f"built module")


ECHO_PARTS = ("kernel", "python")


def declare_replay(rec: Recording, scn, romeo: tuple[str, Path | None], huzzah: tuple[str, Path | None],
                   spike_line: str = "live", trig_tolerance_ns: int = 0, echo_part: str = "kernel"):
    """The recording's robot with the recorded echoes as its sensor (module
    docstring): the kernel's part, or with echo_part="python" the reference
    (parts.py EchoReplay, as a Python part: the same echoes, slower; for
    the differential tests and the benchmark)."""
    from rtod_emu import firmware_config
    from rtod_emu.robot import declare

    fw = firmware_config.constants("romeo_ble")
    hz = firmware_config.constants("huzzah32")
    trig, echo, spike_in, spike_out = fw["PIN_TRIG"], fw["PIN_ECHO"], fw["PIN_SPIKE"], hz["PIN_SPIKE"]
    d = declare(scn)
    for b in d.boards:
        image, module_file = romeo if b["name"] == "romeo" else huzzah
        b["image"] = image
        if module_file is not None:
            b["module_file"] = str(module_file)
    gone = {"world", "sensor"} | ({"spike_line"} if spike_line == "recorded" else set())
    d.parts = [p for p in d.parts if p["name"] not in gone]
    d.nets = [(a, b) for a, b in d.nets if a.split(".")[0] not in gone and b.split(".")[0] not in gone]
    if echo_part == "kernel":
        d.parts.append({"name": "echo_replay", "type": "echo_replay", "trig_tolerance_ns": trig_tolerance_ns,
                        "pings": [(p.index, p.trig_fall_ns, p.delay_ns, p.width_ns) for p in rec.pings]})
        d.nets += [(f"romeo.pin{trig}", "echo_replay.trig"), ("echo_replay.echo", f"romeo.pin{echo}")]
    elif echo_part == "python":
        part = EchoReplay(rec.pings, board="romeo", echo_pin=echo, trig_tolerance_ns=trig_tolerance_ns)
        d.parts.append({"name": "echo_replay", "type": "python", "model": part, "listen": [f"romeo.pin{trig}"]})
    else:
        raise ReplayError(f"echo part must be one of {', '.join(ECHO_PARTS)}, not {echo_part!r}")
    d.vcd = {k: v for k, v in d.vcd.items() if v.split(".")[0] not in gone}
    if spike_line == "recorded":
        edges = [e for t, w in rec.spikes for e in ((t, 1), (t + w, 0))]
        d.parts.append({"name": "spike_replay", "type": "python", "model": PinReplay(edges, "romeo", spike_in)})
        d.vcd["spike_out"] = f"huzzah32.pin{spike_out}"
    elif spike_line != "live":
        raise ReplayError(f"spike line must be live or recorded, not {spike_line!r}")
    d.events = [(float(t), "wifi_up" if up else "wifi_down", "huzzah32") for t, up in rec.wifi]
    return d


def commands_of(host_tx) -> list[tuple[int, str, tuple]]:
    """The recorded host's commands (everything but its spikes) as
    (host tick, RobotLink method, args), for a closed-loop replay."""
    from rtod_link import protocol
    from rtod_link.protocol import MsgType

    out = []
    for tick, data in host_tx:
        try:
            m = protocol.decode_datagram(data)
            values = protocol.unpack_payload(m.type, m.payload)
        except protocol.ProtocolError:
            continue   # the host never sends a malformed datagram; nothing to re-send
        if m.type == MsgType.CMD_SYNTH:
            out.append((tick, "send_synth", tuple(values)))
        elif m.type == MsgType.CMD_TELEMETRY:
            out.append((tick, "send_telemetry", tuple(values)))
        elif m.type == MsgType.CMD_HELLO:
            out.append((tick, "send_hello", ()))
    return out


def _pulses(edges) -> list[tuple[int, int, bytes]]:
    """SPIKE_PULSE records of a pin's level log [(t, level)]: at each rise,
    the width (as the kernel's spike line traces them)."""
    out, rise = [], None
    for t, v in edges:
        if v:
            rise = t
        elif rise is not None:
            out.append((rise, int(Kind.SPIKE_PULSE), struct.pack("<I", (t - rise) & 0xFFFFFFFF)))
            rise = None
    return out


def replay(rec: Recording, romeo_image: str | None = None, huzzah_image: str | None = None,
           romeo_core: str = "native", loop: str = "open", spike_line: str | None = None,
           fast_forward: bool = True, trig_tolerance_ns: int | None = None, echo_part: str = "kernel") -> ReplayRun:
    """Replay `rec` into the given builds (default: this tree's builds of
    the recorded images); see the module docstring."""
    if romeo_core not in ROMEO_CORES:
        raise ReplayError(f"--romeo-core must be one of {', '.join(ROMEO_CORES)}, not {romeo_core!r}")
    if romeo_core == "simavr":
        raise ReplayError("--romeo-core simavr needs the simavr tier (issue 9): this rig has no simavr Romeo "
                          "behind the board interface (emu/core/board_api.h) yet; use --romeo-core native")
    if loop not in ("open", "closed"):
        raise ReplayError(f"--loop must be open or closed, not {loop!r}")
    if spike_line is None:
        spike_line = rec.meta.get("spike_line", "live")
    if loop == "closed" and spike_line == "recorded":
        raise ReplayError("a closed-loop replay needs the live spike line (the host's spikes must reach the "
                          "Romeo); use --spike-line live")
    if trig_tolerance_ns is None:
        trig_tolerance_ns = int(rec.meta.get("trig_tolerance_ns", 0))
    scn = rec.scenario()
    romeo = resolve_image(romeo_image, rec.board("romeo").get("image", scn.firmware), "romeo")
    huzzah = resolve_image(huzzah_image, rec.board("huzzah32").get("image", "huzzah32"), "huzzah32")
    d = declare_replay(rec, scn, romeo, huzzah, spike_line, trig_tolerance_ns, echo_part)
    c0, w0 = time.process_time(), time.perf_counter()
    if loop == "open":
        robot, trace = _open_loop(rec, scn, d, fast_forward)
        extra = {}
    else:
        robot, trace, extra = _closed_loop(rec, scn, d, fast_forward)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    if echo_part == "kernel":   # it traces its SENSOR records itself, as the HC-SR04 does
        part = robot.kernel.echo_replay("echo_replay")
    else:
        part = d.part("echo_replay")["model"]
        trace.records.extend(part.records)
    pin_log = dict(robot.pin_log)
    if spike_line == "recorded":
        trace.records.extend(_pulses(pin_log.get("spike_out", [])))
    rc = robot.counters()
    sim_s = rec.duration_ns / 1e9
    summary = {
        "recording": rec.meta.get("name"),
        "loop": loop,
        "spike_line": spike_line,
        "romeo_core": romeo_core,
        "boards": {name: {"image": b.image, "firmware_id": f"{b.firmware_id:08x}",
                          "module_file": str(mf) if mf else None}
                   for name, b, mf in (("romeo", robot.romeo, romeo[1]), ("huzzah32", robot.huzzah, huzzah[1]))},
        "sim_time_s": sim_s,
        "cpu_s": round(cpu, 4),
        "wall_s": round(wall, 4),
        "x_cpu": round(sim_s / cpu, 1) if cpu > 0 else None,
        "fast_forward": fast_forward,
        "quanta_stepped": robot.quanta_stepped,
        "echo_replay": dict(part.counters),
        "spike_pulses": rc["spike_line"]["pulses"],
        "turns": robot.motors.turns,
        "romeo_core_stats": {k: rc["romeo_core"][k] for k in ("late_edges", "late_uart", "passes_skipped")},
        **extra,
    }
    return ReplayRun(trace=trace, summary=summary, pin_log=pin_log)


def _open_loop(rec: Recording, scn, d, fast_forward: bool):
    """The robot alone, the recorded datagrams into the HUZZAH32 at their
    instants, quantum by quantum as the lockstep scheduler steps it (idle
    stretches in one move: the same result)."""
    from rtod_emu.robot import EmulatedRobot

    Q = rec.quantum_ns
    end = rec.duration_ns
    trace = Trace(enabled=True)
    robot = EmulatedRobot(scn, trace, quantum_ns=Q, fast_forward=fast_forward, declaration=d,
                          random_seed=rec.meta.get("huzzah_random_seed"))
    if fast_forward:
        robot.set_peek(end)
    arrivals = sorted(((t, (ip, port), payload) for t, ip, port, payload in rec.udp_in if t < end),
                      key=lambda a: a[0])
    i, n = 0, len(arrivals)
    while robot.t_ns < end:
        t = robot.t_ns
        q_arr = (arrivals[i][0] // Q) * Q if i < n else end
        if t < q_arr and fast_forward:
            robot.run_quanta(min(q_arr, end))
        else:
            t1 = min((t // Q + 1) * Q, end)
            batch = []
            while i < n and arrivals[i][0] < t1:
                batch.append(arrivals[i])
                i += 1
            robot.step(t1, batch)
        robot.flush_trace()
    return robot, trace


def _closed_loop(rec: Recording, scn, d, fast_forward: bool):
    """The robot with the live host stack (rtod_tools.cosim.LockstepRig), the
    recorded commands at their recorded ticks."""
    from rtod_tools.cosim import LockstepRig

    rig = LockstepRig(scn, trace=True, fast_forward=fast_forward, declaration=d,
                      commands=commands_of(rec.host_tx), random_seed=rec.meta.get("huzzah_random_seed"))
    if rec.target == "emu" and rig.quantum_ns != rec.quantum_ns:
        raise ReplayError(f"the scenario's network gives a {rig.quantum_ns} ns quantum, the recording was made "
                          f"with {rec.quantum_ns} ns")
    s = rig.run(rec.duration_ns / 1e9)
    extra = {"host": {k: s[k] for k in ("tof_messages", "injected_spikes", "output_spikes")}}
    return rig.robot, rig.trace, extra
