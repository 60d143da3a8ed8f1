"""`rtod record` and `rtod replay` (docs/replay.md)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..cli_emu import _addr, _bind_addr

TARGETS = ("emu", "emu-rt", "bench")


def register(sub) -> None:
    r = sub.add_parser("record", help="record a run's stimulus and behaviour into a .rtodrec file",
                       description="Runs a scenario and records everything that entered the firmware from outside "
                                   "(echoes, datagrams, WiFi link events, spike-line pulses) with its instants, and "
                                   "the run's event trace, for `rtod replay`. --target emu: the lockstep emulator "
                                   "(exact); bench: the real robot through the bench code (host trace, HUZZAH32 "
                                   "console, the test build's TLM_RAW); emu-rt: the bench code against `rtod emu` "
                                   "started for the scenario.")
    r.add_argument("--target", choices=TARGETS, default="emu")
    r.add_argument("--scenario", default="e4_arena", help="shipped scenario name or TOML path [e4_arena]")
    r.add_argument("--duration", type=float, help="seconds to record (default: the scenario's)")
    r.add_argument("--seed", type=int, help="override the scenario's seed")
    r.add_argument("--firmware", choices=("romeo_ble", "romeo_ble_test"),
                   help="override the Romeo image (bench and emu-rt need romeo_ble_test for TLM_RAW)")
    r.add_argument("--no-fast-forward", dest="fast_forward", action="store_false",
                   help="emu: step every quantum and run every loop() pass")
    r.add_argument("--robot", type=_addr, default=("192.168.4.1", 8888), help="bench: the robot's address")
    r.add_argument("--bind", type=_bind_addr, default=("0.0.0.0", 8889), help="bench: where the host listens")
    r.add_argument("--console", help="bench: the HUZZAH32's USB console port (for its WiFi link events)")
    r.add_argument("--note", default="", help="a line saying why the recording was made")
    r.add_argument("--out", required=True, help="the recording to write (NAME.rtodrec)")
    r.add_argument("--json", action="store_true", help="print the recording's summary as JSON")
    r.add_argument("--rrd", metavar="FILE", help="--target emu: also write the run as a Rerun recording (docs/view.md)")
    r.set_defaults(func=record)

    p = sub.add_parser("replay", help="replay a recording into firmware builds and diff the behaviour",
                       description="Drives each board's inputs from the recording in virtual time (the recorded "
                                   "echoes are the sensor: no arena, no sensor model). --loop open: the HUZZAH32 "
                                   "gets the recorded datagrams; closed: the host stack runs live and answers what "
                                   "the replayed robot sends. With --against, compares the replay's outputs with "
                                   "that recording's: exit 0 when they match within --tolerance-us, 1 with a "
                                   "report when they differ, 2 when something could not run.")
    p.add_argument("recording", help="a .rtodrec file")
    p.add_argument("--romeo-image", metavar="IMG",
                   help="romeo_ble / romeo_ble_test, a sketch folder (built as a variant of the recorded image), or "
                        "a built native module (default: this tree's build of the recorded image)")
    p.add_argument("--huzzah-image", metavar="IMG", help="huzzah32 / huzzah32_sta, a sketch folder or a module")
    p.add_argument("--romeo-core", choices=("native", "simavr"), default="native",
                   help="the Romeo's tier: native (the rig's Arduino core); simavr needs issue 9's tier")
    p.add_argument("--loop", choices=("open", "closed"), default="open",
                   help="open: the recorded datagrams into the HUZZAH32; closed: the host live [open]")
    p.add_argument("--spike-line", choices=("live", "recorded"),
                   help="the Romeo's spike input: the HUZZAH32's pulses (live) or the recorded ones "
                        "(default: the recording's choice; bench recordings: recorded)")
    p.add_argument("--against", metavar="RECORDING", help="compare with this recording (usually the same file)")
    p.add_argument("--tolerance-us", type=float, metavar="T",
                   help="largest time offset of matching events, us (default: the recording's; 0 for emu)")
    p.add_argument("--kinds", nargs="+", metavar="KIND", help="event kinds to compare (default: the robot's "
                                                             "outputs, and the host's in closed loop)")
    p.add_argument("--no-fast-forward", dest="fast_forward", action="store_false",
                   help="step every quantum and run every loop() pass (same result, slower)")
    p.add_argument("--out", help="folder for events.tsv, summary.json, report.txt, pins.vcd, divergence.png")
    p.add_argument("--max-diffs", type=int, default=10, help="differences listed in the report [10]")
    p.add_argument("--rrd", metavar="FILE", help="write the replayed run as a Rerun recording, its first "
                                                 "divergence at replay/divergence (docs/view.md)")
    p.add_argument("--json", action="store_true", help="print the summary (and the comparison) as JSON")
    p.set_defaults(func=run_replay)


# ------------------------------------------------------------------ record
def record(args) -> int:
    from rtod_emu.scenario import ScenarioError

    from ..demo import scenario_from_args
    from .recording import SUFFIX, RecordingError

    out = Path(args.out)
    if out.suffix != SUFFIX:
        print(f"rtod record: --out must end in {SUFFIX}, got {out}", file=sys.stderr)
        return 2
    from ..view.cli import check_rrd_target

    err = check_rrd_target(args.rrd) or (f"--rrd is for --target emu, not {args.target}"
                                         if args.rrd and args.target != "emu" else None)
    if err:
        print(f"rtod record: {err}", file=sys.stderr)
        return 2
    try:
        scn = scenario_from_args(args, **({"firmware": args.firmware} if args.firmware else {}))
    except ScenarioError as e:
        print(f"rtod record: {e}", file=sys.stderr)
        return 2
    try:
        if args.target == "emu":
            from .record import record_emu

            def rrd(rig):
                from ..view.record import from_rig, write_rrd

                write_rrd(from_rig(rig), args.rrd)

            rec = record_emu(scn, fast_forward=args.fast_forward, name=out.stem, note=args.note,
                             on_run=rrd if args.rrd else None)
        else:
            from ..rig import RigError
            from .bench import BenchRecordError, record_bench, record_emu_rt

            try:
                if args.target == "emu-rt":
                    rec = record_emu_rt(scn, name=out.stem, note=args.note)
                else:
                    rec = record_bench(scn, robot=args.robot, bind=args.bind, console=args.console,
                                       name=out.stem, note=args.note)
            except (RigError, BenchRecordError) as e:
                print(f"rtod record: {e}", file=sys.stderr)
                return 2
        rec.save(out)
    except (ScenarioError, RecordingError, OSError) as e:
        print(f"rtod record: {e}", file=sys.stderr)
        return 2
    s = rec.summary()
    if args.json:
        print(json.dumps(dict(s, file=str(out), **({"recording": args.rrd} if args.rrd else {})), indent=2))
    else:
        print(f"{out}: {s['target']} recording of {s['scenario']}, {s['duration_s']:g} s: {s['pings']} pings, "
              f"{s['udp_in']} datagrams in, {s['wifi_events']} WiFi events, {s['spikes']} spike pulses, "
              f"{s['events']} trace events ({out.stat().st_size / 1024:.0f} KiB)")
    return 0


# ------------------------------------------------------------------ replay
def run_replay(args) -> int:
    from rtod_link.trace import write_vcd

    from . import replay_and_diff
    from .recording import Recording, RecordingError
    from .replayer import ReplayError, replay

    try:
        rec = Recording.load(args.recording)
        ref = Recording.load(args.against) if args.against else None
        if args.tolerance_us is not None and args.tolerance_us < 0:
            raise ValueError("--tolerance-us must be >= 0")
        out = Path(args.out) if args.out else None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
        from ..view.cli import check_rrd_target

        if check_rrd_target(args.rrd):
            raise ValueError(check_rrd_target(args.rrd))
        kw = dict(romeo_image=args.romeo_image, huzzah_image=args.huzzah_image, romeo_core=args.romeo_core,
                  loop=args.loop, spike_line=args.spike_line, fast_forward=args.fast_forward)
        if ref is None:
            run, result = replay(rec, **kw), None
        else:
            result = replay_and_diff(rec, ref, kinds=args.kinds, tolerance_us=args.tolerance_us, **kw)
            run = result.run
    except (RecordingError, ReplayError, ValueError, OSError) as e:
        print(f"rtod replay: {e}", file=sys.stderr)
        return 2
    summary = dict(run.summary)
    if result is not None:
        summary["comparison"] = result.diff.as_dict(max_diffs=args.max_diffs)
    if out is not None:
        files = {"events": str(run.trace.write_tsv(out / "events.tsv")),
                 "pins": str(write_vcd(out / "pins.vcd", run.pin_log))}
        if result is not None:
            (out / "report.txt").write_text(result.report(args.max_diffs) + "\n")
            files["report"] = str(out / "report.txt")
            fig = result.figure(out / "divergence.png")
            if fig is not None:
                files["figure"] = str(fig)
        summary["files"] = files
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.rrd:
        from ..view.record import from_replay, write_rrd

        summary.setdefault("files", {})["recording"] = str(write_rrd(from_replay(run, result), args.rrd))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        e = summary["echo_replay"]
        print(f"replayed {args.recording} ({args.loop} loop, spike line {summary['spike_line']}): "
              f"{summary['sim_time_s']:g} s in {summary['cpu_s']:.2f} s CPU; romeo "
              f"{summary['boards']['romeo']['image']} {summary['boards']['romeo']['firmware_id']}, huzzah32 "
              f"{summary['boards']['huzzah32']['image']} {summary['boards']['huzzah32']['firmware_id']}; "
              f"{e['pings']} pings, {e['unrecorded']} beyond the recording, {e['trig_moved']} off their "
              f"recorded instant")
        if result is not None:
            print(result.diff.report(args.max_diffs))
        if "files" in summary:
            print("  wrote " + ", ".join(summary["files"].values()))
    if result is None:
        return 0
    return 0 if result.ok else 1
