"""A firmware that crashes or hangs ends its board with a clear error, and
the process (this pytest) goes on (emu/core/guard.cpp): a wild pointer, a
stack overflow, a division by zero, abort(), a failed assert() and a loop
that never calls the Arduino API, each one second after boot
(emu/tests/sketches/faults)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from rtod_emu.board import Board
from rtod_emu.sketch import build_sketch

SKETCH = Path(__file__).resolve().parent / "sketches" / "faults"
S = 1_000_000_000


@pytest.fixture(scope="module")
def image() -> str:
    return build_sketch(SKETCH, "romeo")["image"]


def _board(image: str, mode: int) -> Board:
    b = Board(image)
    for bit, pin in enumerate((2, 3, 4)):
        b.drive_pin(pin, 0, (mode >> bit) & 1)
    return b


def _crash(image: str, mode: int) -> str:
    b = _board(image, mode)
    with pytest.raises(RuntimeError) as e:
        b.run_until(3 * S)
    msg = str(e.value)
    # the board's clock stopped where it failed; it keeps saying so
    assert 1.0 <= b.now_ns / S < 1.01
    with pytest.raises(RuntimeError, match=re.escape(msg)):
        b.run_until(4 * S)
    return msg


HEAD = r"firmware image {img} \(ROMEO, native core\) crashed at t=1\.00\d+ s \(virtual\): "


@pytest.mark.parametrize("mode, words", [
    (1, r"segmentation fault \(SIGSEGV\) at address 0x10$"),
    (5, r"segmentation fault \(SIGSEGV\) at address 0x[0-9a-f]+: the firmware's stack overflowed"),
    (6, r"arithmetic fault \(SIGFPE"),
    (2, r"abort\(\) called by the firmware$"),
    (3, r"assertion failed: mode == 0 \(.*faults\.ino:\d+"),
])
def test_a_fault_ends_the_board_not_the_process(image, mode, words):
    msg = _crash(image, mode)
    assert re.match(HEAD.format(img=re.escape(image)) + words, msg), msg
    # the next board of the same image (another copy of the module) runs
    ok = _board(image, 0)
    ok.run_until(2 * S)
    assert ok.now_ns == 2 * S and ok.uart_take_tx_bytes(0) == b"up\r\n"


def test_a_loop_without_arduino_calls_is_a_hang_after_the_limit(image, monkeypatch):
    monkeypatch.setenv("RTOD_FIRMWARE_HANG_S", "0.6")   # read when a module copy first runs
    msg = _crash(image, 4)
    assert re.match(HEAD.format(img=re.escape(image)) + r"hang: no Arduino call for 0\.6 s of wall time", msg), msg


def test_two_boards_each_get_their_own_fault(image):
    """Boards of one process: the faulting one ends, the other runs on."""
    bad, good = _board(image, 1), _board(image, 0)
    good.run_until(S // 2)
    with pytest.raises(RuntimeError, match="SIGSEGV"):
        bad.run_until(2 * S)
    good.run_until(2 * S)
    assert good.now_ns == 2 * S


def test_a_fault_outside_any_board_still_kills_the_process(image):
    """A segfault in Python's own code (not a board's) is left to the handler
    that was there before (pytest's faulthandler dumps the traceback) and to
    the default action: the guard hides nothing."""
    code = ("import ctypes; from rtod_emu.board import Board; b = Board(%r); b.run_until(10**8); "
            "print('ran', flush=True); ctypes.string_at(16)" % image)
    r = subprocess.run([sys.executable, "-X", "faulthandler", "-c", code], capture_output=True, text=True,
                       timeout=120, env={**os.environ, "RTOD_STALE_FIRMWARE": "error"})
    assert r.stdout == "ran\n"
    assert r.returncode == -11, (r.returncode, r.stderr[-2000:])
    assert "Fatal Python error: Segmentation fault" in r.stderr


def test_a_forked_child_gets_its_own_watchdog(image):
    """The watchdog thread does not survive fork(): the child's first
    run_until starts one, so a hang there is still found."""
    code = f"""
import os, sys
os.environ["RTOD_FIRMWARE_HANG_S"] = "0.4"
from rtod_emu.board import Board
b = Board({image!r})
b.drive_pin(4, 0, 1)              # mode 4: spins from 1 s
b.run_until(500_000_000)          # the watchdog runs
pid = os.fork()
if pid == 0:
    try:
        b.run_until(3_000_000_000)
    except RuntimeError as e:
        os._exit(0 if "hang: no Arduino call" in str(e) else 3)
    os._exit(4)
_, st = os.waitpid(pid, 0)
sys.exit(os.waitstatus_to_exitcode(st))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "RTOD_STALE_FIRMWARE": "error"})
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
