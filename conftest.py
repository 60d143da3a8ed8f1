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
    "emu/tests/test_native_guard.py",        # builds every module in a copy of the tree
    "tools/tests/test_docs_commands.py",     # every docs command block, each its own process
    "tools/tests/test_coverage.py",          # the gcov build
    "emu/tests/test_core_arduino_api.py",    # sketch builds
    "emu/tests/test_kernel_world.py",        # hypothesis searches
)


def pytest_collection_modifyitems(config, items):
    def rank(item):
        path = item.nodeid.split("::", 1)[0]
        return LONG_MODULES.index(path) if path in LONG_MODULES else len(LONG_MODULES)

    items[:] = sorted(items, key=rank)      # stable: each module keeps its own order
