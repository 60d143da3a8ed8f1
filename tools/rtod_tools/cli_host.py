"""`rtod host`: the host stack in real time against a robot (real or emulated).

Exit codes: 0 run finished (duration reached or stopped with Ctrl-C),
2 configuration / backend / socket error (message on stderr).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from typing import TYPE_CHECKING

from rtod_host import config as hconfig
from rtod_host.config import ConfigError, HostConfig

# the host stack (rtod_host.link, .runtime: numpy, the SNN) is imported by
# run(), once the command line and the configuration read: a bad one is
# refused without it (~0.1 s of CPU; tools/tests/test_bad_inputs.py)
if TYPE_CHECKING:
    from rtod_host.runtime import HostStack, RealtimeRunner


class HostError(Exception):
    """A clear, user-facing error: printed, exit status 2."""


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "host", help="run the host stack (ToF in, SNN, spikes out) against a robot",
        description="Receive ToF datagrams from the robot, rate-code them into the live injector, run the "
                    "SNN one 1 ms tick at a time in real time, send every output spike back over UDP.")
    add_arguments(p)
    p.set_defaults(func=run)
    return p


def _mask(s: str) -> int:
    """An integer in any base Python reads (7, 0x07, 0b111)."""
    try:
        return int(s, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer mask such as 3 or 0x07, got {s!r}") from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="host TOML file (keys: rtod_host/default_host.toml)")
    p.add_argument("--robot", metavar="IP:PORT", help="robot (bridge) address [192.168.4.1:8888]")
    p.add_argument("--bind", metavar="IP:PORT", help="local address to listen on [0.0.0.0:8889]")
    p.add_argument("--accept-any-port", action="store_true", default=None,
                   help="accept datagrams from any source port of the robot IP")
    p.add_argument("--backend", metavar="NAME", help="SNN backend [reference]")
    p.add_argument("--mode", choices=hconfig.BACKEND_MODES, help="reference backend arithmetic [fixed]")
    p.add_argument("--network", metavar="FILE",
                   help="network TOML, or a PyNN network script (.py; run it with --backend pynn-rtod) [built-in]")
    p.add_argument("--duration", metavar="S", type=float, help="run for S seconds [0: until Ctrl-C]")
    p.add_argument("--out", metavar="DIR", help="write summary.json, timelines.npz and the host trace (host_events.tsv, host_trace.asc) into DIR")
    p.add_argument("--status-every", metavar="S", type=float, help="seconds between status lines [5; 0: none]")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--synth-tof", metavar="US", type=int,
                   help="test-build robot: send CMD_SYNTH fixed ToF US at start")
    g.add_argument("--synth-ramp", metavar="A,B,STEP",
                   help="test-build robot: send CMD_SYNTH triangle ramp A->B->A, STEP us per ping, at start")
    p.add_argument("--telemetry", metavar="MASK", type=_mask,
                   help="test-build robot: send CMD_TELEMETRY MASK at start (0x01 spikes, 0x02 motor, 0x04 sent, 0x08 raw echoes)")
    p.add_argument("--key-file", metavar="FILE",
                   help="datagram authentication key (the bridge's RTOD_LINK_KEY) [none: unauthenticated]")
    p.add_argument("--json", action="store_true", help="print the final summary as JSON (status lines go to stderr)")
    from rtod_tools.view.live_args import add_arguments as add_view_arguments

    add_view_arguments(p)   # --view [--web]: the live view (docs/view.md)


# ---------------------------------------------------------------- pieces

def make_config(args) -> HostConfig:
    return hconfig.load(
        args.config,
        robot=args.robot, bind=args.bind, backend=args.backend, mode=args.mode, network=args.network,
        duration_s=args.duration, out_dir=args.out, status_every_s=args.status_every,
        accept_any_port=args.accept_any_port, key_file=args.key_file)


def check_out_dir(path: str) -> None:
    """--out must be writable before the run starts (not found out after it)."""
    import os
    from pathlib import Path

    p = Path(path)
    probe = p / f".rtod-write-test-{os.getpid()}"
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe.touch()
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"--out {path}: cannot write there: {e.strerror or e}") from None


def build_backend(cfg: HostConfig):
    """The configured backend from rtod_host.snn; HostError when it or its
    dependencies are missing or the network file is bad."""
    try:
        from rtod_host import snn
        make_backend = snn.make_backend
        load_network = snn.load_network
    except (ImportError, AttributeError) as e:
        raise HostError(f"SNN backends are not available (rtod_host.snn.make_backend/load_network: {e})") from None
    try:
        spec = load_network(cfg.network_file or None, cfg.network_overrides or None)
    except Exception as e:  # noqa: BLE001 - any failure here is a user-facing config problem
        where = cfg.network_file or "built-in network"
        raise HostError(f"cannot load network ({where}): {e}") from None
    opts = dict(cfg.backend_options)
    if cfg.backend in ("reference", "pynn-rtod"):
        opts.setdefault("mode", cfg.mode)
    try:
        return make_backend(cfg.backend, spec, **opts)
    except ImportError as e:
        raise HostError(f"backend {cfg.backend!r} is not available: a dependency is missing ({e})") from None
    except Exception as e:  # noqa: BLE001
        raise HostError(f"cannot create backend {cfg.backend!r}: {type(e).__name__}: {e}") from None


def parse_synth(args) -> tuple[int, int, int, int] | None:
    from rtod_link.protocol import SynthMode
    if args.synth_tof is not None:
        if not 0 <= args.synth_tof <= 0xFFFF:
            raise ConfigError(f"--synth-tof: {args.synth_tof} is not a u16 ToF in us")
        return (SynthMode.FIXED, args.synth_tof, 0, 0)
    if args.synth_ramp is not None:
        parts = args.synth_ramp.split(",")
        try:
            a, b, step = (int(x) for x in parts)
        except ValueError:
            raise ConfigError(f"--synth-ramp: expected A,B,STEP (integers, us), got {args.synth_ramp!r}") from None
        if not all(0 <= v <= 0xFFFF for v in (a, b, step)) or step == 0:
            raise ConfigError(f"--synth-ramp: A, B must be u16 and STEP 1..65535, got {args.synth_ramp!r}")
        return (SynthMode.TRIANGLE, a, b, step)
    return None


# a host with no session this long says so (rig choice: 20 SESSION_OPEN retries)
ALONE_WARN_MS = 2000
CHECK_S = 0.5   # how often the run checks it (and whether a status line is due)


def alone_message(link) -> str:
    r = link.robot
    return (f"no answer from the robot at {r[0]}:{r[1]} (no session: is the robot on, this PC on its network, "
            f"--robot and --bind right?)")


def status_line(stack: HostStack, runner: RealtimeRunner | None, wall_s: float) -> str:
    c = stack.link.counters()
    m = sum(c["malformed"].values())
    last = f"{stack.last_tof}us" if stack.last_tof is not None else "-"
    s = (f"[{wall_s:7.1f}s] tick={stack.t_ms} tof_rx={len(stack.tof_t)} last_tof={last} "
         f"inj={len(stack.inj_t)} out={len(stack.out_t)} drops={c['dropped']} "
         f"(foreign {c['foreign']}, malformed {m}, auth {sum(c['auth'].values())}, dup {c['duplicate']}, "
        f"stale {c['stale']}, old session {c['old_session']}) lost={c['lost']} reordered={c['reordered']} "
        f"session={'open' if c['session_open'] else 'opening'}")
    if not c["session_open"] and c["sessions_opened"] == 0 and stack.t_ms >= ALONE_WARN_MS:
        s += f" (no answer from the robot at {stack.link.robot[0]}:{stack.link.robot[1]})"
    elif stack.link.peer_silent_ms() >= ALONE_WARN_MS:
        s += f" (robot silent {stack.link.peer_silent_ms() / 1e3:.1f} s)"
    if runner is not None:
        ls = runner.lateness_so_far()
        if ls["lateness_p50_us"] is not None:
            s += (f" late p50/p99/max={ls['lateness_p50_us']:.0f}/{ls['lateness_p99_us']:.0f}/"
                  f"{ls['lateness_max_us']:.0f}us late_ticks={ls['late_ticks']}")
    return s


def final_text(result: dict) -> str:
    st, run = result["stack"], result["run"]
    c = st["link"]
    lines = [
        f"host: {run['ticks']} ticks in {run['wall_s']:.2f} s (stopped by {run['stopped_by']}), "
        f"backend {st['backend']}, robot {st['robot']}",
        f"  ToF received {st['tof_received']} (last {st['last_tof_us']}), injected {st['injected']}, "
        f"output spikes {st['output_spikes']}",
        f"  link: rx {c['rx_datagrams']}, accepted {c['accepted']}, dropped {c['dropped']} "
        f"(foreign {c['foreign']}, duplicate {c['duplicate']}, stale {c['stale']}, malformed "
        + (", ".join(f"{k} {v}" for k, v in c["malformed"].items() if v) or "0") + ", auth "
        + (", ".join(f"{k} {v}" for k, v in c["auth"].items() if v) or "0")
        + f", old session {c['old_session']}), reordered {c['reordered']}, lost {c['lost']}, "
        f"tx spikes {c['tx_spikes']} (not sent, no session: {c['spikes_no_session']}; sent, robot silent: "
        f"{c['tx_no_peer']}), "
        f"sessions opened {c['sessions_opened']}",
        f"  tick lateness p50 {run['lateness_p50_us']} us, p99 {run['lateness_p99_us']} us, "
        f"max {run['lateness_max_us']} us, late ticks {run['late_ticks']}",
    ]
    if result.get("files"):
        lines.append("  wrote " + ", ".join(result["files"].values()))
    return "\n".join(lines)


# ---------------------------------------------------------------- main

def run(args, backend_factory=None) -> int:
    err = sys.stderr
    from rtod_tools.view.live_args import check_args as check_view_args

    if hasattr(args, "view") and check_view_args(args):   # before binding: --view/--web (docs/view.md)
        print(f"rtod host: error: {check_view_args(args)}", file=err)
        return 2
    try:
        cfg = make_config(args)
        synth = parse_synth(args)
        if args.telemetry is not None and not 0 <= args.telemetry <= 0xFF:
            raise ConfigError(f"--telemetry: mask {args.telemetry} is not a u8")
        key = cfg.link_key()
        if cfg.out_dir:
            check_out_dir(cfg.out_dir)
        backend = (backend_factory or build_backend)(cfg)
    except (ConfigError, HostError) as e:
        print(f"rtod host: error: {e}", file=err)
        return 2
    from rtod_host.link import RobotLink, UdpTransport
    from rtod_host.runtime import HostStack, RealtimeRunner

    try:
        transport = UdpTransport(cfg.bind)
    except OSError as e:
        backend.close()
        print(f"rtod host: error: cannot bind UDP {cfg.bind_ip}:{cfg.bind_port}: {e.strerror or e}", file=err)
        return 2

    if key is None:
        print("rtod host: warning: no link key (link.key_file / --key-file): datagrams are NOT authenticated; "
              "anyone who can reach the robot's network can send it spikes and commands", file=err, flush=True)
    link = RobotLink(transport, cfg.robot, accept_any_port=cfg.accept_any_port, key=key)
    stack = HostStack(link, backend, max_datagrams_per_tick=cfg.max_datagrams_per_tick,
                      rx_budget_us=cfg.rx_budget_us)
    runner = RealtimeRunner(stack, spin_ns=cfg.spin_us * 1000)
    from rtod_tools.view.live import ViewError, open_from_args

    try:   # off the tick path: a thread reads the stack's timelines (rtod_tools/view/live.py)
        live = open_from_args(args, "host", "rtod host") if hasattr(args, "view") else None
    except ViewError as e:
        stack.close()
        print(f"rtod host: error: {e}", file=err)
        return 2
    if live is not None:
        live.follow_host(stack)
        live.start()
    status_out = err if args.json else sys.stdout
    local = transport.local_addr
    print(f"rtod host: listening on {local[0]}:{local[1]}, robot {cfg.robot_ip}:{cfg.robot_port}, "
          f"backend {getattr(backend, 'name', cfg.backend)}"
          + (f", {cfg.duration_s:g} s" if cfg.duration_s else ", until Ctrl-C"), file=status_out, flush=True)

    def send_commands():
        if synth is not None:
            link.send_synth(*synth)
        if args.telemetry is not None:
            link.send_telemetry(args.telemetry)

    # The protocol has no acknowledgement: send the commands at start and
    # once more when the robot is first heard (it may have been booting).
    send_commands()
    if synth is not None or args.telemetry is not None:
        def on_first_message(_T, _msg):
            stack.on_message = None
            send_commands()
        stack.on_message = on_first_message

    t_start = time.monotonic()
    next_status = [cfg.status_every_s or None]
    warned = [False]

    def status(st, rn):
        # called every CHECK_S: the warning when alone, the status line at its own period
        wall = time.monotonic() - t_start
        if not warned[0] and st.link.sessions_opened == 0 and st.t_ms >= ALONE_WARN_MS:
            warned[0] = True
            print(f"rtod host: warning: {alone_message(st.link)}", file=err, flush=True)
        if next_status[0] is not None and wall >= next_status[0]:
            next_status[0] += cfg.status_every_s
            print(status_line(st, rn, wall), file=status_out, flush=True)

    try:
        stats = runner.run(duration_s=cfg.duration_s or None, status=status, status_every_s=CHECK_S)
        result = {
            "run": stats.as_dict(),
            "stack": stack.summary(),
            "config": cfg.as_toml_dict(),
            "local_addr": f"{local[0]}:{local[1]}",
            "synth_sent": list(map(int, synth)) if synth else None,
        }
        if cfg.out_dir:
            try:
                result["files"] = stack.save(cfg.out_dir, extra={"run": result["run"], "config": result["config"]})
            except OSError as e:
                print(f"rtod host: error: cannot write {cfg.out_dir}: {e}", file=err)
                return 2
    finally:
        stack.close()
        if live is not None:
            live.close()
    if args.json:
        print(json.dumps(result, indent=2, default=str))
    else:
        print(final_text(result))
    if link.sessions_opened == 0:
        print(f"rtod host: error: {alone_message(link)} during the whole run", file=err, flush=True)
        return 1
    return 0


def main(argv: list[str] | None = None, backend_factory=None) -> int:
    """Standalone entry (`python -m rtod_tools.cli_host`); `rtod host` is the usual one."""
    p = argparse.ArgumentParser(prog="rtod host")
    add_arguments(p)
    args = p.parse_args(argv)
    return run(args, backend_factory=backend_factory)


if __name__ == "__main__":
    sys.exit(main())
