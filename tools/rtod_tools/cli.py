"""`rtod`: one entry point; each subcommand lives in the module that owns it.

A subcommand module exposes `register(subparsers)`, which adds its parser and
sets `func` (called with the parsed args, returns an exit code). This file
only lists the modules and the command names each registers; it knows
nothing else about them.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# Each top-level command and the module whose register() adds it, in the
# order `rtod --help` lists them. A command line imports only its command's
# module (issue 25: a command imported all fourteen, numpy and the emulator
# with them, ~0.1-0.25 s of CPU in each of the suite's ~120 rtod processes
# and in every user's `rtod sketch build`); tools/tests/test_cli_commands.py
# checks this table against what each module registers.
COMMANDS = {
    "snn": "rtod_host.cli_snn",
    "host": "rtod_tools.cli_host",
    "flash": "rtod_tools.flash",
    "demo": "rtod_tools.demo",
    "threshold": "rtod_tools.threshold",
    "conformance": "rtod_tools.conformance",
    "emu": "rtod_tools.cli_emu",
    "trace": "rtod_tools.cli_trace",
    "record": "rtod_tools.replay.cli",
    "replay": "rtod_tools.replay.cli",
    "sweep": "rtod_tools.sweep",
    "console": "rtod_tools.cli_console",
    "sketch": "rtod_tools.cli_sketch",
    "coverage": "rtod_tools.coverage.cli",
    "view": "rtod_tools.view.cli",
}
SUBCOMMAND_MODULES = list(dict.fromkeys(COMMANDS.values()))


def version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("spiking-rtod-rig")
    except PackageNotFoundError:
        return "unknown (not installed)"


class _Version(argparse.Action):
    """`rtod --version`, looked up only when asked: the package metadata
    lookup is ~40 ms of CPU, an eighth of a short command's start, and the
    suite starts hundreds of rtod processes (docs/ci.md)."""

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"rtod (spiking-rtod-rig) {version()}")     # stdout, as argparse's own version action
        parser.exit()


class _Parser(argparse.ArgumentParser):
    """A bad command line is one line on stderr (`rtod X: error: ...`, exit
    2), as every other bad input; `rtod X --help` has the usage."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def modules_for(argv: list[str]) -> list[str]:
    """The subcommand modules a parse of argv needs: its command's alone when
    the first word that is not `--version` names one; none for `--version`
    (argparse acts on it where it stands, before any command); every module
    otherwise (`rtod`, `-h`/`--help`, an abbreviated option, `--`, an unknown
    word), so the help, the list of commands and the "invalid choice" error
    are the whole parser's."""
    for word in argv:
        if word == "--version":
            return []
        if word in COMMANDS:
            return [COMMANDS[word]]
        return SUBCOMMAND_MODULES
    return SUBCOMMAND_MODULES


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser for argv (its command's module imported only), or with no
    argv the whole parser, every subcommand module imported."""
    parser = _Parser(prog="rtod", description="spiking-rtod-rig: robot, emulator and host tools")
    parser.add_argument("--version", action=_Version, nargs=0, help="show the rig's version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES if argv is None else modules_for(argv):
        importlib.import_module(name).register(sub)
    return parser


def _leaf_parser(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.ArgumentParser:
    """The innermost subcommand parser named in argv (for its usage line)."""
    p = parser
    for word in argv:
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or word not in subs[0].choices:
            if subs and not word.startswith("-"):
                break
            continue
        p = subs[0].choices[word]
    return p


def main(argv: list[str] | None = None) -> int:
    terminated = _sigterm_as_interrupt()
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        parser = build_parser(argv)   # imports the command's module: an interrupt may come here already
        args, extra = parser.parse_known_args(argv)
        if extra:
            # report an unknown flag against the subcommand it was given to
            _leaf_parser(parser, argv).error(f"unrecognized arguments: {' '.join(extra)}")
        if not getattr(args, "func", None):
            # `rtod`, or a command with no action of its own (`rtod coverage`):
            # the whole parser's help, every command listed
            build_parser().print_help()
            return 2
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return _interrupted_code(terminated)
    except Exception as e:
        # an interrupt that lands inside machinery which wraps what it raises
        # comes out as another exception: an extension module's
        # initialisation (its ImportError "initialization failed"), a class
        # body's __set_name__ while a module is imported (RuntimeError "Error
        # calling __set_name__", the KeyboardInterrupt its cause: seen in
        # matplotlib's import on a clean clone's CI). Once a signal came, the
        # command was interrupted, not broken
        if terminated and (isinstance(e, ImportError) or _caused_by_interrupt(e)):
            return _interrupted_code(terminated)
        raise


def _caused_by_interrupt(e: BaseException) -> bool:
    """A KeyboardInterrupt among the exceptions that led to e (its causes
    and contexts)."""
    seen: set[int] = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def _interrupted_code(got: list) -> int:
    import signal

    return 143 if signal.SIGTERM in got else 130


def _sigterm_as_interrupt() -> list:
    """SIGTERM ends a command the way Ctrl-C does (KeyboardInterrupt), so
    its cleanup runs: no temporary file left behind by demo, record, trace
    convert, sweep. Commands with their own handlers (rtod emu, rtod host:
    stop_on_signals) replace it while they run. Returns a list that holds
    the signals (SIGTERM, and SIGINT where Python's default handler had it)
    once they came."""
    import signal
    import threading

    got: list = []
    if threading.current_thread() is not threading.main_thread():
        return got
    if signal.getsignal(signal.SIGTERM) not in (signal.SIG_DFL, None):
        return got

    def on_term(signum, _frame):
        if signum not in got:
            got.append(signum)
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, on_term)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, on_term)   # Ctrl-C as before, and remembered

    def unraisable(u, default=sys.unraisablehook):
        # the interrupt came while Python ran a __del__ (a ZipFile's, in a
        # garbage collection): raised there, Python prints it and carries
        # on, so the command would run to its end with a traceback on
        # stderr. Deliver it again a moment later, from a thread: raised from
        # here it would land in this hook (and a threading.Thread's start
        # waits, so there too); a second landing in a __del__ comes back here.
        if isinstance(u.exc_value, KeyboardInterrupt):
            import _thread
            import time

            def again(signum=signal.SIGTERM if signal.SIGTERM in got else signal.SIGINT):
                time.sleep(0.005)
                _thread.interrupt_main(signum)
            _thread.start_new_thread(again, ())
            return
        default(u)
    sys.unraisablehook = unraisable
    return got


if __name__ == "__main__":
    sys.exit(main())
