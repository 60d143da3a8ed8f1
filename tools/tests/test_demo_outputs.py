"""`rtod demo --out`: an interrupt (SIGINT) at any point of the writes
leaves every output file complete or absent, never partial, and says which
(rtod_link.atomic)."""
from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from rtod_tools.cli import main

ARGS = ["demo", "--scenario", "e1_threshold", "--duration", "1", "--json"]
# the order write_outputs writes them in (summary.json last)
FILES = ["events.tsv", "trace.asc", "pins.vcd", "run.png", "host/timelines.npz", "host/host_events.tsv",
         "host/host_trace.asc", "host/summary.json", "run.rrd", "summary.json"]


@pytest.fixture(autouse=True)
def sigint_raises_keyboardinterrupt():
    """These tests send themselves SIGINT and rely on Python's handler, which
    a process started with SIGINT ignored (a background job, nohup, some CI
    runners) does not have: install it for the test."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    assert main([*ARGS, "--out", str(out)]) == 0
    return out


def _files(out: Path) -> list[str]:
    return sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())


def test_reference_run_writes_them_all(reference):
    assert _files(reference) == sorted(FILES)


@pytest.mark.parametrize("k", range(len(FILES)), ids=FILES)
@pytest.mark.parametrize("when", ["mid_write", "before_rename"])
def test_sigint_while_writing_leaves_no_partial_file(reference, tmp_path, monkeypatch, capsys, k, when):
    from rtod_link import atomic

    target = FILES[k]
    real_replace = os.replace

    def replace(src, dst):
        if Path(dst).relative_to(tmp_path).as_posix() == target:
            if when == "mid_write":
                # the temporary file holds part of the content, as if the signal came mid-write
                data = Path(src).read_bytes()
                Path(src).write_bytes(data[:len(data) // 2])
            signal.raise_signal(signal.SIGINT)
        real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", replace)
    rc = main([*ARGS, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 130
    assert f"interrupted while writing {tmp_path / target}" in err and "no partial file" in err
    got = _files(tmp_path)
    assert got == sorted(FILES[:k])                     # the ones before: complete; this one and after: none
    for name in got:
        assert name in err                              # named as complete
        if name.endswith(".tsv"):                       # (the others carry the date of the run)
            assert (tmp_path / name).read_bytes() == (reference / name).read_bytes()
    assert not [p for p in tmp_path.rglob("*") if atomic.TMP_TAG in p.name]
