"""The developer loop of the root Makefile: a firmware or core edit is the
stale guard's to rebuild (rtod_link.native), never a reason to run setup again."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
# what the Makefile's rules look at (the stamp's prerequisites and the sources an edit touches)
FILES = ("Makefile", "CMakeLists.txt", "pyproject.toml", "tools/setup.sh", "firmware/romeo_ble/config.h",
         "firmware/romeo_ble/romeo_ble.ino", "emu/core/core.cpp", "emu/kernel/robot.cpp")


def _touch_later(p: Path, than: Path) -> None:
    t = than.stat().st_mtime + 5
    os.utime(p, (t, t))


@pytest.mark.skipif(shutil.which("make") is None, reason="make not installed")
def test_a_firmware_edit_runs_no_setup_step(tmp_path):
    for rel in FILES:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / rel, tmp_path / rel)
    stamp = tmp_path / "build" / ".setup-stamp"
    stamp.parent.mkdir()
    stamp.touch()
    later = time.time() + 60
    os.utime(stamp, (later, later))     # set up after every file was written

    def dry(target: str = "test") -> str:
        # a make of its own: not the variables of a make this suite runs under
        # (`make test TEST_WORKERS=3` hands them down in MAKEFLAGS)
        env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
        r = subprocess.run(["make", "-n", target, "PY=python3"], cwd=tmp_path, capture_output=True, text=True, env=env,
                           timeout=60)
        assert r.returncode == 0, r.stderr
        return r.stdout

    for rel in ("firmware/romeo_ble/config.h", "firmware/romeo_ble/romeo_ble.ino", "emu/core/core.cpp",
                "emu/kernel/robot.cpp"):
        _touch_later(tmp_path / rel, stamp)
        out = dry()
        assert "setup.sh" not in out, (rel, out)
        assert re.search(r"-m pytest -n \d+ ", out), out
    # what setup installs from does re-run it
    _touch_later(tmp_path / "pyproject.toml", tmp_path / "emu" / "kernel" / "robot.cpp")
    assert "tools/setup.sh" in dry()
