"""The emulator's part of the native-module service (rtod_link.native holds
the service itself: finding a module built from the sources in front of
you, the stale check, rebuilds, the build folder and its logs).

Here: the build folder's list of extra sketch folders (`rtod sketch build`,
rtod_emu.sketch; firmware variants), the firmware variants
(`build_variant`: a changed copy of a sketch built like an image, replayed
against a recording) and `python -m rtod_emu.native [IMAGE ...]`, which
checks images against the tree and rebuilds the stale ones.
"""
from __future__ import annotations

import os
import re
import sys
import time
from pathlib import Path

from rtod_link import native as svc

__all__ = ["SKETCH_LIST", "register_sketch", "forget_sketch", "forget_sketches_under", "build_variant", "main"]

#: the build folder's list of extra sketch folders (CMakeLists.txt
#: RTOD_SKETCH_LIST): one rtod_board_module line per module
SKETCH_LIST = "rtod_sketches.cmake"
_LIST_ENTRY = re.compile(r'^rtod_board_module\((_\w+) "([^"]+)" \w+(?: [^)]*)?\)$')


def _edit_list(bdir: Path, keep) -> None:
    """Rewrite the build folder's sketch list with the entries `keep(name,
    folder)` accepts; lines of an older format and entries whose folder is
    gone always leave. Written only when it changes (CMake reconfigures when
    it does). The caller holds svc.build_lock(bdir)."""
    lst = bdir / SKETCH_LIST
    if not lst.is_file():
        return
    old = lst.read_text().splitlines(keepends=True)
    new = [x for x in old if (m := _LIST_ENTRY.match(x.rstrip("\n"))) and Path(m.group(2)).is_dir()
           and keep(m.group(1), Path(m.group(2)))]
    if new != old:
        lst.write_text("".join(new))


def register_sketch(bdir: Path, name: str, folder: Path, board: str, defines: list[str] | tuple = ()) -> None:
    """Add a module built from any sketch folder to the build folder's list
    (once): target `name`, the core of `board`, the -D `defines`. Listed
    modules are built only when asked for by name (never by a whole-tree
    build: CMakeLists.txt RTOD_MODULE_LISTED); one that fails to build
    leaves the list again (rebuild), as do entries whose folder is gone (a
    test's temporary sketch) and, at the end of a pytest session, those in
    its temporary folders (forget_sketches_under). The caller holds
    svc.build_lock(bdir)."""
    if '"' in str(folder) or any(c in " ()\"" for d in defines for c in d):
        raise svc.FirmwareBuildError(f"{folder}: a sketch path or define with quotes, spaces or brackets cannot be listed")
    bdir.mkdir(parents=True, exist_ok=True)
    line = f'rtod_board_module({name} "{folder}" {board}{"".join(" " + d for d in defines)})\n'
    lst = bdir / SKETCH_LIST
    if not lst.is_file():
        lst.write_text("")
    # one line per target: an entry of the same name with another board or
    # defines would be a second target of that name (a configure error)
    _edit_list(bdir, lambda n, f: True)
    old = lst.read_text().splitlines(keepends=True)
    keep = [x for x in old if x == line or not x.startswith(f"rtod_board_module({name} ")]
    if line not in keep:
        keep.append(line)
    if keep != old:
        lst.write_text("".join(keep))


def forget_sketch(bdir: Path, name: str) -> None:
    """Take module `name` off the build folder's sketch list (if listed).
    The caller holds svc.build_lock(bdir)."""
    _edit_list(bdir, lambda n, f: n != name)


def forget_sketches_under(root: Path | str, tree: Path | None = None) -> int:
    """Take every sketch whose folder lies under `root` (a test session's
    temporary folder) off the sketch lists of the tree's build folders
    (build/native and build/coverage). Returns how many left."""
    tree = tree or svc.source_tree()
    if tree is None:
        return 0
    root = Path(root).resolve()
    n = 0
    for bdir in (tree / "build" / "native", tree / "build" / "coverage"):
        if not (bdir / SKETCH_LIST).is_file():
            continue
        with svc.build_lock(bdir):
            before = len((bdir / SKETCH_LIST).read_text().splitlines())
            _edit_list(bdir, lambda _n, f: not f.resolve().is_relative_to(root))
            n += before - len((bdir / SKETCH_LIST).read_text().splitlines())
    return n


# a listed sketch whose build fails leaves the list: it can break no other
# build (register_sketch adds it again next time)
svc.on_build_failure(forget_sketch)


def build_variant(sketch_dir: str | os.PathLike, like: str, tree: Path | None = None) -> Path:
    """Build the sketch in `sketch_dir` (a folder named after its .ino, e.g. a
    changed copy of firmware/romeo_ble) as a native module with the board
    and defines of image `like` (romeo_ble_test: ROMEO, RTOD_TEST_BUILD=1),
    into the tree's native build folder (listed like any sketch folder,
    register_sketch: the board's core is compiled once for the images, the
    sketches and the variants; an
    unchanged variant costs a no-op build). Returns the module file;
    `Board(..., module_file=...)` loads it. Its image name is
    `<like>_v<8 hex digits of the folder's path>`."""
    import hashlib

    tree = tree or svc.source_tree()
    if tree is None:
        raise svc.NativeModuleMissing("no source tree to build a variant with (set RTOD_REPO to a checkout)")
    sketch = Path(sketch_dir).expanduser().resolve()
    if not (sketch / f"{sketch.name}.ino").is_file():
        raise svc.FirmwareBuildError(f"{sketch}: not a sketch folder (no {sketch.name}.ino in it)")
    _, definition = svc.locate(like)
    if not definition:
        raise svc.FirmwareBuildError(f"image {like!r} has no manifest to take its board and defines from")
    problem = svc.tool_problem()
    if problem:
        raise svc.FirmwareBuildError(f"cannot build the variant {sketch}: {problem}")
    key = hashlib.sha256(f"{sketch}\0{like}".encode()).hexdigest()[:8]
    name = f"_{like}_v{key}"
    bdir = svc.native_build_dir(tree)   # shares the core's objects with the tree's own images
    t0 = time.perf_counter()
    with svc.build_lock(bdir):
        register_sketch(bdir, name, sketch, definition["board"], definition.get("defines", []))
        try:
            svc.configure_build(tree, bdir)
            svc.run_build_step(["cmake", "--build", str(bdir), "--target", name], tree,
                               svc.build_log_path(bdir, name), f"building variant {sketch.name} (like {like})")
        except svc.FirmwareBuildError:
            forget_sketch(bdir, name)   # as rebuild: a broken variant breaks no other build
            raise
    so = svc.module_file_in(bdir, name[1:])
    if so is None:
        raise svc.FirmwareBuildError(f"the build of the variant {sketch} finished but left no module in {bdir}")
    dt = time.perf_counter() - t0
    if dt > 1.0:
        print(f"rtod: built firmware variant {sketch} (like {like}) in {dt:.1f} s", file=sys.stderr, flush=True)
    return so


def main(argv: list[str] | None = None) -> int:
    """`python -m rtod_emu.native [IMAGE ...]`: check each image (default:
    all, and the kernel) against the tree and rebuild the stale ones."""
    import argparse

    from .images import IMAGES

    ap = argparse.ArgumentParser(prog="python -m rtod_emu.native",
                                 description="Check native modules against the source tree; rebuild stale ones.")
    ap.add_argument("images", nargs="*", help=f"images (default: all of {', '.join(IMAGES)} and kernel; also pynn)")
    args = ap.parse_args(argv)
    names = args.images or [*IMAGES, "kernel"]
    rc = 0
    for name in names:
        try:
            path, m = svc.locate(name)
            print(f"{name:16s} {(m or {}).get('firmware_id32', 0):08x}  {path}")
        except (svc.NativeModuleMissing, svc.StaleFirmware, svc.FirmwareBuildError) as e:
            print(f"{name:16s} error: {e}", file=sys.stderr)
            rc = 1
    return rc


if __name__ == "__main__":
    sys.exit(main())
