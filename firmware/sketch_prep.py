#!/usr/bin/env python3
"""Sketch preprocessing as the Arduino IDE does it (stdlib only; a build step).

`<sketch>.ino.cpp` is made from a sketch folder's `.ino` files the way
arduino-builder 1.3 makes it, so any sketch the IDE builds builds natively:

1. the `.ino` files are concatenated, the main one (named after the folder)
   first, the others in alphabetical order, after `#include <Arduino.h>`,
   each behind a `#line 1 "<file>"` so diagnostics point at the `.ino`;
2. that text goes through the board's preprocessor (`c++ -E` with the
   board's defines and include path) and only the lines that came from the
   `.ino` files are kept (arduino-builder's ctags_target_for_gcc_minus_e);
3. `arduino-ctags` (Debian's arduino-ctags, the IDE's own ctags) lists their
   functions: `-u --language-force=c++ -f - --c++-kinds=svpf
   --fields=KSTtzns --line-directives`, the IDE's arguments;
4. a prototype `<return type> <name><signature>;` is added for every
   free function that has none yet (not for class/struct/namespace members
   and not for templates), `static` kept, each behind a `#line` to its
   definition, at the line of the first function definition of the main
   file (the top of it when it has none), as arduino-builder inserts them.

Not done (as arduino-builder 1.3 does not either, or rig limits): functions
in `.cpp` files of the sketch get no prototypes (C++ rules apply there);
template functions get none; library detection (the rig's libraries are all
on the include path, emu/core/README.md).

Command line (CMakeLists.txt, rtod_board_module):
  sketch_prep.py --out OUT.ino.cpp --cxx c++ [--define D]... [--include DIR]...
                 [--idirafter DIR] MAIN.ino [OTHER.ino ...]
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

CTAGS_ARGS = ["-u", "--language-force=c++", "-f", "-", "--c++-kinds=svpf", "--fields=KSTtzns",
              "--line-directives"]
_MARKER = re.compile(r'^#\s*(?:line\s+)?(\d+)\s+"((?:[^"\\]|\\.)*)"')
_SCOPES = ("class", "struct", "union", "namespace", "enum")


class PrepError(RuntimeError):
    """The sketch cannot be preprocessed (the message says why)."""


def ctags_program() -> str:
    prog = shutil.which(os.environ.get("RTOD_CTAGS", "arduino-ctags"))
    if prog is None:
        raise PrepError("arduino-ctags is not installed (apt-get install arduino-ctags; tools/setup.sh "
                        "does), or set RTOD_CTAGS to the IDE's ctags")
    return prog


def merged_source(inos: list[Path]) -> str:
    """Step 1: the .ino files concatenated after Arduino.h."""
    parts = ["#include <Arduino.h>\n"]
    for p in inos:
        text = p.read_text(errors="replace")
        if not text.endswith("\n"):
            text += "\n"
        parts.append(f'#line 1 "{p}"\n{text}')
    return "".join(parts)


def sketch_lines_only(preprocessed: str, inos: list[Path]) -> str:
    """Step 2: the preprocessor's output reduced to the lines from the .ino files."""
    names = {str(p) for p in inos}
    out, keep = [], False
    for line in preprocessed.splitlines():
        m = _MARKER.match(line)
        if m:
            keep = m.group(2) in names
            if keep:
                out.append(f'#line {m.group(1)} "{m.group(2)}"')
            continue
        if keep:
            out.append(line)
    return "\n".join(out) + "\n"


def parse_tags(text: str) -> list[dict]:
    tags = []
    for line in text.splitlines():
        cols = line.split("\t")
        if len(cols) < 4:
            continue
        tag = {"name": cols[0], "file": cols[1], "code": cols[2]}
        for f in cols[3:]:
            k, _, v = f.partition(":")
            tag[k] = v
        tags.append(tag)
    return tags


def prototypes(tags: list[dict]) -> list[dict]:
    """Step 4: the prototypes to add, in the order of their definitions."""
    declared = {t["name"] for t in tags if t.get("kind") == "prototype"}
    seen, out = set(), []
    for t in tags:
        if t.get("kind") != "function" or t["name"] in declared:
            continue
        if any(s in t for s in _SCOPES) or "::" in t["name"]:
            continue
        ret = t.get("returntype", "")
        sig = t.get("signature", "")
        if not ret or ret.startswith("template") or "template" in t["code"][:40]:
            continue
        if "=" in sig:   # a default argument: arduino-builder adds no prototype (it would repeat the default)
            continue
        key = (t["name"], sig)
        if key in seen:
            continue
        seen.add(key)
        code = t["code"].removeprefix("/^")
        static = "static " if re.match(r"\s*(?:inline\s+)?static\b|\s*static\b", code) else ""
        out.append({"text": f"{static}{ret} {t['name']}{sig};", "file": t["file"], "line": int(t["line"])})
    return out


def insertion_line(tags: list[dict], main: Path) -> int:
    for t in tags:
        if t.get("kind") == "function" and t["file"] == str(main) and not any(s in t for s in _SCOPES):
            return int(t["line"])
    return 1


def preprocess(inos: list[Path], cxx: str, cpp_args: list[str]) -> str:
    """The generated <sketch>.ino.cpp for the .ino files (main first)."""
    inos = [p.resolve() for p in inos]
    merged = merged_source(inos)
    r = subprocess.run([cxx, "-E", "-x", "c++", "-w", *cpp_args, "-"], input=merged, text=True,
                       capture_output=True)
    if r.returncode != 0:
        raise PrepError(f"preprocessing {inos[0].name} failed:\n{r.stderr[-4000:]}")
    filtered = sketch_lines_only(r.stdout, inos)
    with tempfile.NamedTemporaryFile("w", suffix=".cpp", delete=False) as f:
        f.write(filtered)
        tmp = f.name
    try:
        # errors=replace: arduino-ctags 5.8 can print stray bytes in a signature (a string default argument)
        c = subprocess.run([ctags_program(), *CTAGS_ARGS, tmp], text=True, errors="replace", capture_output=True)
    finally:
        os.unlink(tmp)
    if c.returncode != 0:
        raise PrepError(f"arduino-ctags failed on {inos[0].name}:\n{c.stderr[-2000:]}")
    tags = parse_tags(c.stdout)
    protos = prototypes(tags)
    if not protos:
        return merged
    at = insertion_line(tags, inos[0])
    block = "".join(f'#line {p["line"]} "{p["file"]}"\n{p["text"]}\n' for p in protos)
    block += f'#line {at} "{inos[0]}"\n'
    lines = merged.splitlines(keepends=True)
    # merged: line 1 Arduino.h, line 2 #line of the main file, its line k at k + 2
    idx = min(at + 1, len(lines))
    return "".join(lines[:idx]) + block + "".join(lines[idx:])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Preprocess a sketch's .ino files as the Arduino IDE does.")
    ap.add_argument("inos", nargs="+", type=Path, help="main .ino first, then the others")
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--cxx", default="c++")
    ap.add_argument("--define", action="append", default=[])
    ap.add_argument("--include", action="append", default=[])
    ap.add_argument("--idirafter", action="append", default=[])
    ap.add_argument("--std", default="gnu++17")
    a = ap.parse_args(argv)
    cpp_args = [f"-std={a.std}"] + [f"-D{d}" for d in a.define] + [f"-I{i}" for i in a.include]
    for d in a.idirafter:
        cpp_args += ["-idirafter", d]
    try:
        text = "// generated by firmware/sketch_prep.py: do not edit\n" + preprocess(a.inos, a.cxx, cpp_args)
    except PrepError as e:
        print(f"sketch_prep: {e}", file=sys.stderr)
        return 1
    a.out.parent.mkdir(parents=True, exist_ok=True)
    if not (a.out.is_file() and a.out.read_text() == text):
        a.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
