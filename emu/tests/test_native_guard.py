"""Never a stale board: a native module is used only when it was built from
the sources in front of the rig (emu/rtod_emu/native.py). These tests work
on a copy of the tree (RTOD_REPO), as a firmware developer's checkout."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def copy_tree(dst: Path) -> Path:
    """The checkout's files (tracked and new, not ignored) copied to dst."""
    r = subprocess.run(["git", "-C", str(REPO), "ls-files", "-co", "--exclude-standard", "-z"],
                       capture_output=True, check=True)
    for rel in r.stdout.decode().split("\0"):
        if not rel:
            continue
        src = REPO / rel
        if src.is_file():
            out = dst / rel
            out.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, out)
    return dst


def set_max_hits(tree: Path, n: int) -> None:
    cfg = tree / "firmware" / "romeo_ble" / "config.h"
    text = cfg.read_text()
    new = re.sub(r"static const uint8_t MAX_HITS = \d+;", f"static const uint8_t MAX_HITS = {n};", text)
    assert new != text
    cfg.write_text(new)


def _env(tree: Path, **extra) -> dict:
    # the checkout's own fresh builds are candidates too (modules are picked
    # by the hash of their sources, never by where they are)
    env = dict(os.environ, RTOD_REPO=str(tree), PYTHONDONTWRITEBYTECODE="1",
               RTOD_NATIVE_DIR=str(REPO / "build" / "native"))
    env.update(extra)
    return env


LOAD = "from rtod_emu.board import Board; b = Board('{image}'); print(hex(b.firmware_id))"


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return copy_tree(tmp_path_factory.mktemp("tree"))


def test_an_unchanged_copy_uses_the_installed_modules(tree):
    r = subprocess.run([sys.executable, "-c", LOAD.format(image="romeo_ble")], env=_env(tree),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "rebuilt" not in r.stderr
    assert not (tree / "build" / "native").exists()


def test_a_changed_source_is_refused_with_the_file_and_the_command(tree, tmp_path):
    t = copy_tree(tmp_path / "t")
    set_max_hits(t, 3)
    env = _env(t, RTOD_STALE_FIRMWARE="error")
    r = subprocess.run([sys.executable, "-c", LOAD.format(image="romeo_ble")], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert "StaleFirmware" in r.stderr and "'romeo_ble' is stale" in r.stderr
    assert "sketch/config.h" in r.stderr
    assert "make setup" in r.stderr
    # the HUZZAH32 image does not contain that file: it still loads
    r = subprocess.run([sys.executable, "-c", LOAD.format(image="huzzah32")], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


MAXHITS_TESTS = ("test_consistent_readings_one_tof_per_four_with_first_value or "
                 "test_single_outlier_restarts_count_from_the_outlier")


def _maxhits(tree: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(tree / "emu" / "tests" / "test_fw_romeo.py"), "-k", MAXHITS_TESTS],
                          cwd=tree, env=_env(tree), capture_output=True, text=True, timeout=600)


def test_max_hits_change_never_passes_against_the_old_module(tree):
    """The issue's check: MAX_HITS 4 -> 3 in config.h, then the maxHits
    tests: they pass on the unchanged copy, and after the change they fail
    against the rebuilt firmware (never pass against the old module)."""
    before = _maxhits(tree)
    assert before.returncode == 0, before.stdout[-3000:]
    set_max_hits(tree, 3)
    try:
        after = _maxhits(tree)
    finally:
        set_max_hits(tree, 4)
    out = after.stdout + after.stderr
    assert after.returncode == 1, out[-3000:]
    assert "2 failed" in out
    assert "rebuilt firmware image romeo_ble" in out or "is stale" in out
    assert (tree / "build" / "native").is_dir()
