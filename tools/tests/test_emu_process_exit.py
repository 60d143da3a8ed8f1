"""Waiting for `rtod emu` to end (rtod_tools.emu_process.wait_exit): after
SIGTERM it writes its files, which on a loaded machine takes many times its
idle wall time, so the wait is in its own CPU time: one that keeps working
is waited for past any wall-clock figure, one that hangs or runs away is
killed and said to be."""
from __future__ import annotations

import subprocess
import sys
import time

from rtod_tools.emu_process import cpu_seconds, wait_exit


def _child(code: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


BUSY_1S = ("import time\nt = time.process_time()\nwhile time.process_time() - t < 1.0:\n    pass\n"
           "print('done', flush=True)")


def test_a_child_that_keeps_working_is_waited_for_past_its_stall_limit():
    p = _child(BUSY_1S)
    t0 = time.monotonic()
    out, err, killed = wait_exit(p, cpu_s=30.0, stalled_s=0.5)
    assert killed is None and p.returncode == 0 and out == "done\n", err
    assert time.monotonic() - t0 >= 1.0   # twice what a wall-clock limit of 0.5 s would have allowed


def test_a_child_that_hangs_is_killed_and_said_to_be():
    p = _child("import time\nprint('up', flush=True)\ntime.sleep(120)")
    out, err, killed = wait_exit(p, cpu_s=30.0, stalled_s=0.5)
    assert killed == "used no CPU for 0.5 s without exiting"
    assert p.returncode == -9 and out == "up\n"   # what it wrote before is kept


def test_a_child_that_runs_away_is_killed_after_its_cpu_budget():
    p = _child("while True:\n    pass")
    out, err, killed = wait_exit(p, cpu_s=0.5, stalled_s=30.0)
    assert killed is not None and killed.startswith("used ") and killed.endswith(" s of CPU without exiting")
    assert float(killed.split()[1]) >= 0.5 and p.returncode == -9


def test_cpu_seconds_of_this_process_and_of_none():
    assert cpu_seconds(__import__("os").getpid()) > 0
    p = _child("pass")
    p.communicate()
    assert cpu_seconds(p.pid) is None   # reaped: gone
