"""`rtod emu` as a child process, for tests and tools that need the
emulated robot as a separate program (the way a bench user runs it):
started with a ready file, ended with SIGTERM like Ctrl-C.

    p, info = start("e1_threshold", tmp_path / "ready.json", "--no-consoles")
    ...                      # talk to info["robot"] (its UDP address)
    summary = stop(p)        # its --json summary
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path


class EmuProcessError(RuntimeError):
    """`rtod emu` did not become ready, or did not end cleanly (the message has its stderr)."""


def start(scenario: str, ready_file: str | Path, *extra: str, bind: str = "127.0.0.1:0",
          host: str = "127.0.0.1:9", duration_s: float = 60.0, timeout_s: float = 30.0) -> tuple[subprocess.Popen, dict]:
    """`rtod emu --scenario SCENARIO ... --json --ready-file READY_FILE` (extra
    options after the defaults, so a later --host wins); returns the process
    and what its ready file says (robot, host, consoles, scenario, firmware)."""
    ready = Path(ready_file)
    p = subprocess.Popen([sys.executable, "-m", "rtod_tools.cli", "emu", "--scenario", str(scenario),
                          "--bind", bind, "--host", host, "--duration", str(duration_s), "--json",
                          "--ready-file", str(ready), *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if p.poll() is not None:
            raise EmuProcessError(f"rtod emu exited with {p.returncode} before it was ready: {p.stderr.read()[-2000:]}")
        if ready.is_file():
            try:
                return p, json.loads(ready.read_text())
            except ValueError:
                pass   # being written
        time.sleep(0.02)
    p.kill()
    raise EmuProcessError(f"rtod emu was not ready within {timeout_s:g} s")


def stop(p: subprocess.Popen, timeout_s: float = 20.0) -> dict:
    """SIGTERM (rtod emu ends as on Ctrl-C): its JSON summary; EmuProcessError
    unless it exits 0 (killed if it does not end)."""
    try:
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=timeout_s)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    if p.returncode != 0:
        raise EmuProcessError(f"rtod emu exited with {p.returncode}: {err[-2000:]}")
    return json.loads(out)
