"""Finding a native board module that was built from the sources in front of you.

A native module (`rtod_emu._<image>`) is the firmware compiled with the
rig's core. Testing yesterday's module against today's sources is worse than
no test, so the rig never loads one blindly:

* The **source tree** is `$RTOD_REPO` if set, else the checkout this package
  lives in (a folder with CMakeLists.txt and firmware/build_id.py), else none
  (an installed wheel: its modules are used as they are).
* Every module has a manifest (`_<image>.manifest.json` beside it, the same
  JSON inside it): the hashes of every file it was built from
  (firmware/build_id.py). With a source tree, a module is used only when its
  module hash equals the tree's.
* Candidates, in order: the rig's own build folder `<tree>/build/native`
  (also setup's: pyproject.toml build-dir), `$RTOD_NATIVE_DIR`, the
  installed package. None matching -> the image is rebuilt into
  `<tree>/build/native` (CMake + Ninja, only that image, on the board cores
  setup compiled there: a few seconds after an edit; docs/benchmarks.md),
  with progress lines as it goes and a notice that names the files that
  changed; a failed build's message starts with the first compiler error
  (rtod_emu.build_log). `RTOD_STALE_FIRMWARE=error` refuses instead, as does a
  machine without the build tools: `StaleFirmware` names the changed files
  and the command that rebuilds.
* `RTOD_COVERAGE=1` selects the coverage build instead: gcov-instrumented
  modules in `<tree>/build/coverage` (the only candidate then, built and
  rebuilt there like build/native; tools/rtod_tools/coverage). Normal runs
  never load it.
"""
from __future__ import annotations

import contextlib
import fcntl
import functools
import importlib.machinery
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["NativeModuleMissing", "StaleFirmware", "FirmwareBuildError", "source_tree", "locate",
           "rebuild", "build_variant", "register_sketch", "forget_sketch", "forget_sketches_under",
           "tree_identity", "build_id_module", "REBUILD_HINT"]

REBUILD_HINT = "make setup   (or: pip install --no-build-isolation -e .)"
# (image, changed files, seconds) of every rebuild in this process: the
# rig's pytest plugin lists them at the end of a run
REBUILDS: list[tuple[str, list[str], float]] = []
_PKG = Path(__file__).resolve().parent


class NativeModuleMissing(ImportError):
    """The native module of an image has not been built."""


class StaleFirmware(RuntimeError):
    """Every built module of an image is older than its sources."""

    def __init__(self, image: str, changed: list[str], why: str = ""):
        self.image = image
        self.changed = changed
        shown = ", ".join(changed[:6]) + (f" (+{len(changed) - 6} more)" if len(changed) > 6 else "")
        super().__init__(
            f"native module of firmware image {image!r} is stale: {shown or 'its build description'} "
            f"changed since it was built{'; ' + why if why else ''}. Rebuild with: {REBUILD_HINT}")


class FirmwareBuildError(RuntimeError):
    """Rebuilding a native image failed (compiler output in the message)."""


def _is_tree(p: Path) -> bool:
    return (p / "CMakeLists.txt").is_file() and (p / "firmware" / "build_id.py").is_file()


def source_tree() -> Path | None:
    """The firmware source tree the rig runs (see the module docstring)."""
    env = os.environ.get("RTOD_REPO")
    if env:
        p = Path(env).expanduser().resolve()
        if not _is_tree(p):
            raise NativeModuleMissing(f"RTOD_REPO={env}: not a spiking-rtod-rig tree "
                                      "(no CMakeLists.txt and firmware/build_id.py there)")
        return p
    here = _PKG.parents[1]
    return here if _is_tree(here) else None


@functools.lru_cache(maxsize=None)
def _load_build_id(path: str):
    spec = importlib.util.spec_from_file_location("rtod_firmware_build_id", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def build_id_module(tree: Path | None = None):
    """firmware/build_id.py of the tree (the one definition of identity)."""
    tree = tree or source_tree()
    if tree is None:
        raise NativeModuleMissing("no source tree (set RTOD_REPO to a checkout)")
    return _load_build_id(str(tree / "firmware" / "build_id.py"))


def tree_identity(image: str, definition: dict, tree: Path | None = None, native: bool = True) -> dict:
    """The manifest a build of `image` from the tree would have now."""
    tree = tree or source_tree()
    bid = build_id_module(tree)
    return bid.identity(tree, image, definition["sketch_dir"], definition.get("defines", []),
                        definition.get("board", ""), native=native, libraries=definition.get("libraries", ()))


# ------------------------------------------------------------------ candidates
def _suffixes() -> list[str]:
    return list(importlib.machinery.EXTENSION_SUFFIXES)


def _so_in(d: Path, image: str) -> Path | None:
    for suf in _suffixes():
        p = d / f"_{image}{suf}"
        if p.is_file():
            return p
    return None


def _installed(image: str) -> Path | None:
    fullname = f"rtod_emu._{image}"
    try:
        spec = importlib.util.find_spec(fullname)
    except (ImportError, ValueError):
        spec = None
    origin = getattr(spec, "origin", None) if spec is not None else None
    if origin and os.path.isfile(origin):
        return Path(origin)
    import rtod_emu

    for d in list(getattr(rtod_emu, "__path__", [])):
        p = _so_in(Path(d), image)
        if p is not None:
            return p
    return None


def coverage_mode() -> bool:
    """True when the rig runs the gcov-instrumented build (RTOD_COVERAGE=1)."""
    return os.environ.get("RTOD_COVERAGE", "") not in ("", "0")


def sanitize_mode() -> bool:
    """True when the rig runs the AddressSanitizer + UBSan build
    (RTOD_SANITIZE=1, `make test-asan`: build/asan; the process needs the
    ASan runtime preloaded)."""
    return os.environ.get("RTOD_SANITIZE", "") not in ("", "0")


def native_build_dir(tree: Path) -> Path:
    if sanitize_mode():
        return tree / "build" / "asan"
    return tree / "build" / ("coverage" if coverage_mode() else "native")


def _candidates(image: str, tree: Path | None) -> list[Path]:
    out: list[Path] = []
    if coverage_mode() or sanitize_mode():   # instrumented modules only: never fall back to a normal one
        if tree is None:
            raise NativeModuleMissing("RTOD_COVERAGE=1 / RTOD_SANITIZE=1 need a source tree (set RTOD_REPO to a "
                                      "checkout)")
        p = _so_in(native_build_dir(tree), image)
        return [p] if p else []
    if tree is not None:
        p = _so_in(native_build_dir(tree), image)
        if p:
            out.append(p)
    env = os.environ.get("RTOD_NATIVE_DIR")
    if env:
        p = _so_in(Path(env), image)
        if p:
            out.append(p)
    p = _installed(image)
    if p and p not in out:
        out.append(p)
    return out


def read_manifest(so: Path) -> dict | None:
    m = so.with_name(so.name.split(".")[0] + ".manifest.json")
    try:
        return json.loads(m.read_text())
    except (OSError, ValueError):
        return None


# ------------------------------------------------------------------ lookup
def locate(image: str) -> tuple[Path, dict | None]:
    """The module file to load for `image` and its manifest; rebuilds a
    stale image (or raises StaleFirmware / NativeModuleMissing)."""
    tree = source_tree()
    cands = _candidates(image, tree)
    if tree is None:
        if not cands:
            raise NativeModuleMissing(f"native module rtod_emu._{image} is not installed (firmware image "
                                      f"{image!r}) and there is no source tree to build it from")
        return cands[0], read_manifest(cands[0])
    manifests = [(c, read_manifest(c)) for c in cands]
    definition = next((m for _, m in manifests if m), None)
    if definition is not None:
        now = tree_identity(image, definition, tree)
        for c, m in manifests:
            if m and m.get("module_hash") == now["module_hash"]:
                return c, m
        changed = build_id_module(tree).changed_files(manifests[0][1] or definition, now) if manifests else []
    else:
        changed = []
    if os.environ.get("RTOD_STALE_FIRMWARE", "rebuild") == "error":
        if not cands:
            raise NativeModuleMissing(f"native module rtod_emu._{image} is not built; build it with: {REBUILD_HINT}")
        raise StaleFirmware(image, changed, "RTOD_STALE_FIRMWARE=error")
    so = rebuild(image, tree, changed)
    return so, read_manifest(so)


_RIG_MODULES: dict[str, object] = {}


def load_rig_module(name: str = "kernel"):
    """The rig's own native module `rtod_emu._<name>` (the co-simulation
    kernel), checked fresh like a firmware image; loaded once per process
    (it holds no global state: every kernel object is an instance)."""
    mod = _RIG_MODULES.get(name)
    if mod is not None:
        return mod
    origin, _manifest = locate(name)
    loader = importlib.machinery.ExtensionFileLoader(f"rtod_emu._{name}", str(origin))
    spec = importlib.util.spec_from_file_location(f"rtod_emu._{name}", str(origin), loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    _RIG_MODULES[name] = mod
    return mod


def _tool_problem() -> str | None:
    if shutil.which("cmake") is None:
        return "cmake is not installed"
    if shutil.which("c++") is None and shutil.which("g++") is None:
        return "no C++ compiler"
    try:
        import pybind11  # noqa: F401
    except ImportError:
        return "pybind11 is not installed in this Python"
    return None


def _run(cmd: list[str], cwd: Path, log: Path, label: str) -> None:
    """Run a configure or build step: progress lines to stderr as it goes,
    the full output in `log`; a failure raises FirmwareBuildError whose first
    line is the first compiler error and whose second is the log's path."""
    from . import build_log

    rc, out = build_log.run(cmd, cwd, log, label)
    if rc != 0:
        raise FirmwareBuildError(build_log.failure_message(out, log, f"`{' '.join(cmd)}` ({rc})"))


def build_log_path(bdir: Path, what: str) -> Path:
    """Where the full output of the last build of `what` in `bdir` is kept."""
    return bdir / "logs" / f"{what}.log"


@contextlib.contextmanager
def _build_lock(bdir: Path):
    """Builds into one folder are serialised across processes."""
    bdir.mkdir(parents=True, exist_ok=True)
    with open(bdir / ".rtod-build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def _cached(bdir: Path, var: str) -> str | None:
    try:
        for line in (bdir / "CMakeCache.txt").read_text().splitlines():
            if line.startswith(f"{var}:"):
                return line.split("=", 1)[1]
    except OSError:
        pass
    return None


def _configure(tree: Path, bdir: Path) -> None:
    """Configure the build folder once (later changes to the sketch list
    reconfigure by themselves: CMake watches it)."""
    if (bdir / "CMakeCache.txt").is_file():
        return
    import pybind11

    cmd = ["cmake", "-S", str(tree), "-B", str(bdir), "-DCMAKE_BUILD_TYPE=Release",
           f"-Dpybind11_DIR={pybind11.get_cmake_dir()}", f"-DPython_EXECUTABLE={sys.executable}",
           f"-DRTOD_COVERAGE={'ON' if coverage_mode() else 'OFF'}",
           f"-DRTOD_SANITIZE={'ON' if sanitize_mode() else 'OFF'}"]
    if shutil.which("ninja"):
        cmd += ["-G", "Ninja"]
    _run(cmd, tree, build_log_path(bdir, "configure"), f"configuring {bdir}")


def rebuild(image: str, tree: Path | None = None, changed: list[str] | None = None) -> Path:
    """Build `image` into <tree>/build/native (configuring it once); returns
    the module file. Serialised across processes by a lock file."""
    tree = tree or source_tree()
    if tree is None:
        raise NativeModuleMissing("no source tree to rebuild from")
    problem = _tool_problem()
    if problem:
        raise StaleFirmware(image, changed or [], f"cannot rebuild here: {problem}")
    bdir = native_build_dir(tree)
    kind = ("native module" if image in ("kernel", "pynn") else "firmware image") + (" (coverage)" if coverage_mode() else "")
    what = ", ".join((changed or [])[:4]) or "no module matched the sources"
    print(f"rtod: rebuilding {kind} {image} ({what}) ...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    with _build_lock(bdir):
        try:
            _configure(tree, bdir)
            _run(["cmake", "--build", str(bdir), "--target", f"_{image}"], tree, build_log_path(bdir, f"_{image}"),
                 f"building {image}")
        except FirmwareBuildError:
            # a sketch that does not compile leaves the build's list: it can
            # break no other build (register_sketch adds it again next time)
            forget_sketch(bdir, f"_{image}")
            raise
    so = _so_in(bdir, image)
    if so is None:
        raise FirmwareBuildError(f"the build of {image!r} finished but left no module in {bdir}")
    dt = time.perf_counter() - t0
    REBUILDS.append((image, list(changed or []), dt))
    print(f"rtod: rebuilt {kind} {image} ({what}) in {dt:.1f} s", file=sys.stderr, flush=True)
    return so


#: the build folder's list of extra sketch folders (CMakeLists.txt
#: RTOD_SKETCH_LIST): one rtod_board_module line per module
SKETCH_LIST = "rtod_sketches.cmake"
_LIST_ENTRY = re.compile(r'^rtod_board_module\((_\w+) "([^"]+)" \w+(?: [^)]*)?\)$')


def _edit_list(bdir: Path, keep) -> None:
    """Rewrite the build folder's sketch list with the entries `keep(name,
    folder)` accepts; lines of an older format and entries whose folder is
    gone always leave. Written only when it changes (CMake reconfigures when
    it does). The caller holds _build_lock(bdir)."""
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
    _build_lock(bdir)."""
    if '"' in str(folder) or any(c in " ()\"" for d in defines for c in d):
        raise FirmwareBuildError(f"{folder}: a sketch path or define with quotes, spaces or brackets cannot be listed")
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
    The caller holds _build_lock(bdir)."""
    _edit_list(bdir, lambda n, f: n != name)


def forget_sketches_under(root: Path | str, tree: Path | None = None) -> int:
    """Take every sketch whose folder lies under `root` (a test session's
    temporary folder) off the sketch lists of the tree's build folders
    (build/native and build/coverage). Returns how many left."""
    tree = tree or source_tree()
    if tree is None:
        return 0
    root = Path(root).resolve()
    n = 0
    for bdir in (tree / "build" / "native", tree / "build" / "coverage"):
        if not (bdir / SKETCH_LIST).is_file():
            continue
        with _build_lock(bdir):
            before = len((bdir / SKETCH_LIST).read_text().splitlines())
            _edit_list(bdir, lambda _n, f: not f.resolve().is_relative_to(root))
            n += before - len((bdir / SKETCH_LIST).read_text().splitlines())
    return n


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

    tree = tree or source_tree()
    if tree is None:
        raise NativeModuleMissing("no source tree to build a variant with (set RTOD_REPO to a checkout)")
    sketch = Path(sketch_dir).expanduser().resolve()
    if not (sketch / f"{sketch.name}.ino").is_file():
        raise FirmwareBuildError(f"{sketch}: not a sketch folder (no {sketch.name}.ino in it)")
    _, definition = locate(like)
    if not definition:
        raise FirmwareBuildError(f"image {like!r} has no manifest to take its board and defines from")
    problem = _tool_problem()
    if problem:
        raise FirmwareBuildError(f"cannot build the variant {sketch}: {problem}")
    key = hashlib.sha256(f"{sketch}\0{like}".encode()).hexdigest()[:8]
    name = f"_{like}_v{key}"
    bdir = native_build_dir(tree)   # shares the core's objects with the tree's own images
    t0 = time.perf_counter()
    with _build_lock(bdir):
        register_sketch(bdir, name, sketch, definition["board"], definition.get("defines", []))
        try:
            _configure(tree, bdir)
            _run(["cmake", "--build", str(bdir), "--target", name], tree, build_log_path(bdir, name),
                 f"building variant {sketch.name} (like {like})")
        except FirmwareBuildError:
            forget_sketch(bdir, name)   # as rebuild: a broken variant breaks no other build
            raise
    so = _so_in(bdir, name[1:])
    if so is None:
        raise FirmwareBuildError(f"the build of the variant {sketch} finished but left no module in {bdir}")
    dt = time.perf_counter() - t0
    if dt > 1.0:
        print(f"rtod: built firmware variant {sketch} (like {like}) in {dt:.1f} s", file=sys.stderr, flush=True)
    return so


def manifest_summary(m: dict | None) -> dict[str, Any]:
    """The identity fields worth reporting (summaries, JUnit properties)."""
    if not m:
        return {}
    return {"image": m.get("image"), "firmware_id": f"{m.get('firmware_id32', 0):08x}",
            "module_hash": (m.get("module_hash") or "")[:16]}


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
            path, m = locate(name)
            print(f"{name:16s} {(m or {}).get('firmware_id32', 0):08x}  {path}")
        except (NativeModuleMissing, StaleFirmware, FirmwareBuildError) as e:
            print(f"{name:16s} error: {e}", file=sys.stderr)
            rc = 1
    return rc


if __name__ == "__main__":
    sys.exit(main())
