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
    "tools/tests/test_coverage.py",          # the gcov build of romeo_ble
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
    item.stash[_CPU_AT_SETUP] = _cpu_s()
    yield


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item, nextitem):
    yield
    if _CPU_AT_SETUP in item.stash:      # before the teardown report is made: it carries the property
        item.user_properties.append(("cpu_s", round(_cpu_s() - item.stash[_CPU_AT_SETUP], 3)))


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
