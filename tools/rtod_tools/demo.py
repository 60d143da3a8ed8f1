"""`rtod demo`: the E4 arena run end to end on the emulator (lockstep, the
reference backend), with a summary, the event trace and a figure."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .progress import Progress


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the E4 arena scenario on the emulator and summarise it",
                       description="Runs a scenario (default: E4 arena, 120 s) with both firmwares, the "
                                   "links, the sensor, the world and the host SNN in lockstep virtual time.")
    p.add_argument("--scenario", default="e4_arena", help="shipped scenario name or TOML path (default e4_arena)")
    p.add_argument("--duration", type=float, help="override the scenario's duration [s]")
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                   help="override one scenario key (dotted, as in a sweep grid; the value in TOML syntax), "
                        "e.g. --set links.udp.loss=0.2; repeatable")
    p.add_argument("--mode", choices=("fixed", "float64"), help="reference backend arithmetic")
    p.add_argument("--out", help="output folder: events.tsv, trace.asc, pins.vcd, summary.json, run.png, run.rrd")
    p.add_argument("--rrd", metavar="FILE", help="write the run as a Rerun recording (rtod view FILE opens it; docs/view.md)")
    p.add_argument("--trace-format", default="asc", choices=("asc", "blf"), help="python-can log format")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (no progress bar)")
    p.add_argument("--no-fast-forward", dest="fast_forward", action="store_false",
                   help="step every quantum and run every loop() pass (no idle-pass skipping, no run to the next event; same trace, slower)")
    add_romeo_core(p)
    p.add_argument("--network", metavar="FILE",
                   help="the host's network (TOML, or a PyNN script .py: naming it here allows it to run)")
    p.add_argument("--allow-network-scripts", action="store_true",
                   help="let the scenario's host.network = \"*.py\" run (it is code; also RTOD_ALLOW_NETWORK_SCRIPTS=1)")
    p.set_defaults(func=run)


def scenario_from_args(args: argparse.Namespace, **over):
    """The scenario `args.scenario` with the common options applied
    (--duration, --seed, --no-fast-forward, --romeo-core) and `over`; ScenarioError when
    it cannot be loaded or overridden."""
    from rtod_emu.scenario import Scenario

    scn = Scenario.load(args.scenario)
    if getattr(args, "settings", None):
        scn = scn.with_overrides(**parse_settings(scn, args.settings))
    if args.duration is not None:
        over["duration_s"] = args.duration
    if args.seed is not None:
        over["seed"] = args.seed
    if not args.fast_forward:
        over["fast_forward"] = False
    if getattr(args, "romeo_core", None):
        over["romeo_core"] = args.romeo_core
    return scn.with_overrides(**over) if over else scn
def parse_settings(scn, settings: list[str]) -> dict:
    """`--set KEY=VALUE` items as nested overrides of `scn`: the value is
    read as TOML (0.2, true, "text", [1, 2]), else taken as a string;
    ScenarioError names an item without '=' or a key the scenario lacks."""
    import tomllib

    from rtod_emu.scenario import ScenarioError

    from .sweep.spec import overrides_for

    values = {}
    for item in settings:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"--set {item!r}: expected KEY=VALUE, e.g. links.udp.loss=0.2")
        try:
            values[key] = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            values[key] = raw
    try:
        return overrides_for(scn.data, values)
    except (KeyError, IndexError, ValueError, TypeError) as e:
        raise ScenarioError(f"--set: the scenario has no key {e} (one of --set {', '.join(settings)})") from None


def add_romeo_core(p) -> None:
    """--romeo-core: where the Romeo's firmware runs (scenario key romeo_core)."""
    from rtod_emu.images import ROMEO_CORES

    p.add_argument("--romeo-core", choices=ROMEO_CORES,
                   help="the Romeo on the rig's native core or its AVR ELF on simavr (real instruction timing, "
                        "about 1-2x real time; default: the scenario's romeo_core, native)")


# what a Romeo on simavr can fail with (stale ELF that cannot be rebuilt, a crash of the ELF)
def run_errors():
    from rtod_link.native import FirmwareBuildError, NativeModuleMissing, StaleFirmware

    return (StaleFirmware, FirmwareBuildError, NativeModuleMissing, RuntimeError)


def run(args: argparse.Namespace) -> int:
    from rtod_emu.scenario import ScenarioError

    try:
        host = {"mode": args.mode} if args.mode else {}
        if args.network:
            host["network"] = str(Path(args.network).resolve())
        scn = scenario_from_args(args, **({"host": host} if host else {}))
        # the emulator (numpy, the models: ~0.15 s) once the scenario reads:
        # a bad one is refused before
        from rtod_tools.cosim import LockstepRig

        allow = True if (args.allow_network_scripts or args.network) else None
        from .view.record import ConsoleLog, available

        console = ConsoleLog() if (args.rrd or args.out) and available() else None   # for the recording
        rig = LockstepRig(scn, trace=True, sample_path=True, allow_network_scripts=allow,
                          console_sink=console.feed if console else None)
        if console is not None:
            console.clock = lambda: rig.t_ns
    except ScenarioError as e:
        print(f"rtod demo: {e}", file=sys.stderr)
        return 2
    except run_errors() as e:
        print(f"rtod demo: {e}", file=sys.stderr)
        return 1
    out = None
    if args.out:
        out = Path(args.out)
        try:   # before the run: a bad --out must not cost a long run
            out.mkdir(parents=True, exist_ok=True)
            (out / ".rtod-write-test").touch()
            (out / ".rtod-write-test").unlink()
        except OSError as e:
            print(f"rtod demo: cannot write to --out {out}: {e.strerror or e}", file=sys.stderr)
            return 2
    from .view.cli import check_rrd_target

    err = check_rrd_target(args.rrd)
    if err:
        print(f"rtod demo: {err}", file=sys.stderr)
        return 2
    prog = Progress(f"{scn.name}", enabled=not args.json)
    try:
        summary = rig.run(progress=prog)
    except KeyboardInterrupt:
        prog.close()
        print(f"rtod demo: interrupted at {rig.t_ns / 1e9:.1f} s of simulated time; nothing written",
              file=sys.stderr)
        return 130
    except RuntimeError as e:   # the firmware crashed (a native C++ exception, or the ELF on simavr)
        prog.close()
        print(f"rtod demo: {e}", file=sys.stderr)
        return 1
    prog.close()
    if out is not None:
        from rtod_link.atomic import OutputWriter

        w = OutputWriter()
        try:
            files = write_outputs(rig, out, args.trace_format, w, console=console)
        except (KeyboardInterrupt, OSError) as e:
            what = "interrupted" if isinstance(e, KeyboardInterrupt) else f"error: {e.strerror or e}"
            done = ", ".join(Path(p).relative_to(out).as_posix() for p in w.done.values()) or "none"
            print(f"rtod demo: {what} while writing {w.current or out}: not written (no partial file); "
                  f"complete: {done}", file=sys.stderr)
            return 130 if isinstance(e, KeyboardInterrupt) else 2
        summary["files"] = files
    if args.rrd:
        from .view.record import from_rig, write_rrd

        write_rrd(from_rig(rig, summary, console=console), args.rrd)
        summary.setdefault("files", {})["recording"] = args.rrd
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print_summary(summary)
    return 0


def write_outputs(rig, out: Path, trace_format: str = "asc", writer=None, console=None) -> dict:
    """Every output file of a run, each written to a temporary name and
    renamed (rtod_link.atomic): an interrupt or an error leaves complete
    files or none; `writer` (an OutputWriter) says which are done."""
    from rtod_link.atomic import OutputWriter

    w = writer if writer is not None else OutputWriter()
    files = write_robot_files(rig.trace, rig.robot, out, title=f"{rig.scn.name}: {rig.scn.description}",
                              duration_s=rig.t_ns / 1e9, path_xy=rig.path_xy, trace_format=trace_format, writer=w,
                              tof_threshold_us=run_tof_threshold_us(rig))
    for k, v in rig.host.save(out / "host", writer=w).items():
        files[f"host_{k}"] = v
    from .view.record import write_run_rrd

    files.update(write_run_rrd(rig, out, w, console))
    # last: a summary.json means the run's files are all there
    files["summary"] = str(out / "summary.json")
    s = rig.summary()
    s["files"] = files
    with w.file("summary", files["summary"]) as tmp:
        tmp.write_text(json.dumps(s, indent=2) + "\n")
    return files


def run_tof_threshold_us(rig) -> float | None:
    """The ToF threshold of the rig's host network (the reference backend's
    spec; None for a backend without one)."""
    from .figures import tof_threshold_us

    b = rig.host.backend
    spec = getattr(b, "spec", None)
    # the native tick loop the rig gave the backend (fast-forward on): the
    # threshold's ~200 trains in a few ms instead of ~0.1 s of Python
    return None if spec is None else tof_threshold_us(spec, mode=getattr(b, "mode", "fixed"),
                                                      accelerator=getattr(b, "accelerator", None))


def write_robot_files(trace, robot, out: Path, title: str, duration_s: float, path_xy=(),
                      trace_format: str = "asc", writer=None, tof_threshold_us: float | None = None) -> dict:
    """The emulated robot's files of a run (lockstep or real time):
    events.tsv, trace.<asc|blf>, pins.vcd and run.png, each atomically;
    `robot` is the EmulatedRobot (its pin log and arena)."""
    from rtod_link.atomic import OutputWriter
    from rtod_link.trace import write_vcd

    from .figures import run_figure

    w = writer if writer is not None else OutputWriter()
    files = {"events": str(out / "events.tsv"), "trace": str(out / f"trace.{trace_format}"),
             "pins": str(out / "pins.vcd"), "figure": str(out / "run.png")}
    with w.file("events", files["events"]) as tmp:
        trace.write_tsv(tmp)
    with w.file("trace", files["trace"]) as tmp:
        trace.write_can(tmp)
    with w.file("pins", files["pins"]) as tmp:
        write_vcd(tmp, robot.pin_log)
    world = robot.world
    with w.file("figure", files["figure"]) as tmp:
        run_figure(trace, tmp, title=title, duration_s=duration_s,
                   arena=robot.arena if world is not None and robot.arena.boxes else None, path_xy=list(path_xy),
                   tof_threshold_us=tof_threshold_us)
    return files


def print_summary(s: dict) -> None:
    print(f"scenario {s['scenario']} (seed {s['seed']}, firmware {s['firmware']} on {s['romeo_core']})")
    print(f"  sim time      {s['sim_time_s']:.1f} s   wall time {s['wall_time_s']:.2f} s "
          f"({s['speed_x_realtime']}x real time, quantum {s['quantum_ms']:g} ms)")
    print(f"  fast-forward  {'on' if s['fast_forward'] else 'off'}: {s['passes_skipped']} idle loop() passes "
          f"skipped, {s['quanta_stepped']} quanta stepped")
    print(f"  ToF messages  {s['tof_messages']}   pings {s['pings']}")
    print(f"  spikes        injected {s['injected_spikes']}, output {s['output_spikes']}, "
          f"spike-line pulses {s['spike_pulses']}")
    print(f"  robot         turns {s['turns']}, collisions {s['collisions']}, final pose {s['final_pose']}")
    low = s.get("min_decision")
    if low is not None:   # rtod_emu.decisions: how close the Romeo's decisions came to flipping
        print(f"  decisions     smallest margin {low['margin_us']:g} us ({low['kind']} #{low['index']} at "
              f"{low['t_s']:.3f} s), {len(s['decisions']['marginal'])} within the tier tolerance")
    print(f"  losses        {s['losses_total']} (data that should have arrived and did not)")
    for name, n in s["losses"].items():
        if n:
            print(f"    {name:34s} {n}")
    kept = ", ".join(f"{k} {v}" for k, v in s["bookkeeping"].items() if v)
    print(f"  bookkeeping   {kept or 'none'} (not losses)")
    if "files" in s:
        print("  wrote " + ", ".join(s["files"].values()))
