"""Arduino libraries for `rtod sketch`, found as arduino-cli finds them.

A sketch's `#include <Name.h>` is resolved by header name against the
libraries in, first to last:

1. ``libraries/`` next to the sketch (a folder beside ``<sketch>.ino``),
2. each ``--library DIR`` (a library folder, or a folder of libraries),
3. ``RTOD_LIBRARIES`` (folders separated by ``:``, the same two kinds),
4. the sketchbook's ``libraries/`` (``RTOD_SKETCHBOOK``, default ``~/Arduino``).

A library folder has one of the two layouts of the Arduino library
specification: 1.5 (``library.properties`` and ``src/``, compiled
recursively, ``src/`` on the include path) or 1.0 (sources at the root and
in ``utility/``, both on the include path). ``architectures=`` in
``library.properties`` is respected (``avr`` for the ROMEO, ``esp32`` for
the HUZZAH32, ``*`` for both): a library for another architecture is not a
candidate. Among candidates for one header the one whose folder is named
after the header wins, then the earlier location. Headers the rig itself
provides (its core, its libraries: emu/core, EEPROM and Wire of the AVR
core) are never taken from a library folder: the rig's models of Serial,
Wire, SPI, Servo... are what the board has. Libraries' own includes are
resolved the same way, transitively.

The sketch's ``src/`` folder (the IDE's convention for code shipped with a
sketch) is compiled recursively, as arduino-cli does.

`resolve()` gives the libraries and sources; `cmake_text()` the per-image
file that CMakeLists.txt's `rtod_board_module` includes
(``<build>/<target>.libraries.cmake``).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Library", "Resolution", "ARCHITECTURES", "library_at", "search_folders", "resolve", "cmake_text",
           "write_cmake", "check_symbols"]

#: board option -> the architecture name of library.properties
ARCHITECTURES = {"romeo": "avr", "huzzah32": "esp32"}
SOURCE_SUFFIXES = (".c", ".cpp")
HEADER_SUFFIXES = (".h", ".hpp")
_INCLUDE = re.compile(r'^[ \t]*#[ \t]*include[ \t]*[<"]([^>"]+)[>"]', re.M)
_CORE = Path(__file__).resolve().parents[1] / "core"


@dataclass
class Library:
    name: str
    root: Path
    layout: str                      # "1.5" or "1.0"
    architectures: list[str]
    include_dirs: list[Path]
    sources: list[Path]
    headers: set[str] = field(default_factory=set)   # names an #include can give

    def supports(self, arch: str) -> bool:
        return "*" in self.architectures or arch in self.architectures


@dataclass
class Resolution:
    libraries: list[Library]
    sketch_sources: list[Path]       # the sketch's src/ folder, recursive
    unresolved: list[str]            # headers found nowhere (system headers, or missing: the compiler says)


def _properties(path: Path) -> dict[str, str]:
    out: dict[str, str] = {}
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return out
    for line in text.splitlines():
        if "=" in line and not line.lstrip().startswith("#"):
            k, v = line.split("=", 1)
            out[k.strip()] = v.strip()
    return out


def _files(root: Path, suffixes: tuple[str, ...], recursive: bool) -> list[Path]:
    if not root.is_dir():
        return []
    it = root.rglob("*") if recursive else root.iterdir()
    return sorted(p for p in it if p.is_file() and p.suffix in suffixes and not p.name.startswith("."))


def library_at(root: Path) -> Library | None:
    """The library in folder `root`, or None when it holds none."""
    root = Path(root)
    if not root.is_dir():
        return None
    props = _properties(root / "library.properties")
    archs = [a.strip() for a in props.get("architectures", "*").split(",") if a.strip()] or ["*"]
    name = props.get("name", root.name)
    if (root / "library.properties").is_file() and (root / "src").is_dir():
        src = root / "src"
        incs = [src]
        sources = _files(src, SOURCE_SUFFIXES, True)
        headers = {p.name for p in _files(src, HEADER_SUFFIXES, False)}
        layout = "1.5"
    else:
        incs = [root] + ([root / "utility"] if (root / "utility").is_dir() else [])
        sources = _files(root, SOURCE_SUFFIXES, False) + _files(root / "utility", SOURCE_SUFFIXES, False)
        headers = {p.name for p in _files(root, HEADER_SUFFIXES, False)}
        layout = "1.0"
    if not headers:
        return None
    return Library(name, root.resolve(), layout, archs, [d.resolve() for d in incs],
                   [s.resolve() for s in sources], headers)


def _libraries_in(folder: Path) -> list[Library]:
    """`folder` is a library itself, or holds libraries (one per subfolder)."""
    lib = library_at(folder) if (folder / "library.properties").is_file() else None
    if lib is not None:
        return [lib]
    subs = [library_at(d) for d in sorted(folder.iterdir()) if d.is_dir() and not d.name.startswith(".")] \
        if folder.is_dir() else []
    found = [s for s in subs if s is not None]
    if not found:
        lib = library_at(folder)
        return [lib] if lib is not None else []
    return found


def search_folders(sketch: Path, extra: list[str | Path] | tuple = ()) -> list[Path]:
    """Where libraries are looked for, first to last (the module docstring)."""
    out = [Path(sketch) / "libraries"] + [Path(d).expanduser() for d in extra]
    out += [Path(d).expanduser() for d in os.environ.get("RTOD_LIBRARIES", "").split(os.pathsep) if d]
    book = Path(os.environ.get("RTOD_SKETCHBOOK") or Path.home() / "Arduino").expanduser()
    out.append(book / "libraries")
    seen, uniq = set(), []
    for d in out:
        r = d.resolve()
        if r not in seen and r.is_dir():
            seen.add(r)
            uniq.append(r)
    return uniq


def _rig_headers(board: str) -> set[str]:
    """Header names the rig's own include path answers for this board."""
    from rtod_link import native

    names: set[str] = set()
    dirs = [_CORE]
    if board == "romeo":
        dirs += [d for d in (_CORE / "libraries").iterdir() if d.is_dir()]
        try:
            bid = native.build_id_module()
            avr = bid.arduino_avr_dir() / "libraries"
            dirs += [avr / "EEPROM" / "src", avr / "Wire" / "src"]
        except Exception:   # no tree: the core's own folders only
            pass
    else:
        dirs.append(_CORE / "esp32")
    for d in dirs:
        for p in _files(d, HEADER_SUFFIXES, True):
            rel = p.relative_to(d).as_posix()
            names.add(rel)
            if "/" not in rel:
                names.add(p.name)
    return names


def _includes(files: list[Path]) -> list[str]:
    out: list[str] = []
    for f in files:
        try:
            text = f.read_text(errors="replace")
        except OSError:
            continue
        for m in _INCLUDE.finditer(text):
            if m.group(1) not in out:
                out.append(m.group(1))
    return out


def resolve(sketch: str | Path, board: str, extra: list[str | Path] | tuple = ()) -> Resolution:
    """The libraries a sketch folder uses (transitively) and its src/ sources."""
    sketch = Path(sketch).resolve()
    arch = ARCHITECTURES[board]
    candidates: list[tuple[int, Library]] = []
    for rank, folder in enumerate(search_folders(sketch, extra)):
        candidates += [(rank, lib) for lib in _libraries_in(folder)]
    rig = _rig_headers(board)
    local = {p.relative_to(sketch).as_posix() for p in _files(sketch, HEADER_SUFFIXES + (".ino",), False)}
    src = sketch / "src"
    sketch_sources = _files(src, SOURCE_SUFFIXES, True)
    pending = _files(sketch, (".ino",) + SOURCE_SUFFIXES + HEADER_SUFFIXES, False) + \
        _files(src, SOURCE_SUFFIXES + HEADER_SUFFIXES, True)
    chosen: list[Library] = []
    unresolved: list[str] = []
    seen_headers: set[str] = set()
    scanned: set[Path] = set()
    while pending:
        files = [f for f in pending if f not in scanned]
        scanned.update(files)
        pending = []
        for h in _includes(files):
            if h in seen_headers or h in rig or h in local or h.startswith("src/"):
                continue
            seen_headers.add(h)
            base = h.rsplit("/", 1)[-1]
            if any(base in lib.headers for lib in chosen):
                continue
            fits = [(rank, lib) for rank, lib in candidates if base in lib.headers and lib.supports(arch)]
            if not fits:
                unresolved.append(h)
                continue
            stem = base.rsplit(".", 1)[0]
            rank, lib = min(fits, key=lambda rl: (rl[1].root.name != stem and rl[1].name != stem, rl[0]))
            chosen.append(lib)
            pending += lib.sources + [p for d in lib.include_dirs for p in _files(d, HEADER_SUFFIXES, lib.layout == "1.5")]
    return Resolution(chosen, sketch_sources, unresolved)


def _q(p: Path | str) -> str:
    s = str(p)
    if '"' in s or "\\" in s or "$" in s or ";" in s:
        raise ValueError(f"{s}: a library path must not contain quotes, backslashes, '$' or ';'")
    return f'"{s}"'


def cmake_text(r: Resolution, sketch: Path) -> str:
    """The per-image file rtod_board_module includes (CMakeLists.txt)."""
    roots = [lib.root for lib in r.libraries]
    incs = [d for lib in r.libraries for d in lib.include_dirs]
    srcs = list(r.sketch_sources) + [s for lib in r.libraries for s in lib.sources]
    lines = ["# written by rtod_emu.libraries for " + str(sketch)]
    for var, items in (("RTOD_SKETCH_LIB_ROOTS", roots), ("RTOD_SKETCH_LIB_INCS", incs),
                       ("RTOD_SKETCH_LIB_SOURCES", srcs)):
        lines.append(f"set({var}" + "".join(f"\n  {_q(x)}" for x in items) + ")")
    return "\n".join(lines) + "\n"


def write_cmake(bdir: Path, target: str, r: Resolution, sketch: Path) -> bool:
    """Write <bdir>/<target>.libraries.cmake; True when it changed (the
    caller holds the build lock). A change touches the sketch list so that
    CMake reconfigures."""
    path = Path(bdir) / f"{target}.libraries.cmake"
    text = cmake_text(r, sketch)
    try:
        if path.read_text() == text:
            return False
    except OSError:
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    lst = Path(bdir) / "rtod_sketches.cmake"
    if lst.is_file():
        os.utime(lst)
    return True


def check_symbols(so: Path) -> str | None:
    """Load the module in a child process (every symbol bound at once: the
    images link with -z now); the undefined symbol's name, demangled, or
    None when it loads. A fresh child: the module's copy in this process
    would stay loaded."""
    import subprocess
    import sys

    code = "import ctypes, sys\ntry:\n    ctypes.CDLL(sys.argv[1], mode=ctypes.RTLD_LOCAL)\n" \
           "except OSError as e:\n    print(e); sys.exit(3)\n"
    p = subprocess.run([sys.executable, "-c", code, str(so)], capture_output=True, text=True, timeout=120)
    if p.returncode == 0:
        return None
    m = re.search(r"undefined symbol: (\S+)", p.stdout + p.stderr)
    if not m:
        return (p.stdout + p.stderr).strip().splitlines()[-1] if (p.stdout + p.stderr).strip() else "cannot load"
    sym = m.group(1)
    try:
        d = subprocess.run(["c++filt", sym], capture_output=True, text=True, timeout=30).stdout.strip()
    except OSError:
        d = ""
    return f"{d} ({sym})" if d and d != sym else sym
