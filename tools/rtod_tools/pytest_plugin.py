"""pytest support of the spiking-rtod rig, for this repository or any other.

Installed with the rig (entry point `pytest11`: rtod_rig), so any test suite
in the environment can use it:

    def test_near_fires(make_rig):
        rig = make_rig("e1_threshold", synth={"mode": "sensor"})
        rig.wait_ready()
        rig.synth_fixed(1177)
        rig.run_for(3.0)
        assert rig.output_spikes_ms()

Options (all prefixed, validated at start-up):
  --rig-target emu|emu-rt|bench   lockstep emulator (default), the emulated
                                  robot in real time over loopback, or the
                                  real boards
  --rig-robot IP:PORT             bench: the robot's (HUZZAH32's) address
  --rig-bind IP:PORT              bench: where the host listens
  --rig-console PORT              bench: the HUZZAH32's USB console
  --rig-logdir DIR                per-test logs: DIR/<test>/huzzah32_console.log,
                                  romeo_frames.log, host_datagrams.log
  --rig-artifacts DIR             on a failing test, each rig's evidence under
                                  DIR/<test id>/ (events.tsv, pins.vcd, run.png,
                                  console and frame logs; rtod_tools.evidence)
  --rig-confirm-firmware / --rig-no-confirm-firmware
                                  check that the boards run the firmware of
                                  this tree (default: on for bench and emu-rt)
Fixtures: `make_rig(scenario, **overrides)`, `rig_evidence_dir` (the
failing test's --rig-artifacts folder, or None), `rig` (the scenario of the
test's `rig_scenario` marker, else the ini value `rig_scenario`,
e1_threshold), `rig_target`. Marker: `emu_only` (skipped on other targets).
Every rig test records JUnit properties: rig_target, romeo_image and the
firmware ids.

On bench the first rig test brings the bench to --rig-initial-state (the
boards answer CMD_HELLO and run the firmware under test); when that fails
the whole run stops with one message instead of failing test by test.
Every bench rig then starts from a reset robot (rtod_tools.bench: the bench
file --rig-env, strategies, reset, flashing; docs/plugin.md lists every
option, fixture, marker and rig method).
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

TARGETS = ("emu", "emu-rt", "bench")
# scenario keys the real world can honour: what the host sends at start,
# the image the robot must run and how long to run
BENCH_KEYS = frozenset({"firmware", "duration_s", "synth", "telemetry", "name", "description"})
# the bench file, strategies, shards: options and fixtures of their own module
pytest_plugins = ["rtod_tools.bench.pytest_bench"]


def pytest_addoption(parser):
    g = parser.getgroup("rtod-rig", "spiking-rtod rig (rtod_tools.pytest_plugin)")
    g.addoption("--rig-target", default="emu", choices=TARGETS,
                help="where rig tests run: emu (lockstep emulator, default), emu-rt (emulated robot in real "
                     "time over loopback UDP), bench (the real boards)")
    g.addoption("--rig-robot", default=None, metavar="IP:PORT",
                help="bench: the robot's (HUZZAH32's) UDP address [the bench file's, else 192.168.4.1:8888]")
    g.addoption("--rig-bind", default=None, metavar="IP:PORT",
                help="bench: the host's UDP listen address [the bench file's, else 0.0.0.0:8889]")
    g.addoption("--rig-console", default=None, metavar="PORT",
                help="bench: the HUZZAH32's USB console serial port (e.g. /dev/ttyUSB0)")
    g.addoption("--rig-logdir", default=None, metavar="DIR",
                help="write per-test logs (HUZZAH32 console, Romeo frames, host datagrams) under DIR")
    g.addoption("--rig-artifacts", default=None, metavar="DIR",
                help="when a test fails, write each rig's evidence (events.tsv, pins.vcd, run.png, console and "
                     "frame logs, host files) under DIR/<test id>/")
    g.addoption("--rig-confirm-firmware", dest="rig_confirm_firmware", action="store_true", default=None,
                help="check the boards run this tree's firmware before testing (default on bench and emu-rt)")
    g.addoption("--rig-no-confirm-firmware", dest="rig_confirm_firmware", action="store_false",
                help="do not check the boards' firmware ids")
    g.addoption("--rig-no-fast-forward", "--no-fast-forward", dest="rig_fast_forward", action="store_false",
                default=True, help="emu and emu-rt: run every loop() pass and step every quantum (the "
                                   "emulator's fast-forward off; traces must not change)")
    g.addoption("--rig-romeo-core", "--romeo-core", dest="rig_romeo_core", default=None,
                choices=("native", "simavr", "both"),
                help="emu and emu-rt: where the Romeo's firmware runs (scenario key romeo_core): the rig's "
                     "native core, or its AVR ELF on simavr (real instruction timing; ~1-2x real time in the loop); "
                     "both: each test on native then on simavr, verdicts compared (rtod_tools.tier_pair)")
    parser.addini("rig_scenario", "scenario of the `rig` fixture", default="e1_threshold")


class RigOptions:
    def __init__(self, config):
        from rtod_tools.bench import pytest_bench

        self.target = config.getoption("--rig-target")
        # robot, bind, console (the bench file, the flags over it), env, strategy
        pytest_bench.configure_options(self, config)
        logdir = config.getoption("--rig-logdir")
        self.logdir = Path(logdir).resolve() if logdir else None
        if self.logdir is not None:
            try:
                self.logdir.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise pytest.UsageError(f"--rig-logdir {logdir}: {e.strerror or e}") from None
        artifacts = config.getoption("--rig-artifacts")
        self.artifacts = Path(artifacts).resolve() if artifacts else None
        confirm = config.getoption("rig_confirm_firmware")
        self.confirm_firmware = (self.target in ("bench", "emu-rt")) if confirm is None else bool(confirm)
        if config.getoption("--rig-console") and self.target != "bench":
            raise pytest.UsageError("--rig-console is for --rig-target bench (emu-rt opens the emulated "
                                    "robot's console itself)")
        self.scenario = config.getini("rig_scenario")
        self.fast_forward = bool(config.getoption("rig_fast_forward"))
        self.romeo_core = config.getoption("rig_romeo_core")
        if self.romeo_core and self.target == "bench":
            raise pytest.UsageError("--rig-romeo-core is for the emulator targets (the bench runs the real Romeo)")


def pytest_configure(config):
    config.addinivalue_line("markers", "emu_only(reason): needs the lockstep emulator's ground truth or "
                                       "virtual time (skipped on --rig-target emu-rt and bench, with the reason)")
    config.addinivalue_line("markers", "rig_scenario(name): the scenario of the `rig` fixture")
    config._rtod_rig = RigOptions(config)
    if config._rtod_rig.romeo_core == "both":
        from . import tier_pair

        tier_pair.install(config)


def pytest_report_header(config):
    o = getattr(config, "_rtod_rig", None)
    if o is None:
        return None
    where = f", robot {o.robot[0]}:{o.robot[1]}" if o.target == "bench" else ""
    ff = "" if o.target == "bench" else f", fast-forward {'on' if o.fast_forward else 'off'}"
    core = f", Romeo on {o.romeo_core}" if o.romeo_core else ""
    return (f"rtod rig: target {o.target}{where}, confirm firmware {'on' if o.confirm_firmware else 'off'}"
            f"{ff}{core}")


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    import sys

    o = getattr(config, "_rtod_rig", None)
    if o is not None and o.target != "emu":
        st = terminalreporter.stats
        ran = sum(len([r for r in st.get(k, []) if getattr(r, "when", "call") == "call"])
                  for k in ("passed", "failed", "xfailed", "xpassed"))
        terminalreporter.write_line(f"rtod rig: target {o.target}: {ran} tests ran, "
                                    f"{len(st.get('skipped', []))} skipped (each with its reason: -rs)")
    native = sys.modules.get("rtod_link.native")
    for image, changed, dt in getattr(native, "REBUILDS", []):
        what = ", ".join(changed[:4]) or "no module matched the sources"
        terminalreporter.write_line(f"rtod rig: rebuilt {native.module_kind(image)} {image} ({what}) in {dt:.1f} s")


def pytest_sessionfinish(session, exitstatus):
    """Sketches the tests built in their temporary folders leave the tree's
    build lists (rtod_emu.native.forget_sketches_under): pytest keeps those
    folders, and a whole-tree build must never meet a test's sketch."""
    factory = getattr(session.config, "_tmp_path_factory", None)
    base = getattr(factory, "_basetemp", None)   # None: this session made no temporary folder
    if base is None:
        return
    from rtod_emu.native import forget_sketches_under   # also for sketches built by child processes
    from rtod_link.native import NativeModuleMissing

    try:
        forget_sketches_under(base)
    except NativeModuleMissing:   # RTOD_REPO is not a tree: nothing of ours to tidy
        pass


def pytest_collection_modifyitems(config, items):
    target = config._rtod_rig.target
    if target == "emu":
        return
    for item in items:
        m = item.get_closest_marker("emu_only")
        if m is not None:
            why = m.kwargs.get("reason") or (m.args[0] if m.args else "needs the lockstep emulator")
            item.add_marker(pytest.mark.skip(reason=f"emu_only on target {target}: {why}"))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    # each phase's report on the item, for the fixtures' teardown (evidence of a failure)
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"_rtod_rep_{rep.when}", rep)


def _failed(node) -> bool:
    return any(getattr(getattr(node, f"_rtod_rep_{w}", None), "failed", False) for w in ("setup", "call"))


def _test_folder(nodeid: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", nodeid).strip("_")[:150]


@pytest.fixture(scope="session")
def rig_target(pytestconfig) -> str:
    return pytestconfig._rtod_rig.target


@pytest.fixture(scope="session")
def rig_fast_forward(pytestconfig) -> bool:
    """False under --rig-no-fast-forward: emulator runs made by hand (not
    through make_rig) pass it on, e.g. LockstepRig(scn, fast_forward=...)."""
    return pytestconfig._rtod_rig.fast_forward


@pytest.fixture
def rig_scenario_overrides(pytestconfig) -> dict:
    """What the command line asks of every emulated scenario (--rig-romeo-core,
    --rig-no-fast-forward), for runs made by hand (not through make_rig):
    scn.with_overrides(**rig_scenario_overrides)."""
    return _cli_overrides(pytestconfig._rtod_rig)


def _cli_overrides(opts: "RigOptions") -> dict:
    over = {}
    if opts.target != "bench":
        if not opts.fast_forward:
            over["fast_forward"] = False
        if opts.romeo_core:
            over["romeo_core"] = opts.romeo_core
    return over


@pytest.fixture
def make_rig(request):
    """make_rig(scenario, **overrides) -> a Rig on the selected target.
    On emu the scenario (with overrides) defines the whole world; on emu-rt
    it runs in `rtod emu`; on bench it names the firmware the robot must run
    and what the host sends at start (other overrides are refused)."""
    from rtod_emu.scenario import Scenario, ScenarioError
    from rtod_tools import rig as rigmod
    from rtod_tools.bench import pytest_bench

    opts: RigOptions = request.config._rtod_rig
    made = []
    test_file = Path(str(request.node.fspath)) if getattr(request.node, "fspath", None) else None

    def factory(name: str, **over):
        try:
            scn = Scenario.load(pytest_bench.scenario_path(name, test_file))
            image = opts.env.images.get("romeo")
            if image and opts.target != "bench" and "firmware" not in over:
                over = {**over, "firmware": image}
            if over:
                scn = scn.with_overrides(**over)
            if _cli_overrides(opts):
                scn = scn.with_overrides(**_cli_overrides(opts))
        except ScenarioError as e:
            raise rigmod.RigError(f"make_rig({name!r}): {e}") from None
        if opts.target == "emu":
            r = rigmod.EmuRig(scn)
        elif opts.target == "emu-rt":
            r = rigmod.EmuRtRig(scn)
        else:
            refused = sorted(set(over) - BENCH_KEYS)
            if refused:
                raise rigmod.RigError(f"make_rig({name!r}): the bench cannot honour overrides of "
                                      f"{', '.join(refused)} (the real world has no scenario file); "
                                      f"mark the test emu_only or drop them")
            r = pytest_bench.bench_rig(opts, scn)
        made.append(r)
        if opts.logdir is not None:
            r.attach_logs(opts.logdir / _test_folder(request.node.nodeid) / (f"rig{len(made)}"
                                                                              if len(made) > 1 else ""))
        props = request.node.user_properties
        props.append(("rig_target", opts.target))
        props.append(("romeo_image", scn.firmware))
        if opts.target == "bench":   # checked once by the strategy (rtod_tools.bench.strategy)
            ids = dict(pytest_bench.strategy(opts).ids)
        elif opts.confirm_firmware:
            ids = rigmod.check_firmware(r, scn.firmware, r.identify())
        elif r.emu is not None:   # lockstep: the boards are this tree's modules (rtod_link.native)
            ids = {"romeo": f"{r.emu.robot.romeo.firmware_id:08x}", "huzzah32": f"{r.emu.robot.huzzah.firmware_id:08x}"}
        else:
            ids = {board: f"{fid:08x}" for board, (_, fid) in rigmod.expected_firmware_ids(scn.firmware).items()}
        for board, fid in ids.items():
            props.append((f"{board}_firmware_id", fid))
        return r

    yield factory
    folder = _evidence_folder(request)
    for i, r in enumerate(made):
        if folder is not None and _failed(request.node):
            from .evidence import close_with_evidence

            close_with_evidence(r, folder / (f"rig{i + 1}" if len(made) > 1 else ""))
        else:
            r.close()


def _evidence_folder(request) -> Path | None:
    base = request.config._rtod_rig.artifacts
    return None if base is None else base / _test_folder(request.node.nodeid)


@pytest.fixture
def rig_evidence_dir(request):
    """A callable: the folder for this test's evidence under --rig-artifacts
    (created), or None without the option. For evidence a test makes
    itself, e.g. a replay's divergence figure:
    `d = rig_evidence_dir(); d and result.figure(d / "divergence.png")`."""
    def folder() -> Path | None:
        d = _evidence_folder(request)
        if d is not None:
            d.mkdir(parents=True, exist_ok=True)
        return d

    return folder


@pytest.fixture
def rig(request, make_rig):
    """A rig on the selected target running the test's scenario
    (@pytest.mark.rig_scenario("e3_appear"), else the ini `rig_scenario`)."""
    m = request.node.get_closest_marker("rig_scenario")
    name = m.args[0] if m is not None and m.args else request.config._rtod_rig.scenario
    return make_rig(name)
