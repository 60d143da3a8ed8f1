#!/usr/bin/env python3
"""Rewrites imports and module paths after the layout moves of issue 27
(docs/architecture.md, "Packages and layers"). Idempotent, so it can be
re-run on a branch made before the moves (after `git merge`, on the merged
tree):

    python3 tools/layout/rewrite_imports.py [ROOT]   (default: the current folder)

It edits every tracked text file (git ls-files) in place and prints the
files it changed. A module that names left, loaded by its name as a string
(`pytest.importorskip("rtod_emu.native")`), cannot be rewritten: which of
its names the code then uses is not in the statement. Each such place is
printed on stderr as `file:line: check by hand: ...`. The tables below are the whole of the moves:

- MODULES: old dotted module -> new (the file was moved with git mv);
- SYMBOLS: a name that moved from one module to another;
- PATHS: file paths as comments and docs name them;
- MOVED_FILES: a file that left its package: its relative imports name the
  old package absolutely.

Relative imports are read against the file's package (PKG_DIRS), so
`from .protocol import X` in rtod_host and `from ..snn.network import
load_network` in rtod_host.pynn are rewritten as their absolute forms are.

`from M import a, b as c` statements (one line, or parenthesised over
several) are split per new module, in the order the names came."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

LINK = "firmware/rtod_link/python/rtod_link"
MODULES = {
    "rtod_host.protocol": "rtod_link.protocol",
    "rtod_host.trace": "rtod_link.trace",
    "rtod_host.atomic": "rtod_link.atomic",
    "rtod_emu.cosim": "rtod_tools.cosim",
    # the `rtod host` command line (it offers the live view, rtod_tools.view)
    "rtod_host.cli_host": "rtod_tools.cli_host",
    "rtod_emu.build_log": "rtod_link.build_log",
}
# (old module, name, new module)
SYMBOLS = [
    ("rtod_host.runtime", "stop_on_signals", "rtod_link.signals"),
    ("rtod_host.runtime", "STOP_SIGNALS", "rtod_link.signals"),
    # what rtod_emu.cosim re-exported: from where it is defined
    *[("rtod_emu.cosim", n, "rtod_emu.robot") for n in
      ("HOST_ADDR", "ROBOT_ADDR", "NS_PER_MS", "HUZZAH_CONSOLE_PORT", "HUZZAH_LINK_PORT", "ROMEO_LINK_PORT",
       "EmulatedRobot")],
    *[("rtod_emu.cosim", n, "rtod_emu.models.motors") for n in ("MotorTracker", "MOTOR_CODES", "MOTOR_SETTLE_NS")],
    # the image registry, below board/native/simavr/sketch/scenario
    ("rtod_emu.board", "IMAGES", "rtod_emu.images"),
    ("rtod_emu.scenario", "ROMEO_CORES", "rtod_emu.images"),
    ("rtod_emu.sketch", "is_sketch_image", "rtod_emu.images"),
    ("rtod_emu.conformance", "TOLERANCES", "rtod_emu.tolerances"),
    # view: what the machine offers a viewer, below view.cli and view.live
    ("rtod_tools.view.cli", "free_port", "rtod_tools.view.desktop"),
    ("rtod_tools.view.live", "has_display", "rtod_tools.view.desktop"),
    # coverage: the folders, below coverage.cli and coverage.mutate (cli._dirs is folders.dirs)
    ("rtod_tools.coverage.cli", "tree", "rtod_tools.coverage.folders"),
    ("rtod_tools.coverage.cli", "load_map", "rtod_tools.coverage.folders"),
    # the network spec (TOML) does not import the PyNN runner; the loader of both is the registry's
    ("rtod_host.snn.network", "load_network", "rtod_host.snn.registry"),
    # the native-module service, below emu and host (issue 25: the host's
    # PyNN tick loads its module through it); rtod_emu.native keeps the
    # sketch list, the firmware variants and its command line
    *[("rtod_emu.native", n, "rtod_link.native") for n in
      ("NativeModuleMissing", "StaleFirmware", "FirmwareBuildError", "source_tree", "locate", "load_rig_module",
       "rebuild", "tree_identity", "build_id_module", "read_manifest", "REBUILD_HINT", "REBUILDS",
       "coverage_mode", "sanitize_mode", "native_build_dir", "build_log_path", "manifest_summary")],
    # the closed-loop tier comparison runs the host too: above both
    *[("rtod_emu.conformance", n, "rtod_tools.conformance_loop") for n in
      ("run_scenario", "SCENARIO_QUANTA", "SPIKE_WIDTH_TOLERANCE_NS", "_trace_payload_same", "_by_message",
       "_kind_name")],
]
PATHS = {
    "host/rtod_host/protocol.py": f"{LINK}/protocol.py",
    "host/rtod_host/trace.py": f"{LINK}/trace.py",
    "host/rtod_host/atomic.py": f"{LINK}/atomic.py",
    "emu/rtod_emu/cosim.py": "tools/rtod_tools/cosim.py",
    "host/rtod_host/cli_host.py": "tools/rtod_tools/cli_host.py",
    "emu/rtod_emu/build_log.py": f"{LINK}/build_log.py",
    "emu/tests/test_build_log.py": "firmware/tests/test_build_log.py",
}
# a moved file -> the package it was in (its relative imports meant that one)
MOVED_FILES = {"tools/rtod_tools/cosim.py": "rtod_emu", "tools/rtod_tools/cli_host.py": "rtod_host"}
# where each package's files are (to read their relative imports)
PKG_DIRS = {"firmware/rtod_link/python/rtod_link": "rtod_link", "host/rtod_host": "rtod_host",
            "emu/rtod_emu": "rtod_emu", "tools/rtod_tools": "rtod_tools"}

_FROM = re.compile(r"^([ \t]*)from[ \t]+([\w.]+)[ \t]+import[ \t]+(\([^)]*\)|[^\n#(]*[^\n#( \t])([ \t]*#[^\n]*)?$", re.M)


def _names(group: str) -> list[str]:
    g = group.strip()
    if g.startswith("("):
        g = re.sub(r"#[^\n]*", "", g[1:-1])
    return [n.strip() for n in g.replace("\n", " ").split(",") if n.strip()]


def _target(mod: str, name: str) -> tuple[str, str]:
    """(module, name) that `from mod import name` should read."""
    base = name.split()[0]
    for old, sym, new in SYMBOLS:
        if mod == old and base == sym:
            return new, name
    full = f"{mod}.{base}"
    if full in MODULES:
        parent, _, leaf = MODULES[full].rpartition(".")
        return parent, leaf + name[len(base):]
    return MODULES.get(mod, mod), name


def _package_of(rel: str) -> list[str] | None:
    """The dotted package a file's relative imports start from."""
    if rel in MOVED_FILES:
        return MOVED_FILES[rel].split(".")
    for d, pkg in PKG_DIRS.items():
        if rel.startswith(d + "/"):
            return pkg.split(".") + rel[len(d) + 1:].split("/")[:-1]
    return None


def _resolve(mod: str, rel: str) -> str | None:
    """The absolute module of `from mod import` in file rel (None: not known)."""
    if not mod.startswith("."):
        return mod
    pkg = _package_of(rel)
    if pkg is None:
        return None
    dots = len(mod) - len(mod.lstrip("."))
    rest = mod[dots:]
    base = pkg[:len(pkg) - (dots - 1)]
    return ".".join(base + ([rest] if rest else []))


def _relative_form(module: str, pkg: list[str]) -> str | None:
    """`module` relative to package pkg, when both are in one top-level package."""
    parts = module.split(".")
    if parts[0] != pkg[0]:
        return None
    k = 0
    while k < min(len(parts), len(pkg)) and parts[k] == pkg[k]:
        k += 1
    return "." * (len(pkg) - k + 1) + ".".join(parts[k:])


def _statement(m: re.Match, rel: str) -> str:
    ind, mod, group, comment = m.group(1), m.group(2), m.group(3), m.group(4) or ""
    absolute = _resolve(mod, rel)
    if absolute is None:
        return m.group(0)
    names = _names(group)
    groups: dict[str, list[str]] = {}
    for n in names:
        t, nn = _target(absolute, n)
        groups.setdefault(t, []).append(nn)
    moved_file = rel in MOVED_FILES and mod.startswith(".")
    if list(groups) == [absolute] and not moved_file:
        return m.group(0)
    def source(t: str) -> str:
        # a relative import stays relative within its package (not in a moved file)
        if moved_file or not mod.startswith("."):
            return t
        return mod if t == absolute else (_relative_form(t, _package_of(rel)) or t)

    if len(groups) == 1 and all(n == nn for n, nn in zip(names, next(iter(groups.values())))):
        # only the module changed: the statement keeps its layout and comments
        return m.group(0).replace(f"from {mod} import", f"from {source(next(iter(groups)))} import", 1)
    out = []
    for i, (t, ns) in enumerate(groups.items()):
        src = source(t)
        out.append(f"{ind}from {src} import {', '.join(ns)}" + (comment if i == 0 else ""))
    return "\n".join(out)


def rewrite(text: str, rel: str) -> str:
    if rel.endswith(".py"):
        text = _FROM.sub(lambda m: _statement(m, rel), text)
    for old, name, new in SYMBOLS:
        text = re.sub(rf"\b{re.escape(old)}\.{name}\b", f"{new}.{name}", text)
    for old, new in MODULES.items():
        text = re.sub(rf"\b{re.escape(old)}\b", new, text)
    for old, new in PATHS.items():
        text = text.replace(old, new)
    return text


def loaded_by_name(text: str) -> list[tuple[int, str, list[str]]]:
    """Where `text` names, as a string, a module that some names left
    (importorskip("M"), import_module("M")): the rewriter cannot tell which
    names the loaded module is then asked for, so these are for a person to
    check. (line, module, the names that moved from it)."""
    moved: dict[str, list[str]] = {}
    for old, name, _new in SYMBOLS:
        moved.setdefault(old, []).append(name)
    hits = []
    for old, names in moved.items():
        for m in re.finditer(rf"""\b(?:importorskip|import_module|__import__)\(\s*["']{re.escape(old)}["']""", text):
            hits.append((text.count("\n", 0, m.start()) + 1, old, names))
    return sorted(hits)


def main(argv: list[str]) -> int:
    root = Path(argv[1] if len(argv) > 1 else ".").resolve()
    files = subprocess.run(["git", "ls-files"], cwd=root, capture_output=True, text=True, check=True).stdout.split()
    for rel in files:
        # the tables themselves and the rewriter's test (its old paths are its input)
        if rel in ("tools/layout/rewrite_imports.py", "tools/tests/test_layout.py") or rel.startswith("build/"):
            continue
        if not (rel.endswith((".py", ".md", ".toml", ".cpp", ".h", ".txt", ".sh", ".cmake", ".yml", ".cfg"))
                or Path(rel).name in ("Makefile", "run")):
            continue
        p = root / rel
        try:
            text = p.read_text()
        except (UnicodeDecodeError, FileNotFoundError, IsADirectoryError):
            continue
        new = rewrite(text, rel)
        if new != text:
            p.write_text(new)
            print(rel)
        for line, mod, names in loaded_by_name(new):
            print(f"{rel}:{line}: check by hand: {mod!r} is loaded by name; names that moved from it: "
                  + ", ".join(names[:6]) + (", ..." if len(names) > 6 else ""), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
