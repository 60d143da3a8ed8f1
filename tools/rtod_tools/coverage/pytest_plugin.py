"""pytest plugin of a coverage run: what each test ran, kept apart.

Loaded with `-p rtod_tools.coverage.pytest_plugin` by `rtod coverage run`
(`make coverage`), with RTOD_COVERAGE=1 (the rig loads the gcov build) and
RTOD_COVERAGE_DATA=<dir>. For every test:

- GCOV_PREFIX is `<dir>/tests/<key>` while it runs (key: a hash of its node
  id), so every process it starts (the native unit tests, `rtod emu` ...)
  writes its counts there when it exits;
- after it, the counts of every native module copy in this process that ran
  are written there too and zeroed (runtime.flush);
- one line `{"key", "nodeid", "duration_s", "outcome"}` goes to
  `<dir>/tests/index-<worker>.jsonl`.

What runs outside any test (collection, session fixtures' teardown, the
copies' exit dumps) goes to `<dir>/outside/<worker>`. Works under
pytest-xdist: every worker keeps its own files.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

import pytest

from . import runtime

_state: dict = {}


def nodeid_key(nodeid: str) -> str:
    return hashlib.sha1(nodeid.encode()).hexdigest()[:16]


def pytest_configure(config):
    data = os.environ.get("RTOD_COVERAGE_DATA")
    if not data:
        raise pytest.UsageError("rtod_tools.coverage.pytest_plugin needs RTOD_COVERAGE_DATA (use `rtod coverage run`)")
    if os.environ.get("RTOD_COVERAGE", "") in ("", "0"):
        raise pytest.UsageError("rtod_tools.coverage.pytest_plugin needs RTOD_COVERAGE=1 (the gcov build)")
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    data = Path(data)
    (data / "tests").mkdir(parents=True, exist_ok=True)
    outside = data / "outside" / f"{worker}-{os.getpid()}"
    outside.mkdir(parents=True, exist_ok=True)
    _state.update(data=data, outside=str(outside), worker=worker, outcomes={},
                  index=open(data / "tests" / f"index-{worker}-{os.getpid()}.jsonl", "a"))
    runtime.set_prefix(str(outside))


def pytest_unconfigure(config):
    if "index" in _state:
        runtime.flush(_state["outside"])
        _state["index"].close()


def pytest_runtest_logreport(report):
    if not _state:
        return
    o = _state["outcomes"]
    prev = o.get(report.nodeid, "passed")
    if report.failed:
        o[report.nodeid] = "failed"
    elif report.skipped and prev == "passed" and report.when != "teardown":
        o[report.nodeid] = "skipped"
    else:
        o.setdefault(report.nodeid, prev)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    if not _state:
        yield
        return
    runtime.flush(_state["outside"])          # what ran between tests is nobody's
    key = nodeid_key(item.nodeid)
    where = str(_state["data"] / "tests" / key)
    runtime.set_prefix(where)
    t0 = time.perf_counter()
    try:
        yield
    finally:
        dt = time.perf_counter() - t0
        runtime.flush(where)
        runtime.set_prefix(_state["outside"])
        rec = {"key": key, "nodeid": item.nodeid, "duration_s": round(dt, 4),
               "outcome": _state["outcomes"].get(item.nodeid, "passed")}
        _state["index"].write(json.dumps(rec) + "\n")
        _state["index"].flush()
