"""Finding a native module that was built from the sources in front of you.

A native module is C++ the rig compiles into a Python extension: a firmware
image compiled with the rig's core (`rtod_emu._<image>`), the co-simulation
kernel (`rtod_emu._kernel`), the PyNN replica's tick (`rtod_host._pynn`).
Testing yesterday's module against today's sources is worse than no test, so
the rig never loads one blindly. This service sits below the emulator and
the host (both load modules through it; docs/architecture.md, "Packages and
layers"); the emulator's own part (its list of extra sketch folders, the
firmware variants, `python -m rtod_emu.native`) is rtod_emu.native.

* The **source tree** is `$RTOD_REPO` if set, else the checkout this package
  lives in (a folder with CMakeLists.txt and firmware/build_id.py), else none
  (an installed wheel: its modules are used as they are).
* Every module has a manifest (`_<image>.manifest.json` beside it, the same
  JSON inside it): the hashes of every file it was built from
  (firmware/build_id.py). With a source tree, a module is used only when its
  module hash equals the tree's.
* Candidates, in order: the rig's own build folder `<tree>/build/native`
  (also setup's: pyproject.toml build-dir), `$RTOD_NATIVE_DIR`, the
  installed package (PACKAGES: where CMakeLists.txt installs it). None
  matching -> the module is rebuilt into `<tree>/build/native` (CMake +
  Ninja, only that target, on the board cores setup compiled there: a few
  seconds after an edit; docs/benchmarks.md), with progress lines as it goes
  and a notice that names the files that changed; a failed build's message
  starts with the first compiler error (rtod_link.build_log).
  `RTOD_STALE_FIRMWARE=error` refuses instead, as does a machine without the
  build tools: `StaleFirmware` names the changed files and the command that
  rebuilds.
* `RTOD_COVERAGE=1` selects the coverage build instead: gcov-instrumented
  modules in `<tree>/build/coverage` (the only candidate then, built and
  rebuilt there like build/native; tools/rtod_tools/coverage). Normal runs
  never load it. `RTOD_SANITIZE=1`: the ASan + UBSan build in build/asan.
"""
from __future__ import annotations

import contextlib
import fcntl
import functools
import importlib.machinery
import importlib.util
import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["NativeModuleMissing", "StaleFirmware", "FirmwareBuildError", "source_tree", "locate",
           "load_rig_module", "rebuild", "tree_identity", "build_id_module", "read_manifest",
           "on_build_failure", "module_kind", "REBUILD_HINT"]

REBUILD_HINT = "make setup   (or: pip install --no-build-isolation -e .)"
# (image, changed files, seconds) of every rebuild in this process: the
# rig's pytest plugin lists them at the end of a run
REBUILDS: list[tuple[str, list[str], float]] = []
_PKG = Path(__file__).resolve().parent   # <tree>/firmware/rtod_link/python/rtod_link in a checkout
# the package each of the rig's own modules is installed in (CMakeLists.txt
# rtod_identity_install); every other module is a firmware image of the
# emulator's
RIG_MODULES = {"kernel": "rtod_emu", "pynn": "rtod_host"}
IMAGE_PACKAGE = "rtod_emu"
# callables (build folder, target) run when a build of a target fails
# (rtod_emu.native: a listed sketch leaves the list, so it breaks no other build)
_FAILURE_HOOKS: list = []


def package_of(image: str) -> str:
    """The Python package module `_<image>` belongs to (is installed in)."""
    return RIG_MODULES.get(image, IMAGE_PACKAGE)


def module_kind(image: str) -> str:
    """What `image` is, as the rebuild notices name it."""
    return "native module" if image in RIG_MODULES else "firmware image"


def on_build_failure(hook) -> None:
    """Run `hook(build folder, target)` whenever a build of a target fails
    (once per hook)."""
    if hook not in _FAILURE_HOOKS:
        _FAILURE_HOOKS.append(hook)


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
    here = _PKG.parents[3]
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


def module_file_in(d: Path, image: str) -> Path | None:
    for suf in _suffixes():
        p = d / f"_{image}{suf}"
        if p.is_file():
            return p
    return None


def _installed(image: str) -> Path | None:
    fullname = f"{package_of(image)}._{image}"
    try:
        spec = importlib.util.find_spec(fullname)
    except (ImportError, ValueError):
        spec = None
    origin = getattr(spec, "origin", None) if spec is not None else None
    if origin and os.path.isfile(origin):
        return Path(origin)
    pkg = sys.modules.get(package_of(image))   # find_spec imported it (when it is there)
    for d in list(getattr(pkg, "__path__", [])):
        p = module_file_in(Path(d), image)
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
        p = module_file_in(native_build_dir(tree), image)
        return [p] if p else []
    if tree is not None:
        p = module_file_in(native_build_dir(tree), image)
        if p:
            out.append(p)
    env = os.environ.get("RTOD_NATIVE_DIR")
    if env:
        p = module_file_in(Path(env), image)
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
            raise NativeModuleMissing(f"native module {package_of(image)}._{image} is not installed "
                                      f"({module_kind(image)} {image!r}) and there is no source tree to build it from")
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
            raise NativeModuleMissing(f"native module {package_of(image)}._{image} is not built; build it with: "
                                      f"{REBUILD_HINT}")
        raise StaleFirmware(image, changed, "RTOD_STALE_FIRMWARE=error")
    so = rebuild(image, tree, changed)
    return so, read_manifest(so)


_RIG_MODULES: dict[str, object] = {}


def load_rig_module(name: str = "kernel"):
    """The rig's own native module `<package>._<name>` (RIG_MODULES: the
    co-simulation kernel, the PyNN replica's tick), checked fresh like a
    firmware image; loaded once per process (it holds no global state:
    every kernel object is an instance)."""
    mod = _RIG_MODULES.get(name)
    if mod is not None:
        return mod
    if name not in RIG_MODULES:
        raise NativeModuleMissing(f"{name!r} is not one of the rig's own modules ({', '.join(RIG_MODULES)})")
    origin, _manifest = locate(name)
    fullname = f"{package_of(name)}._{name}"
    loader = importlib.machinery.ExtensionFileLoader(fullname, str(origin))
    spec = importlib.util.spec_from_file_location(fullname, str(origin), loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    _RIG_MODULES[name] = mod
    return mod


def tool_problem() -> str | None:
    if shutil.which("cmake") is None:
        return "cmake is not installed"
    if shutil.which("c++") is None and shutil.which("g++") is None:
        return "no C++ compiler"
    try:
        import pybind11  # noqa: F401
    except ImportError:
        return "pybind11 is not installed in this Python"
    return None


def run_build_step(cmd: list[str], cwd: Path, log: Path, label: str) -> None:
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
def build_lock(bdir: Path):
    """Builds into one folder are serialised across processes."""
    bdir.mkdir(parents=True, exist_ok=True)
    with open(bdir / ".rtod-build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def configure_build(tree: Path, bdir: Path) -> None:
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
    run_build_step(cmd, tree, build_log_path(bdir, "configure"), f"configuring {bdir}")


def rebuild(image: str, tree: Path | None = None, changed: list[str] | None = None) -> Path:
    """Build `image` into <tree>/build/native (configuring it once); returns
    the module file. Serialised across processes by a lock file."""
    tree = tree or source_tree()
    if tree is None:
        raise NativeModuleMissing("no source tree to rebuild from")
    problem = tool_problem()
    if problem:
        raise StaleFirmware(image, changed or [], f"cannot rebuild here: {problem}")
    bdir = native_build_dir(tree)
    kind = module_kind(image) + (" (coverage)" if coverage_mode() else "")
    what = ", ".join((changed or [])[:4]) or "no module matched the sources"
    print(f"rtod: rebuilding {kind} {image} ({what}) ...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    with build_lock(bdir):
        try:
            configure_build(tree, bdir)
            run_build_step(["cmake", "--build", str(bdir), "--target", f"_{image}"], tree,
                           build_log_path(bdir, f"_{image}"), f"building {image}")
        except FirmwareBuildError:
            for hook in _FAILURE_HOOKS:
                hook(bdir, f"_{image}")
            raise
    so = module_file_in(bdir, image)
    if so is None:
        raise FirmwareBuildError(f"the build of {image!r} finished but left no module in {bdir}")
    dt = time.perf_counter() - t0
    REBUILDS.append((image, list(changed or []), dt))
    print(f"rtod: rebuilt {kind} {image} ({what}) in {dt:.1f} s", file=sys.stderr, flush=True)
    return so


def manifest_summary(m: dict | None) -> dict[str, Any]:
    """The identity fields worth reporting (summaries, JUnit properties)."""
    if not m:
        return {}
    return {"image": m.get("image"), "firmware_id": f"{m.get('firmware_id32', 0):08x}",
            "module_hash": (m.get("module_hash") or "")[:16]}
