"""The suite's own collection order (not the rig's plugin: any repository
gets that one). `make test` runs on two xdist workers, which take tests in
collection order: a test of several minutes that starts last keeps one
worker busy after the other has run out. The modules whose tests take
longest (make test's --durations) therefore go first, whole (their
module-scoped fixtures stay shared), the rest in their usual order; with
`--dist worksteal` (Makefile) the other worker takes queued tests off the
first one's queue as it runs out."""
from __future__ import annotations

# longest first; a module that moved or went is simply not found
LONG_MODULES = (
    "emu/tests/test_native_guard.py",        # builds a small tree's modules, normal and gcov, in a copy
    "tools/tests/test_coverage.py",          # runs that copy's gcov romeo_ble (small_gcov_tree, below)
    "tools/tests/test_docs_commands.py",     # every docs command block, each its own process
    "tools/tests/test_bench.py",             # pytest sessions against a real-time rtod emu
    "tools/tests/test_bad_inputs.py",        # a process per bad input, interrupted demos
    "emu/tests/test_core_arduino_api.py",    # sketch builds
    "host/tests/test_snn_spinnaker.py",      # sPyNNaker's virtual board
    "tools/tests/test_view.py",              # headless chromium on the web viewer
    "emu/tests/test_kernel_world.py",        # seeded loops and hypothesis searches
)


def pytest_collection_modifyitems(config, items):
    def rank(item):
        path = item.nodeid.split("::", 1)[0]
        return LONG_MODULES.index(path) if path in LONG_MODULES else len(LONG_MODULES)

    items[:] = sorted(items, key=rank)      # stable: each module keeps its own order


# ------------------------------------------------------------------ CPU per test
# Wall durations on a shared machine measure its load as much as the suite;
# a test's CPU (this process and the child processes it waited for, user +
# sys) does not. Each test's goes into its report (JUnit property cpu_s) and,
# with --durations, the terminal summary lists the tests that took the most
# and their sum (docs/ci.md).
import resource  # noqa: E402

import pytest  # noqa: E402

_CPU_AT_SETUP = pytest.StashKey[float]()
_CPU_OF: dict[str, float] = {}


def _cpu_s() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item):
    # from the first setup: a test that runs twice in one protocol (--romeo-core
    # both, rtod_tools.tier_pair) is counted for both runs
    if _CPU_AT_SETUP not in item.stash:
        item.stash[_CPU_AT_SETUP] = _cpu_s()
    yield


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item, nextitem):
    yield
    if _CPU_AT_SETUP in item.stash:      # before the teardown report is made: it carries the property
        props = [kv for kv in item.user_properties if kv[0] != "cpu_s"]
        item.user_properties[:] = props + [("cpu_s", round(_cpu_s() - item.stash[_CPU_AT_SETUP], 3))]


def pytest_runtest_logreport(report):
    if report.when == "teardown":        # on the xdist controller too: the workers' reports carry it
        for k, v in report.user_properties:
            if k == "cpu_s":
                _CPU_OF[report.nodeid] = v


def pytest_terminal_summary(terminalreporter, config):
    n = config.getoption("durations", None)
    if n is None or not _CPU_OF:
        return
    top = sorted(_CPU_OF.items(), key=lambda kv: -kv[1])[:n or None]
    tr = terminalreporter
    tr.write_sep("=", f"most CPU (user + sys, with the child processes a test waited for): "
                      f"{sum(_CPU_OF.values()):.1f} s in {len(_CPU_OF)} tests")
    for nodeid, s in top:
        tr.write_line(f"{s:8.2f}s {nodeid}")


# ------------------------------------------------------------------ a small tree's gcov build
# The gcov build of the ROMEO core and romeo_ble is the suite's most expensive
# compile (gcov objects record their folder, so no compiler cache shares one
# folder's with another's: ~30 s of CPU at -O0 --coverage, two thirds of
# it the core's two pybind11 files). Two tests need one: the build-isolation
# test (emu/tests/test_native_guard.py: a copy's build folders and their
# sketch lists) and the gcov runtime's counts per board copy
# (tools/tests/test_coverage.py). Each built its own, in a copy and in the
# checkout's build/coverage; this fixture builds one, once per session, for
# both (a lock and a marker in the folder the session's xdist workers share).
import fcntl  # noqa: E402
import os  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parent

# the small build description: the ROMEO core and one healthy board module,
# without the HUZZAH32 core, the other images, the kernel (a dozen large
# sources), the PyNN replica's tick (its one pybind11 source was a fifth of
# this build's CPU, 12.5 s at -O0 --coverage) and the simavr module. What the
# isolation test checks is how one build folder treats its sketch list (which
# modules its `all` holds, ninja's own query), which does not depend on how
# many modules the folder holds; the whole tree's build is setup's (pip
# install) and make coverage's.
SMALL_BUILD = ("_romeo_ble",)


def trim_build(tree: Path, keep: tuple[str, ...] = SMALL_BUILD) -> None:
    """The copy's CMakeLists.txt with only the board modules in `keep` (and
    so a build description of its own: every module is built in the copy)."""
    cm = tree / "CMakeLists.txt"
    text = cm.read_text()
    mods = re.findall(r"^rtod_board_module\((_\w+) ", text, re.M)
    assert set(keep) < set(mods), (keep, mods)
    text = re.sub(r"^rtod_board_module\((_\w+) .*\n", lambda m: m.group(0) if m.group(1) in keep else "",
                  text, flags=re.M)
    for old, new in (("\nrtod_board_core(HUZZAH32)\n", "\n"), ("\nif(SIMAVR_FOUND)\n", "\nif(FALSE)\n")):
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    # the _kernel target: from its identity to its install
    text, n = re.subn(r"\nset\(kgen .*?\nrtod_identity_install\(kernel\)\n", "\n", text, flags=re.S)
    assert n == 1 and "(_kernel " not in text, "the _kernel target moved: trim_build needs its new shape"
    # the _pynn target: from its sources to its install
    text, n = re.subn(r"\nset\(RTOD_PYNN_DIR .*?\nrtod_identity_install\(pynn rtod_host\)\n", "\n", text,
                      flags=re.S)
    assert n == 1 and "(_pynn " not in text, "the _pynn target moved: trim_build needs its new shape"
    cm.write_text(text)


def _small_tree_env(tree: Path, coverage: bool) -> dict:
    """The environment of a process on the small tree: its own modules (the
    checkout's compiler cache for the normal build)."""
    env = dict(os.environ, RTOD_REPO=str(tree), PYTHONDONTWRITEBYTECODE="1",
               RTOD_COVERAGE="1" if coverage else "0")
    env.pop("RTOD_NATIVE_DIR", None)
    env.setdefault("CCACHE_DIR", str(REPO / "build" / "ccache"))
    return env


@pytest.fixture(scope="session")
def small_gcov_tree(tmp_path_factory) -> Path:
    """A copy of the tree with the small build description (trim_build) whose
    build/coverage holds every module of it (`rtod coverage build`: the ROMEO
    core and romeo_ble), built from scratch once per session.
    Its build/native is left unbuilt (the isolation test builds it). Users
    never change its sources or its built romeo_ble: another worker's test
    may be using them."""
    from rtod_tools.coverage.mutate import copy_tree

    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent                       # the session's, shared by its workers
    tree = base / "small-gcov-tree"
    with open(base / "small-gcov-tree.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        built = base / "small-gcov-tree.built"
        if not built.exists():
            shutil.rmtree(tree, ignore_errors=True)
            tree.mkdir()
            copy_tree(REPO, tree)
            trim_build(tree)
            r = subprocess.run([sys.executable, "-m", "rtod_tools.cli", "coverage", "build"], cwd=tree,
                               env=_small_tree_env(tree, coverage=True), capture_output=True, text=True,
                               timeout=1800)
            assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
            built.write_text(r.stderr[-3000:])
    return tree
