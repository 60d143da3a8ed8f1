"""The pytest side of the bench (loaded by rtod_tools.pytest_plugin):
`--rig-env`, `--rig-initial-state`, `--rig-romeo-image`,
`--rig-bridge-image`, `--rig-flash-if-mismatch`, `--rig-shard`, the
`rig_strategy` fixture and the `rig_state(name)` marker (docs/plugin.md)."""
from __future__ import annotations

import re
import zlib
from pathlib import Path

import pytest

from .benchfile import BenchEnv, BenchFileError, load
from .strategy import STATES, BenchStrategy, StrategyError, is_image_file

DEFAULT_ROBOT = "192.168.4.1:8888"
DEFAULT_BIND = "0.0.0.0:8889"
DEFAULT_CONSOLE_BAUD = 115200


def pytest_addoption(parser):
    g = parser.getgroup("rtod-rig")
    g.addoption("--rig-env", default=None, metavar="FILE",
                help="bench: the bench file (TOML: robot and bind address, consoles, reset and power methods, "
                     "images, flash command; docs/plugin.md); --rig-* options override it")
    g.addoption("--rig-initial-state", default=None, choices=STATES,
                help="bench: the state the bench is brought to before the first test (default flashed: the "
                     "firmware ids checked once); every rig test then starts from `session` (reset, fresh)")
    g.addoption("--rig-romeo-image", default=None, metavar="IMAGE",
                help="the Romeo's firmware under test for every rig test: an image name (romeo_ble, "
                     "romeo_ble_test), a sketch folder, or on bench an ELF/hex/bin to flash")
    g.addoption("--rig-bridge-image", default=None, metavar="IMAGE",
                help="the HUZZAH32's firmware under test (an image name, or on bench a file to flash)")
    g.addoption("--rig-flash-if-mismatch", action="store_true", default=False,
                help="bench: when a board does not run the firmware under test, flash it (the bench file's "
                     "flash command, default `rtod flash`) and check again, instead of stopping")
    g.addoption("--rig-shard", default=None, metavar="K/N",
                help="run only shard K of N (1 <= K <= N) of the collected tests: a stable split by test id, "
                     "the same on every machine")


def pytest_configure(config):
    config.addinivalue_line("markers", "rig_state(name): the bench state the test starts from "
                                       f"({', '.join(STATES)}; bench only, through rig_strategy)")


def pytest_report_header(config):
    o = getattr(config, "_rtod_rig", None)
    if o is None or o.target != "bench":
        return None
    env = o.env
    imgs = ", ".join(f"{b}={i}" for b, i in sorted(env.images.items())) or "the scenarios'"
    return (f"rtod rig bench: {env.source}, reset {env.reset}, power {env.power}, initial state "
            f"{o.initial_state}, images {imgs}, flash if mismatch {'on' if o.flash_if_mismatch else 'off'}")


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    opts = getattr(config, "_rtod_rig", None)
    st = getattr(opts, "strategy", None)
    for cmd in getattr(st, "flashed", []):
        terminalreporter.write_line(f"rtod rig: flashed because the firmware under test differed: $ {cmd}")


def _shard(value: str | None) -> tuple[int, int] | None:
    if value is None:
        return None
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", value)
    if not m or not 1 <= int(m.group(1)) <= int(m.group(2)):
        raise pytest.UsageError(f"--rig-shard must be K/N with 1 <= K <= N, got {value!r}")
    return int(m.group(1)), int(m.group(2))


def shard_of(nodeid: str, n: int) -> int:
    """The shard (1..n) of a test: CRC-32 of its id, so a test stays in its
    shard when others are added or removed."""
    return zlib.crc32(nodeid.encode()) % n + 1


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(config, items):
    sh = _shard(config.getoption("--rig-shard"))
    if sh is None:
        return
    k, n = sh
    keep = [it for it in items if shard_of(it.nodeid, n) == k]
    drop = [it for it in items if shard_of(it.nodeid, n) != k]
    if drop:
        config.hook.pytest_deselected(items=drop)
    items[:] = keep


def configure_options(opts, config) -> None:
    """RigOptions from the bench file and the command line (which wins)."""
    from rtod_host.config import ConfigError, parse_addr

    env_file = config.getoption("--rig-env")
    try:
        env = load(env_file) if env_file else BenchEnv()
    except BenchFileError as e:
        raise pytest.UsageError(str(e)) from None
    robot = config.getoption("--rig-robot")
    bind = config.getoption("--rig-bind")
    try:
        env.robot = parse_addr(robot, "--rig-robot") if robot else (env.robot or parse_addr(DEFAULT_ROBOT, "robot"))
        env.bind = (parse_addr(bind, "--rig-bind", allow_zero_port=True) if bind else
                    (env.bind or parse_addr(DEFAULT_BIND, "bind", allow_zero_port=True)))
    except ConfigError as e:
        raise pytest.UsageError(str(e)) from None
    console = config.getoption("--rig-console")
    if console:
        env.consoles["huzzah32"] = (console, env.consoles.get("huzzah32", (None, DEFAULT_CONSOLE_BAUD))[1])
    for board, opt in (("romeo", "--rig-romeo-image"), ("huzzah32", "--rig-bridge-image")):
        v = config.getoption(opt)
        if v:
            p = Path(v).expanduser()
            env.images[board] = str(p.resolve()) if (p.exists() or "/" in v) else v
    if opts.target != "bench":
        for board, image in env.images.items():
            if is_image_file(image):
                raise pytest.UsageError(f"{'--rig-romeo-image' if board == 'romeo' else '--rig-bridge-image'} "
                                        f"{image}: a file to flash is for --rig-target bench (the emulator takes an "
                                        f"image name or a sketch folder)")
        if config.getoption("--rig-flash-if-mismatch"):
            raise pytest.UsageError("--rig-flash-if-mismatch is for --rig-target bench (emu and emu-rt build the "
                                    "firmware under test themselves)")
    opts.env = env
    opts.robot, opts.bind = env.robot, env.bind
    opts.console, opts.console_baud = env.consoles.get("huzzah32", (None, DEFAULT_CONSOLE_BAUD))
    opts.initial_state = config.getoption("--rig-initial-state") or "flashed"
    opts.flash_if_mismatch = bool(config.getoption("--rig-flash-if-mismatch"))
    opts.strategy = None


class EmulatorStrategy:
    """emu and emu-rt: every rig is an emulator powered on for it, so it
    starts `session`-fresh by construction; transitions are recorded only."""

    def __init__(self):
        self.state = "unknown"
        self.ids: dict[str, str] = {}

    def transition(self, state: str) -> None:
        if state not in STATES:
            raise StrategyError(f"unknown bench state {state!r} (known: {', '.join(STATES)})")
        self.state = state


def strategy(opts):
    """The session's strategy (made on first use)."""
    if opts.strategy is None:
        if opts.target != "bench":
            opts.strategy = EmulatorStrategy()
        else:
            from rtod_tools import rig as rigmod

            def open_rig(**kw):
                return rigmod.BenchRig(opts.robot, opts.bind, **kw)

            images = dict(opts.env.images)
            opts.strategy = BenchStrategy(opts.env, open_rig, images, flash_if_mismatch=opts.flash_if_mismatch,
                                          confirm_firmware=opts.confirm_firmware)
    return opts.strategy


def _stop(msg: str):
    pytest.exit(f"rtod rig{'' if msg.startswith('preflight') else ':'} {msg}", returncode=pytest.ExitCode.TESTS_FAILED)


def bench_rig(opts, scn):
    """A BenchRig for one test, taken to `session` by the strategy: the
    first one brings the bench to --rig-initial-state (a problem there
    stops the session with one message); each then resets the robot."""
    from rtod_tools import rig as rigmod

    st = strategy(opts)
    st.images.setdefault("romeo", scn.firmware)
    st.images.setdefault("huzzah32", scn.bridge_image())
    try:
        if st.state == "unknown":
            st.transition(opts.initial_state)
    except (StrategyError, rigmod.RigError) as e:
        _stop(f"preflight: {e}")
    try:
        if not opts.env.images.get("romeo"):
            st.ensure_image("romeo", scn.firmware)
    except (StrategyError, rigmod.RigError) as e:
        _stop(f"{e}")
    r = rigmod.BenchRig(opts.robot, opts.bind, console_port=opts.console, console_baud=opts.console_baud,
                        scheduled=scn.start_commands(), hold_schedule=True)
    try:
        st.prepare(r)
    except StrategyError as e:
        r.close()
        raise rigmod.RigError(str(e)) from None
    return r


def scenario_path(name: str, test_file: Path | None) -> str:
    """A scenario name as given to make_rig: a shipped name stays; a path
    (a .toml, or with a slash) is resolved against the test file's folder,
    then the working directory; none there: ScenarioError listing both."""
    from rtod_emu.scenario import ScenarioError

    p = Path(name).expanduser()
    if not (name.endswith(".toml") or "/" in name) or p.is_absolute():
        return name
    tried = []
    for base in ([test_file.parent] if test_file is not None else []) + [Path.cwd()]:
        c = (base / p).resolve()
        if c in tried:
            continue
        tried.append(c)
        if c.is_file():
            return str(c)
    raise ScenarioError(f"scenario file {name!r} not found; tried: {', '.join(str(t) for t in tried)}")


@pytest.fixture(scope="session")
def rig_strategy(pytestconfig):
    """The bench's strategy: `.state`, `.transition(state)` (off, flashed,
    booted, session); on emu and emu-rt a stand-in that only records it."""
    return strategy(pytestconfig._rtod_rig)


@pytest.fixture(autouse=True)
def _rig_state_marker(request):
    m = request.node.get_closest_marker("rig_state")
    if m is None:
        return
    st = strategy(request.config._rtod_rig)
    try:
        st.transition(m.args[0] if m.args else "session")
    except StrategyError as e:
        pytest.fail(f"rig_state({m.args[0] if m.args else ''}): {e}", pytrace=False)
