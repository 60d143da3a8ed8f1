"""The real-binary tier: the Romeo's AVR ELF, the file that gets flashed.

`make -C firmware` (firmware/avr.mk) builds `firmware/build/<image>/<image>.elf`
and writes `<image>.manifest.json` beside it (firmware/build_id.py: the
firmware id of the sources it was built from). The simavr Romeo
(emu/simavr, module `rtod_emu._simavr`, loaded by `Board(image,
core="simavr")`) runs that ELF, so the rig must never run a stale one, the
same rule as for native modules (rtod_link.native):

* an ELF is **current** when its manifest's firmware id equals the tree's
  and no file it is built from (the sketch folder, the rtod_link library,
  avr.mk) is newer than it;
* a stale or missing ELF is rebuilt with `make -C firmware <image>` (only
  that image, serialised across processes by a lock file), with a notice
  naming what changed; `RTOD_STALE_FIRMWARE=error` refuses instead, as does
  a machine without make and avr-gcc: `StaleFirmware` says what to run.
"""
from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from .images import ROMEO_CORES
from rtod_link.native import FirmwareBuildError, NativeModuleMissing, StaleFirmware, build_id_module, source_tree

__all__ = ["AVR_IMAGES", "CORES", "elf_path", "check_elf", "ensure_elf", "symbol_address", "REBUILDS"]

#: Images with an AVR build (firmware/Makefile) -> their defines.
AVR_IMAGES: dict[str, list[str]] = {"romeo_ble": [], "romeo_ble_test": ["RTOD_TEST_BUILD=1"], "romeo_multi": []}
SKETCH = "firmware/romeo_ble"
#: An image's own sketch folder and the sibling folders whose units it uses
#: (firmware/Makefile: SKETCH=, SHARED=); default: romeo_ble's, none.
SKETCHES: dict[str, tuple[str, tuple[str, ...]]] = {"romeo_multi": ("firmware/romeo_multi", ("firmware/romeo_ble",))}
#: Where a Romeo can run: the rig's native core, or its ELF on simavr.
CORES = ROMEO_CORES
#: The function whose entry the decision-margin probe reads (rtod_emu.decisions).
MAXHITS_PUSH = "_ZN7MaxHits4pushEjPj"
# (image, why, seconds) of every ELF rebuilt in this process
REBUILDS: list[tuple[str, str, float]] = []


def _tree() -> Path:
    tree = source_tree()
    if tree is None:
        raise NativeModuleMissing("the simavr tier runs the AVR ELF built from a source tree: set RTOD_REPO to a "
                                  "checkout (an installed rig has no firmware/build)")
    return tree


def elf_path(image: str, tree: Path | None = None) -> Path:
    if image not in AVR_IMAGES:
        raise ValueError(f"image {image!r} has no AVR build; AVR images: {', '.join(AVR_IMAGES)}")
    return (tree or _tree()) / "firmware" / "build" / image / f"{image}.elf"


def sketch_of(image: str) -> tuple[str, tuple[str, ...]]:
    """(sketch folder, shared folders) of an AVR image, relative to the tree."""
    return SKETCHES.get(image, (SKETCH, ()))


def _inputs(tree: Path, image: str = "romeo_ble") -> list[Path]:
    fw = tree / "firmware"
    out = [fw / "avr.mk"]
    sketch, shared = sketch_of(image)
    roots = [(tree / sketch, False), *((tree / d, False) for d in shared), (fw / "rtod_link" / "src", True)]
    for root, rec in roots:
        it = root.rglob("*") if rec else root.iterdir()
        out += [p for p in it if p.is_file() and p.suffix in (".ino", ".h", ".hpp", ".c", ".cpp")]
    return out


def check_elf(image: str, tree: Path | None = None) -> tuple[dict | None, str]:
    """(manifest, "") when the ELF is current, else (manifest or None, why not)."""
    tree = tree or _tree()
    elf = elf_path(image, tree)
    man = elf.with_name(f"{image}.manifest.json")
    if not elf.is_file():
        return None, f"{elf.relative_to(tree)} does not exist"
    try:
        m = json.loads(man.read_text())
    except (OSError, ValueError):
        return None, f"no manifest beside {elf.relative_to(tree)}"
    sketch, shared = sketch_of(image)
    now = build_id_module(tree).identity(tree, image, sketch, AVR_IMAGES[image], native=False,
                                         libraries=[str(tree / d) for d in shared])
    if m.get("firmware_id") != now["firmware_id"]:
        changed = build_id_module(tree).changed_files(m, now)
        return m, (f"firmware id {m.get('firmware_id32', 0):08x} of the ELF is not the tree's "
                   f"{now['firmware_id32']:08x} ({', '.join(changed[:4]) or 'defines'} changed)")
    t_elf = elf.stat().st_mtime
    newer = [p for p in _inputs(tree, image) if p.stat().st_mtime > t_elf]
    if newer:
        return m, f"{', '.join(str(p.relative_to(tree)) for p in newer[:4])} newer than the ELF"
    return m, ""


def _tool_problem() -> str | None:
    for tool in ("make", "avr-gcc"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed (apt-get install make gcc-avr avr-libc arduino-core-avr)"
    return None


def ensure_elf(image: str) -> tuple[Path, dict]:
    """The current ELF of `image` and its manifest, rebuilding a stale one
    (module docstring)."""
    tree = _tree()
    m, why = check_elf(image, tree)
    if not why:
        return elf_path(image, tree), m
    hint = f"make -C firmware {image}"
    if os.environ.get("RTOD_STALE_FIRMWARE", "rebuild") == "error":
        raise StaleFirmware(image, [], f"the AVR ELF is stale ({why}), RTOD_STALE_FIRMWARE=error; run: {hint}")
    problem = _tool_problem()
    if problem:
        raise StaleFirmware(image, [], f"the AVR ELF is stale ({why}) and cannot be rebuilt here: {problem}; "
                                       f"run: {hint}")
    build = tree / "firmware" / "build"
    build.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with open(build / ".rtod-avr.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        m, why_now = check_elf(image, tree)   # another process may have built it meanwhile
        if why_now:
            from rtod_link import build_log

            log = build / "logs" / f"{image}.log"
            rc, out = build_log.run(["make", "-s", "-C", str(tree / "firmware"), image], tree, log,
                                    f"building AVR image {image}")
            if rc != 0:
                raise FirmwareBuildError(build_log.failure_message(out, log, f"`{hint}` ({rc})"))
            m, why_now = check_elf(image, tree)
            if why_now:
                raise FirmwareBuildError(f"`{hint}` finished but the ELF is still not current: {why_now}")
            dt = time.perf_counter() - t0
            REBUILDS.append((image, why, dt))
            print(f"rtod: rebuilt AVR image {image} ({why}) in {dt:.1f} s", file=sys.stderr, flush=True)
    return elf_path(image, tree), m


_SYMBOLS: dict[tuple[str, float], dict[str, int]] = {}


def symbol_address(elf: Path, name: str) -> int | None:
    """The flash byte address of a function symbol of the ELF (avr-nm), or
    None (no such symbol, e.g. inlined; or no avr-nm)."""
    key = (str(elf), Path(elf).stat().st_mtime)
    if key not in _SYMBOLS:
        nm = shutil.which("avr-nm")
        syms: dict[str, int] = {}
        if nm is not None:
            r = subprocess.run([nm, str(elf)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            for line in r.stdout.splitlines():
                parts = line.split()
                if len(parts) == 3 and parts[1] in "tT":
                    syms[parts[2]] = int(parts[0], 16)
        _SYMBOLS[key] = syms
    return _SYMBOLS[key].get(name)
