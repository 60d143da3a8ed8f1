"""`rtod emu`: the emulated robot as a UDP peer on loopback, in real time."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _addr(s: str, allow_zero_port: bool = False) -> tuple[str, int]:
    from rtod_host.config import ConfigError, parse_addr

    try:
        return parse_addr(s, "address", allow_zero_port=allow_zero_port)
    except ConfigError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _bind_addr(s: str) -> tuple[str, int]:
    return _addr(s, allow_zero_port=True)


def _positive(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {s!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {s!r}")
    return v


def register(sub) -> None:
    from .demo import add_romeo_core

    p = sub.add_parser("emu", help="run the emulated robot in real time as a UDP peer on loopback",
                       description="Both firmwares and the world paced to the wall clock; the HUZZAH32's "
                                   "WiFiUDP is a real socket, so `rtod host` in another process drives it. "
                                   "Its USB console and the Romeo's UART are pseudo-terminals.")
    p.add_argument("--scenario", default="e4_arena", help="shipped scenario name or TOML path")
    p.add_argument("--bind", type=_bind_addr, default=("127.0.0.2", 8888),
                   help="real address of the robot's UDP socket (default 127.0.0.2:8888; port 0: any free "
                        "port, reported in --ready-file)")
    p.add_argument("--host", type=_addr, default=("127.0.0.1", 8889),
                   help="real address of the host process, seen by the firmware as 192.168.4.2:8889")
    p.add_argument("--duration", type=_positive, help="stop after this many seconds (default: until Ctrl-C)")
    p.add_argument("--firmware", choices=("romeo_ble", "romeo_ble_test"), help="override the Romeo image")
    p.add_argument("--no-consoles", action="store_true", help="do not open pseudo-terminals")
    p.add_argument("--no-fast-forward", dest="fast_forward", action="store_false",
                   help="run every loop() pass of both firmwares (no idle-pass skipping)")
    add_romeo_core(p)
    p.add_argument("--status-every", type=float, default=5.0, help="status line period [s; 0: none]")
    p.add_argument("--json", action="store_true", help="print the final summary as JSON")
    p.add_argument("--out", metavar="DIR",
                   help="on exit, write the run's events.tsv, trace.asc, pins.vcd, run.png and summary.json "
                        "into DIR (the event trace is recorded only with --out)")
    p.add_argument("--random-seed", type=int, metavar="N",
                   help="seed the HUZZAH32's esp_random (its session challenges) for a reproducible run "
                        "[default: the OS's entropy, different at every start, as on the chip]")
    p.add_argument("--ready-file", metavar="FILE",
                   help="once running, write a JSON object here: the robot's address and the console ptys")
    p.add_argument("--flash-socket", metavar="PATH",
                   help="accept `rtod flash romeo --image IMAGE --emu PATH` here: the robot powers on again "
                        "with that image (a bench file's flash command against the emulator)")
    from .view.live_args import add_arguments

    add_arguments(p)
    p.set_defaults(func=run)


def _write_ready(path: str, info: dict) -> None:
    import os

    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w") as f:
        json.dump(info, f)
    os.replace(tmp, path)   # readers never see half a file


def _write_outputs(rt, scn, out: Path) -> dict | None:
    """The real-time run's files (as `rtod demo --out` writes them, without
    the host's: that is another process); None after an error, said."""
    from rtod_link.atomic import OutputWriter

    from .demo import write_robot_files

    w = OutputWriter()
    try:
        files = write_robot_files(rt.trace, rt.robot, out, title=f"{scn.name} (real time): {scn.description}",
                                  duration_s=rt.t_ns / 1e9, writer=w)
        files["summary"] = str(out / "summary.json")
        with w.file("summary", files["summary"]) as tmp:
            tmp.write_text(json.dumps({**rt.summary(), "files": files}, indent=2) + "\n")
    except OSError as e:
        print(f"rtod emu: error while writing {w.current or out}: {e.strerror or e} (no partial file)",
              file=sys.stderr)
        return None
    return files


def run(args: argparse.Namespace) -> int:
    from rtod_emu.models import UdpBindError
    from rtod_emu.realtime import RealtimeRobot

    from .demo import run_errors
    from rtod_emu.scenario import Scenario, ScenarioError

    try:
        scn = Scenario.load(args.scenario)
        if args.firmware:
            scn = scn.with_overrides(firmware=args.firmware)
        if not args.fast_forward:
            scn = scn.with_overrides(fast_forward=False)
        if args.romeo_core:
            scn = scn.with_overrides(romeo_core=args.romeo_core)
    except ScenarioError as e:
        print(f"rtod emu: {e}", file=sys.stderr)
        return 2
    if args.status_every < 0:
        print("rtod emu: --status-every must be >= 0", file=sys.stderr)
        return 2
    from .view.live_args import check_args

    if check_args(args):
        print(f"rtod emu: {check_args(args)}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else None
    if out is not None:
        try:   # before the run: a bad --out must not cost a run
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            print(f"rtod emu: cannot write to --out {out}: {e.strerror or e}", file=sys.stderr)
            return 2
    try:
        rt = RealtimeRobot(scn, bind=args.bind, host_real=args.host, consoles=not args.no_consoles,
                           trace=out is not None or args.view, flash_socket=args.flash_socket,
                           random_seed=args.random_seed)
    except (UdpBindError, ScenarioError, ValueError) as e:
        print(f"rtod emu: {e}", file=sys.stderr)
        return 2
    except run_errors() as e:
        print(f"rtod emu: {e}", file=sys.stderr)
        return 1
    from .view.live import ViewError, open_from_args

    try:
        live = open_from_args(args, scn.name, "rtod emu")
    except ViewError as e:
        rt.close()
        print(f"rtod emu: {e}", file=sys.stderr)
        return 2
    if live is not None:
        live.follow_trace(rt.trace, world=rt.robot.world, arena=rt.robot.arena if rt.robot.world else None)
        live.start()
    try:
        bound = rt.port.address
        print(f"rtod emu: {scn.name} ({scn.firmware} + huzzah32), UDP {bound[0]}:{bound[1]}, "
              f"host expected at {args.host[0]}:{args.host[1]}", file=sys.stderr)
        for name, path in rt.summary()["consoles"].items():
            print(f"rtod emu: {name} serial port {path}", file=sys.stderr)
        if rt.flash_path:
            print(f"rtod emu: flash socket {rt.flash_path} (rtod flash romeo --image IMAGE --emu "
                  f"{rt.flash_path})", file=sys.stderr)
        sys.stderr.flush()
        def ready(t0_ns):
            if args.ready_file:   # written once paced: t0 is the robot's power-on (time.perf_counter_ns)
                _write_ready(args.ready_file, {"robot": list(rt.port.address), "host": list(args.host),
                                               "consoles": rt.summary()["consoles"], "scenario": scn.name,
                                               "firmware": scn.firmware, "flash_socket": rt.flash_path,
                                               "t0_monotonic_ns": t0_ns})

        def status(s):
            print(f"[{s['sim_time_s']:8.1f} s] udp in {s['udp_in']} out {s['udp_out']} "
                  f"pulses {s['spike_pulses']} turns {s['turns']} collisions {s['collisions']} "
                  f"behind {s['behind_quanta']}", file=sys.stderr, flush=True)

        def slipped(t_ns, lag_ns):
            print(f"rtod emu: warning: falling behind real time: {lag_ns / 1e6:.1f} ms late at "
                  f"t={t_ns / 1e9:.1f} s (the host sees the robot's datagrams that much later; "
                  f"`behind` in the status counts such quanta)", file=sys.stderr, flush=True)

        rt.on_slip = slipped
        try:
            summary = rt.run(args.duration, status=None if (args.json or args.status_every == 0) else status,
                             status_every_s=args.status_every or 5.0, on_start=ready)
        except RuntimeError as e:   # the firmware crashed
            print(f"rtod emu: {e}", file=sys.stderr)
            return 1
    finally:
        rt.close()
        if live is not None:
            live.close()
    if out is not None:
        files = _write_outputs(rt, scn, out)
        if files is None:
            return 1
        summary["files"] = files
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        status(summary)
    return 0
