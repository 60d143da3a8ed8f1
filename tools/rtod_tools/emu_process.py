"""`rtod emu` as a child process, for tests and tools that need the
emulated robot as a separate program (the way a bench user runs it):
started with a ready file, ended with SIGTERM like Ctrl-C.

    p, info = start("e1_threshold", tmp_path / "ready.json", "--no-consoles")
    ...                      # talk to info["robot"] (its UDP address)
    summary = stop(p)        # its --json summary

After SIGTERM it writes its files (--out: events, pins, run.png), which on a
loaded machine takes many times its idle wall time: `wait_exit` waits as
long as it keeps using CPU, and gives up on one that uses none (hung) or
far more than writing needs (a runaway).
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path


# rig choices: writing a run's files takes about 1.5 s of CPU (matplotlib's
# import and the figure); a child with no CPU time for this long is hung (a
# runnable one on a loaded machine still gets its share within a second)
EXIT_CPU_S = 60.0
EXIT_STALLED_S = 10.0
_POLL_S = 0.25


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a live process (Linux /proc), None when it
    cannot be read (it exited, or no /proc)."""
    import os

    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()   # after the command name, which may hold spaces
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def wait_exit(p: subprocess.Popen, cpu_s: float = EXIT_CPU_S,
              stalled_s: float = EXIT_STALLED_S) -> tuple[str, str, str | None]:
    """Wait for `p` to exit and read its output (stdout, stderr, why it was
    killed or None). The deadline is in its own CPU time, not the wall
    clock: killed after `cpu_s` of CPU from now, or `stalled_s` of wall
    time in which its CPU time did not move (without /proc: `stalled_s`
    of wall time in all)."""
    start = cpu_seconds(p.pid)
    last, still_since = start, time.monotonic()
    while True:
        try:
            out, err = p.communicate(timeout=_POLL_S)   # a retry after TimeoutExpired loses no output
            return out, err, None
        except subprocess.TimeoutExpired:
            pass
        now, used = time.monotonic(), cpu_seconds(p.pid)
        why = None
        if used is not None and start is not None and used - start > cpu_s:
            why = f"used {used - start:.1f} s of CPU without exiting"
        elif used is not None and used != last:
            last, still_since = used, now
        elif now - still_since > stalled_s:
            why = f"used no CPU for {stalled_s:g} s without exiting"
        if why is not None:
            p.kill()
            out, err = p.communicate()
            return out, err, why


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
    return p, wait_ready(p, ready, timeout_s)


def wait_ready(p: subprocess.Popen, ready: Path, timeout_s: float = 30.0) -> dict:
    """What `rtod emu`'s ready file says once it is written whole; EmuProcessError
    (with its stderr) if the process exits first, killed if it is not ready
    within `timeout_s`."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if p.poll() is not None:
            err = p.stderr.read() if p.stderr else ""
            raise EmuProcessError(f"rtod emu exited with {p.returncode} before it was ready: {err[-2000:]}")
        if ready.is_file():
            try:
                return json.loads(ready.read_text())
            except ValueError:
                pass   # being written
        time.sleep(0.02)
    p.kill()
    raise EmuProcessError(f"rtod emu was not ready within {timeout_s:g} s")


def stop(p: subprocess.Popen) -> dict:
    """SIGTERM (rtod emu ends as on Ctrl-C): its JSON summary; EmuProcessError
    unless it exits 0 (killed if it does not end: `wait_exit`)."""
    try:
        p.send_signal(signal.SIGTERM)
        out, err, killed = wait_exit(p)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    if killed:
        raise EmuProcessError(f"rtod emu was killed: it {killed}: {err[-2000:]}")
    if p.returncode != 0:
        raise EmuProcessError(f"rtod emu exited with {p.returncode}: {err[-2000:]}")
    return json.loads(out)
