"""Coverage counters of the native modules loaded in this process.

A coverage build (`RTOD_COVERAGE=1`, modules in `<tree>/build/coverage`)
links gcov's runtime into every module. Each `Board` is a private copy of
its module (rtod_emu.board), so a process holds many copies, each with its
own counters; at exit every copy merges its counts into the `.gcda` files
(gcov reads, adds and writes them under a file lock, so copies and
processes add up; emu/tests/test_coverage_build.py checks it).

`flush(prefix)` writes the counts gathered so far to `prefix` (gcov's
GCOV_PREFIX: the .gcda files land at `prefix/<absolute object path>`)
and zeroes them, so that what a test ran can be told apart from what the
next one runs (tools/rtod_tools/coverage/pytest_plugin.py). Only copies
whose counters moved are written: a session loads hundreds of copies, most
of them of boards long gone.
"""
from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass

__all__ = ["Instrumented", "instrumented_objects", "flush", "set_prefix"]


@dataclass
class Instrumented:
    path: str            # as dlopen()ed (a board copy's temp file, unlinked)
    dump: object         # gcov's __gcov_dump of that copy
    reset: object        # __gcov_reset
    start: int           # its counter section (counters.ld)
    size: int

    def moved(self) -> bool:
        """True when any counter of this copy is not zero."""
        if self.size <= 0:
            return True
        return ctypes.string_at(self.start, self.size).count(0) != self.size


_known: dict[str, Instrumented | None] = {}


def _mapped_objects() -> list[str]:
    out: list[str] = []
    seen: set[str] = set()
    with open("/proc/self/maps") as f:
        for line in f:
            parts = line.split(None, 5)
            if len(parts) < 6:
                continue
            path = parts[5].strip()
            if path.endswith(" (deleted)"):
                path = path[: -len(" (deleted)")]
            if ".so" not in path or path in seen:
                continue
            seen.add(path)
            out.append(path)
    return out


def _open(path: str) -> Instrumented | None:
    try:
        lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LOCAL)
    except OSError:
        return None
    try:
        dump, reset = lib.__gcov_dump, lib.__gcov_reset
    except AttributeError:
        return None
    dump.restype = reset.restype = None
    try:
        start = ctypes.addressof(ctypes.c_char.in_dll(lib, "rtod_gcov_counters_begin"))
        end = ctypes.addressof(ctypes.c_char.in_dll(lib, "rtod_gcov_counters_finish"))
    except ValueError:
        start, end = 0, 0   # not a rig module: always written
    return Instrumented(path, dump, reset, start, end - start)


def instrumented_objects() -> list[Instrumented]:
    """Every loaded shared object that carries gcov's runtime."""
    out = []
    for path in _mapped_objects():
        if path not in _known:
            _known[path] = _open(path)
        obj = _known[path]
        if obj is not None:
            out.append(obj)
    return out


def set_prefix(prefix: str | None) -> None:
    """Where gcov writes from now on (this process and the processes it
    starts): GCOV_PREFIX, read by gcov at each dump."""
    if prefix:
        os.environ["GCOV_PREFIX"] = prefix
    else:
        os.environ.pop("GCOV_PREFIX", None)


def flush(prefix: str) -> int:
    """Write the counts of every copy that ran since the last flush under
    `prefix`, then zero them. Returns how many copies were written."""
    old = os.environ.get("GCOV_PREFIX")
    set_prefix(prefix)
    n = 0
    try:
        for obj in instrumented_objects():
            if obj.moved():
                obj.dump()
                obj.reset()
                n += 1
    finally:
        set_prefix(old)
    return n
