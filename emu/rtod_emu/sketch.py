"""Any Arduino sketch folder as a native board image (`rtod sketch build/run`).

A sketch folder (``<dir>/<dir name>.ino`` plus other ``.ino``/``.h``/``.cpp``
files, as the Arduino IDE opens it) becomes the image
``sketch_<board>_<12 hex of its absolute path>``, built by the same CMake
function as the rig's own images (`rtod_board_module`, CMakeLists.txt) into
the rig's build folder and checked by the same stale-firmware guard
(`rtod_link.native`: a module is used only while its module hash matches the
sources, else it is rebuilt). The folders known to the build are listed in
``<tree>/build/native/rtod_sketches.cmake``, which CMakeLists.txt includes;
this module adds a folder there when it is built. A listed sketch is built
only by name (never by a whole-tree build), and it leaves the list when its
build fails, when its folder is gone, and at the end of a pytest session
whose temporary folder holds it (rtod_emu.native.register_sketch).

`run_sketch` runs an image in virtual time and reports what it did:
``serial_out`` (the text of port 0), ``pin_events``, ``firmware_error``,
``sim_time_s`` and ``wall_time_s``.
"""
from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Any

from rtod_link import native

from . import libraries
from . import native as emu_native

__all__ = ["BOARDS", "SketchError", "sketch_image", "build_sketch", "run_sketch"]

#: board option -> the core's board (rtod_board_module BOARD)
BOARDS = {"romeo": "ROMEO", "huzzah32": "HUZZAH32"}


class SketchError(ValueError):
    """The folder is not a sketch the rig can build (the message says why)."""


def sketch_folder(path: str | Path) -> Path:
    d = Path(path).expanduser().resolve()
    if d.is_file() and d.suffix == ".ino":
        d = d.parent
    if not d.is_dir():
        raise SketchError(f"{path}: no such sketch folder")
    main = d / f"{d.name}.ino"
    if not main.is_file():
        raise SketchError(f"{d}: a sketch folder holds {d.name}.ino (the Arduino IDE's rule)")
    if '"' in str(d) or "\\" in str(d):
        raise SketchError(f"{d}: the path must not contain quotes or backslashes")
    return d


def sketch_image(path: str | Path, board: str) -> str:
    """The image name of a sketch folder built for a board ('romeo', 'huzzah32')."""
    if board not in BOARDS:
        raise SketchError(f"unknown board {board!r}; one of {', '.join(BOARDS)}")
    d = sketch_folder(path)
    return f"sketch_{board}_{hashlib.sha256(str(d).encode()).hexdigest()[:12]}"


def _register(tree: Path, image: str, folder: Path, board: str, libs) -> bool:
    """Add the folder to the build's sketch list (once) with its libraries
    (rtod_emu.libraries); True when the libraries changed."""
    bdir = native.native_build_dir(tree)
    with native.build_lock(bdir):
        changed = libraries.write_cmake(bdir, f"_{image}", libs, folder)
        emu_native.register_sketch(bdir, f"_{image}", folder, BOARDS[board])
    return changed


def build_sketch(path: str | Path, board: str = "romeo", library_dirs: list[str | Path] | tuple = ()) -> dict[str, Any]:
    """Build (or find up to date) the native image of a sketch folder, with
    the libraries it includes (rtod_emu.libraries: `library_dirs` are the
    --library folders).

    Returns image, module path, firmware id, the libraries, whether it was
    rebuilt and the seconds it took. Raises SketchError, or
    native.FirmwareBuildError with the compiler's output (or the symbol a
    module lacks: the build then fails and leaves no module)."""
    folder = sketch_folder(path)
    image = sketch_image(folder, board)
    tree = native.source_tree()
    if tree is None:
        raise SketchError("building a sketch needs the rig's source tree (set RTOD_REPO to a checkout)")
    try:
        libs = libraries.resolve(folder, board, library_dirs)
        libs_changed = _register(tree, image, folder, board, libs)
    except ValueError as e:
        raise SketchError(str(e)) from None
    n0 = len(native.REBUILDS)
    t0 = time.perf_counter()
    if libs_changed:   # the manifest's library list is the old one: its hash cannot tell
        so = native.rebuild(image, tree, ["libraries"])
        manifest = native.read_manifest(so)
    else:
        so, manifest = native.locate(image)
    rebuilt = len(native.REBUILDS) > n0
    if rebuilt:
        missing = libraries.check_symbols(so)
        if missing:
            so.unlink(missing_ok=True)   # never "up to date" next time
            raise native.FirmwareBuildError(f"{folder}: the image does not link: undefined symbol {missing} "
                                            "(a function declared but defined nowhere, or a library source not found)")
    return {"image": image, "sketch": str(folder), "board": board, "module": str(so),
            "firmware_id": f"{(manifest or {}).get('firmware_id32', 0):08x}",
            "libraries": [str(lib.root) for lib in libs.libraries],
            "rebuilt": rebuilt, "build_s": round(time.perf_counter() - t0, 3)}


def run_sketch(path: str | Path, board: str = "romeo", seconds: float = 10.0, serial_in: bytes = b"",
               max_pin_events: int = 10_000, fast_forward: bool = True,
               library_dirs: list[str | Path] | tuple = (), stimulus=None) -> dict[str, Any]:
    """Build if needed, then run the sketch for `seconds` of virtual time.

    `serial_in` is sent to port 0 once the sketch has called Serial.begin(),
    one byte after the other at its baud; `stimulus` (rtod_emu.stimulus) is
    what else the world does: pin levels and pulses, analog values, serial
    bytes at given times, the WiFi link, I2C peers. A firmware crash stops
    the run and is reported in ``firmware_error``, not raised."""
    from . import stimulus as stim
    from .board import Board

    built = build_sketch(path, board, library_dirs)
    b = Board(built["image"])
    if not fast_forward:
        b.set_config({"fast_forward": 0})
    end = int(round(seconds * 1e9))
    error = None
    events: list[list[int]] = []
    n_events = 0
    st = stim.merge(stimulus or stim.Stimulus(), stim.Stimulus(serial=[(None, 0, serial_in)] if serial_in else []))
    inputs = stim.Applier(b, st, board == "huzzah32")
    t0 = time.perf_counter()
    try:
        while b.now_ns < end:
            inputs.apply_due()
            step = 1_000_000 if inputs.at_begin else 100_000_000   # bytes waiting for begin(): look every 1 ms
            for e in b.step(inputs.next_stop(min(end, b.now_ns + step))).pin_events:
                n_events += 1
                if len(events) < max_pin_events:
                    events.append([e.t_ns, e.pin, e.kind, e.value])
    except RuntimeError as e:
        error = str(e)
    wall = time.perf_counter() - t0
    out = b.uart_take_tx_bytes(0)
    return {**built, "serial_out": out.decode("utf-8", errors="replace"), "serial_out_bytes": len(out),
            "pin_events": events, "pin_events_total": n_events, "firmware_error": error,
            "sim_time_s": b.now_ns / 1e9, "wall_time_s": round(wall, 4), "stats": b.stats()}
