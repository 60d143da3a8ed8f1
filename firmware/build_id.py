#!/usr/bin/env python3
"""Firmware identity: what a build was made from, as hashes (stdlib only).

Two hashes per firmware image, both SHA-256 over (name, content hash) pairs:

* the **firmware id** covers what the chip runs: the image name, its own
  defines (e.g. RTOD_TEST_BUILD=1) and the files of its sketch folder and of
  the rtod_link library. The same sources give the same id whether they are
  built for the ATmega328P (avr.mk), the ESP32 (arduino-cli) or natively (the
  rig's core). Its first 32 bits are compiled in as RTOD_FIRMWARE_ID and
  reported by the boards (TLM_IDENT, BRIDGE_IDENT: docs/protocol.md).
* the **module hash** of a native build adds the rig's Arduino core
  (emu/core), the installed AVR Arduino core whose portable sources it
  compiles (arduino-core-avr, `arduino_avr_dir()`) and the build
  description (CMakeLists.txt, firmware/sketch_prep.py): a native module whose module hash differs
  from the source tree's is stale.

File keys are relative to their root ("sketch/config.h", "rtod_link/...",
"core/...") so the ids do not depend on where the checkout lives.

Used three ways: by CMake and avr.mk at build time (`header`, `manifest`
subcommands write rtod_build_id.h and <image>.manifest.json, rewriting them
only when their content changes), and imported by the rig at run time
(rtod_link.native, rtod_tools) to compare a build with the tree.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import stat
import sys
import time
from pathlib import Path

SCHEMA = 1
SKETCH_SUFFIXES = (".ino", ".h", ".hpp", ".c", ".cpp")
SOURCE_SUFFIXES = (".h", ".hpp", ".c", ".cpp", ".inc")
# the native core: its sources and its linker script (binding.ld: which
# objects sit outside the fast-forward's compare; an edit rebuilds the
# modules, and moves module_hash, never firmware_id)
CORE_SUFFIXES = SOURCE_SUFFIXES + (".ld",)
LINK_ROOT = "firmware/rtod_link/src"
CORE_ROOT = "emu/core"
# the build description: CMake and the IDE-style sketch preprocessing
BUILD_DESCRIPTION = ("CMakeLists.txt", "firmware/sketch_prep.py")
# Debian's arduino-core-avr; RTOD_ARDUINO_AVR points the build at another copy
ARDUINO_AVR_DEFAULT = "/usr/share/arduino/hardware/arduino/avr"


def arduino_avr_dir() -> Path:
    """The installed AVR Arduino core (cores/arduino, libraries/) the native
    builds compile their portable layer from."""
    return Path(os.environ.get("RTOD_ARDUINO_AVR") or ARDUINO_AVR_DEFAULT)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# Content hashes already taken in this process, by path: (stat key, hash).
# The rig computes a tree's identity for every board it builds (the stale-
# module guard, rtod_link.native), ~150 files a time; a file whose stat
# (mtime, ctime, size, inode, device) is what it was is not read again. An
# entry is kept only when the file had not changed for _SETTLED_NS before it
# was read: a write within the file system clock's tick after the read could
# leave its times as they were (git's "racy" case), so such a file is read
# again next time. ctime cannot be set back by a user (touch -r, cp -p).
_HASHES: dict[str, tuple[tuple, str]] = {}
_SETTLED_NS = 2_000_000_000


def _file_sha(path: str, st: os.stat_result) -> str:
    key = (st.st_mtime_ns, st.st_ctime_ns, st.st_size, st.st_ino, st.st_dev)
    hit = _HASHES.get(path)
    if hit is not None and hit[0] == key:
        return hit[1]
    read_at = time.time_ns()
    with open(path, "rb") as f:
        h = _sha(f.read())
    if read_at - max(st.st_mtime_ns, st.st_ctime_ns) > _SETTLED_NS:
        _HASHES[path] = (key, h)
    return h


def _suffix(name: str) -> str:
    i = name.rfind(".")                  # as pathlib's PurePath.suffix
    return name[i:] if 0 < i < len(name) - 1 else ""


def _entries(root: Path, suffixes: tuple[str, ...], recursive: bool) -> list[tuple[str, str, os.stat_result]]:
    """(key relative to root, path, stat) of the files below root with these
    suffixes, not hidden, in the order of their path parts; `recursive`: in
    every folder below it too (not through links to folders). The files a
    pathlib rglob/iterdir with is_file() finds, without its per-path cost."""
    out = []
    stack = [("", os.fspath(root))]
    if not os.path.isdir(stack[0][1]):
        return []
    while stack:
        rel, d = stack.pop()
        try:
            it = os.scandir(d)
        except OSError:
            continue
        with it:
            for e in it:
                name = e.name
                try:
                    if recursive and e.is_dir(follow_symlinks=False):
                        stack.append((f"{rel}{name}/", e.path))
                        continue
                    if name.startswith(".") or _suffix(name) not in suffixes or not e.is_file():
                        continue
                    st = os.stat(e.path)      # a link's target, as is_file()
                except OSError:
                    continue
                out.append((rel + name, e.path, st))
    out.sort(key=lambda t: t[0].split("/"))
    return out


def file_hashes(tree: Path, sketch_dir: str, native: bool, libraries: list[str] | tuple = ()) -> dict[str, str]:
    """Content hash of every file that goes into an image, by key. The
    sketch's src/ folder (recursive, the IDE compiles it) and each library
    folder the sketch uses (rtod_emu.libraries; keys sketch/lib/<folder>/...)
    count as the sketch's own files."""
    tree = Path(tree)
    out: dict[str, str] = {}
    roots = [("sketch", tree / sketch_dir, SKETCH_SUFFIXES, False),
             ("sketch/src", tree / sketch_dir / "src", SKETCH_SUFFIXES, True),
             ("rtod_link", tree / LINK_ROOT, SOURCE_SUFFIXES, True)]
    roots += [(f"sketch/lib/{Path(d).name}", Path(d), SKETCH_SUFFIXES, True) for d in libraries]
    if native:
        roots.append(("core", tree / CORE_ROOT, CORE_SUFFIXES, True))
        avr = arduino_avr_dir()
        roots.append(("arduino-avr/cores/arduino", avr / "cores" / "arduino", SOURCE_SUFFIXES, False))
        roots += [(f"arduino-avr/libraries/{d.name}/src", d / "src", SOURCE_SUFFIXES, True)
                  for d in sorted((avr / "libraries").glob("*"))]
    for key, root, suffixes, rec in roots:
        for rel, path, st in _entries(root, suffixes, rec):
            out[f"{key}/{rel}"] = _file_sha(path, st)
    if native:
        for name in BUILD_DESCRIPTION:
            cm = tree / name
            try:
                st = os.stat(cm)
            except OSError:
                continue
            if stat.S_ISREG(st.st_mode):
                out[name] = _file_sha(os.fspath(cm), st)
    return out


def _digest(tag: str, items: list[str]) -> str:
    h = hashlib.sha256(f"rtod-{tag}-{SCHEMA}".encode())
    for it in items:
        h.update(b"\0" + it.encode())
    return h.hexdigest()


def identity(tree: Path, image: str, sketch_dir: str, defines: list[str], board: str = "",
             native: bool = True, libraries: list[str] | tuple = ()) -> dict:
    """The manifest of one image built from `tree`: ids and per-file hashes."""
    files = file_hashes(tree, sketch_dir, native, libraries)
    defs = sorted(d for d in defines if d)
    fw_items = [image, *defs] + [f"{k}={v}" for k, v in sorted(files.items())
                                 if k.startswith(("sketch/", "rtod_link/"))]
    firmware_id = _digest("firmware", fw_items)
    m = {
        "schema": SCHEMA,
        "image": image,
        "board": board,
        "sketch_dir": sketch_dir,
        "defines": defs,
        "firmware_id": firmware_id,
        "firmware_id32": int(firmware_id[:8], 16),
        "files": files,
    }
    if libraries:
        m["libraries"] = [str(d) for d in libraries]
    if native:
        core_items = [firmware_id, board] + [f"{k}={v}" for k, v in sorted(files.items())
                                             if not k.startswith(("sketch/", "rtod_link/"))]
        m["module_hash"] = _digest("module", core_items)
    return m


def changed_files(old: dict, new: dict) -> list[str]:
    """Keys that differ between two manifests' file maps (changed, added, removed)."""
    a, b = old.get("files", {}), new.get("files", {})
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def _write_if_changed(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_file() and path.read_text() == text:
        return
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def header_text(m: dict) -> str:
    return ("// generated by firmware/build_id.py: do not edit\n"
            "#pragma once\n"
            f"#define RTOD_FIRMWARE_ID 0x{m['firmware_id32']:08x}UL\n"
            f"#define RTOD_FIRMWARE_ID_HEX \"{m['firmware_id']}\"\n"
            f"#define RTOD_MODULE_HASH \"{m.get('module_hash', '')}\"\n")


def manifest_text(m: dict) -> str:
    return json.dumps(m, indent=1, sort_keys=True) + "\n"


def entry_text(m: dict, module: str) -> str:
    """The native module's entry point (emu/core/rtod_module.h): its import
    name and identity, with the manifest embedded."""
    manifest = json.dumps(m, sort_keys=True)
    return ("// generated by firmware/build_id.py: do not edit\n"
            "#include \"rtod_build_id.h\"\n"
            "#include \"rtod_module.h\"\n\n"
            "static const RtodImageInfo kImage = {\n"
            f"    \"{module}\", \"{m['image']}\", RTOD_FIRMWARE_ID, RTOD_FIRMWARE_ID_HEX, RTOD_MODULE_HASH,\n"
            f"    R\"rtodmanifest({manifest})rtodmanifest\"}};\n\n"
            f"RTOD_MODULE_ENTRY({module}, kImage)\n")


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv == ["--arduino-avr-dir"]:
        print(arduino_avr_dir())
        return 0
    ap = argparse.ArgumentParser(description="Write an image's rtod_build_id.h and manifest (rig build step).")
    ap.add_argument("--tree", required=True, help="source tree root")
    ap.add_argument("--image", required=True)
    ap.add_argument("--sketch", required=True, help="sketch folder, relative to the tree")
    ap.add_argument("--board", default="")
    ap.add_argument("--define", action="append", default=[], help="an image define (NAME or NAME=VALUE)")
    ap.add_argument("--library", action="append", default=[], help="a library folder the sketch uses (its files)")
    ap.add_argument("--avr", action="store_true", help="a chip build (no native core in the identity)")
    ap.add_argument("--header", help="write rtod_build_id.h here")
    ap.add_argument("--manifest", help="write the JSON manifest here")
    ap.add_argument("--entry", help="write the native module's entry point (image_entry.cpp) here")
    ap.add_argument("--module", help="the native module's import name (with --entry), e.g. _romeo_ble")
    ap.add_argument("--print", action="store_true", help="print the manifest")
    a = ap.parse_args(argv)
    m = identity(Path(a.tree), a.image, a.sketch, a.define, a.board, native=not a.avr, libraries=a.library)
    if a.header:
        _write_if_changed(Path(a.header), header_text(m))
    if a.manifest:
        _write_if_changed(Path(a.manifest), manifest_text(m))
    if a.entry:
        if not a.module:
            ap.error("--entry needs --module")
        _write_if_changed(Path(a.entry), entry_text(m, a.module))
    if a.print:
        sys.stdout.write(manifest_text(m))
    return 0


if __name__ == "__main__":
    sys.exit(main())
