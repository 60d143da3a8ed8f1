"""Never a stale board: a native module is used only when it was built from
the sources in front of the rig (rtod_link.native; the sketch list and
`python -m rtod_emu.native`: emu/rtod_emu/native.py). These tests work
on a copy of the tree (RTOD_REPO), as a firmware developer's checkout."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def copy_tree(dst: Path) -> Path:
    """The checkout's files (tracked and new, not ignored) copied to dst."""
    r = subprocess.run(["git", "-C", str(REPO), "ls-files", "-co", "--exclude-standard", "-z"],
                       capture_output=True, check=True)
    for rel in r.stdout.decode().split("\0"):
        if not rel:
            continue
        src = REPO / rel
        if src.is_file():
            out = dst / rel
            out.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, out)
    return dst


def set_max_hits(tree: Path, n: int) -> None:
    cfg = tree / "firmware" / "romeo_ble" / "config.h"
    text = cfg.read_text()
    new = re.sub(r"static const uint8_t MAX_HITS = \d+;", f"static const uint8_t MAX_HITS = {n};", text)
    assert new != text
    cfg.write_text(new)


def _env(tree: Path, **extra) -> dict:
    # the checkout's own fresh builds are candidates too (modules are picked
    # by the hash of their sources, never by where they are)
    env = dict(os.environ, RTOD_REPO=str(tree), PYTHONDONTWRITEBYTECODE="1",
               RTOD_NATIVE_DIR=str(REPO / "build" / "native"))
    # a copy compiles what the checkout compiled: the checkout's compiler
    # cache (tools/compiler_cache.cmake), so only what differs is compiled
    env.setdefault("CCACHE_DIR", str(REPO / "build" / "ccache"))
    env.update(extra)
    return env


LOAD = "from rtod_emu.board import Board; b = Board('{image}'); print(hex(b.firmware_id))"


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return copy_tree(tmp_path_factory.mktemp("tree"))


def test_an_unchanged_copy_uses_the_installed_modules(tree):
    r = subprocess.run([sys.executable, "-c", LOAD.format(image="romeo_ble")], env=_env(tree),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "rebuilt" not in r.stderr
    assert not (tree / "build" / "native").exists()


def test_a_changed_source_is_refused_with_the_file_and_the_command(tree, tmp_path):
    t = copy_tree(tmp_path / "t")
    set_max_hits(t, 3)
    env = _env(t, RTOD_STALE_FIRMWARE="error")
    r = subprocess.run([sys.executable, "-c", LOAD.format(image="romeo_ble")], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert "StaleFirmware" in r.stderr and "'romeo_ble' is stale" in r.stderr
    assert "sketch/config.h" in r.stderr
    assert "make setup" in r.stderr
    # the HUZZAH32 image does not contain that file: it still loads
    r = subprocess.run([sys.executable, "-c", LOAD.format(image="huzzah32")], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


MAXHITS_TESTS = ("test_consistent_readings_one_tof_per_four_with_first_value or "
                 "test_single_outlier_restarts_count_from_the_outlier")


def _maxhits(tree: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(tree / "emu" / "tests" / "test_fw_romeo.py"), "-k", MAXHITS_TESTS],
                          cwd=tree, env=_env(tree), capture_output=True, text=True, timeout=600)


def test_max_hits_change_never_passes_against_the_old_module(tree):
    """The issue's check: MAX_HITS 4 -> 3 in config.h, then the maxHits
    tests: they pass on the unchanged copy, and after the change they fail
    against the rebuilt firmware (never pass against the old module)."""
    before = _maxhits(tree)
    assert before.returncode == 0, before.stdout[-3000:]
    set_max_hits(tree, 3)
    try:
        after = _maxhits(tree)
    finally:
        set_max_hits(tree, 4)
    out = after.stdout + after.stderr
    assert after.returncode == 1, out[-3000:]
    assert "2 failed" in out
    assert "rebuilt firmware image romeo_ble" in out or "is stale" in out
    assert (tree / "build" / "native").is_dir()


# ------------------------------------------------------------------ build isolation
def _sketch(folder: Path, body: str = "void setup() { Serial.begin(9600); }\nvoid loop() {}\n") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{folder.name}.ino").write_text(body)
    return folder


def _listed(bdir: Path) -> list[str]:
    from rtod_emu import native

    lst = bdir / native.SKETCH_LIST
    return [m.group(1) for x in lst.read_text().splitlines() if (m := native._LIST_ENTRY.match(x))] \
        if lst.is_file() else []


def test_the_sketch_list_drops_gone_failed_and_temporary_sketches(tmp_path):
    from rtod_emu import native

    t = tmp_path / "tree"
    bdir = t / "build" / "native"
    a, b, c = (_sketch(tmp_path / "session" / n) for n in ("a", "b", "c"))
    keep = _sketch(tmp_path / "kept" / "k")
    bdir.mkdir(parents=True)
    (bdir / native.SKETCH_LIST).write_text("rtod_board_module(_old garbage)\n")
    for name, d in (("_a", a), ("_b", b), ("_k", keep)):
        native.register_sketch(bdir, name, d, "ROMEO")
    native.register_sketch(bdir, "_a", a, "ROMEO")               # once
    assert _listed(bdir) == ["_a", "_b", "_k"]
    native.register_sketch(bdir, "_k", keep, "ROMEO", ["RTOD_Y=2"])   # one line per target
    assert _listed(bdir) == ["_a", "_b", "_k"] and "_k \"" + str(keep) + "\" ROMEO RTOD_Y=2)" in \
        (bdir / native.SKETCH_LIST).read_text()
    assert "garbage" not in (bdir / native.SKETCH_LIST).read_text()
    native.forget_sketch(bdir, "_b")                              # its build failed
    assert _listed(bdir) == ["_a", "_k"]
    shutil.rmtree(a)                                              # its folder is gone
    native.register_sketch(bdir, "_c", c, "HUZZAH32", ["RTOD_X=1"])
    assert _listed(bdir) == ["_k", "_c"]
    assert 'rtod_board_module(_c "' + str(c) + '" HUZZAH32 RTOD_X=1)' in (bdir / native.SKETCH_LIST).read_text()
    # the end of a test session: what lies under its temporary folder leaves
    # (build/native and build/coverage alike)
    cov = t / "build" / "coverage"
    native.register_sketch(cov, "_c", c, "HUZZAH32")
    assert native.forget_sketches_under(tmp_path / "session", tree=t) == 2
    assert _listed(bdir) == ["_k"] and _listed(cov) == []


def test_a_session_takes_its_temporary_sketches_off_the_list(tmp_path):
    """The rig's pytest plugin, at the end of a session: a sketch a test built
    in its tmp_path is no longer listed in the tree's build folder."""
    t = copy_tree(tmp_path / "t")
    bdir = t / "build" / "native"
    test = t / "emu" / "tests" / "test_listed_once.py"
    test.write_text(
        "from rtod_emu import native\n"
        "from rtod_link.native import native_build_dir, source_tree\n"
        "def test_register(tmp_path):\n"
        "    d = tmp_path / 's'\n    d.mkdir()\n    (d / 's.ino').write_text('void setup(){}\\nvoid loop(){}\\n')\n"
        "    native.register_sketch(native_build_dir(source_tree()), '_s', d, 'ROMEO')\n"
        "    assert '_s' in (native_build_dir(source_tree()) / native.SKETCH_LIST).read_text()\n")
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(test)], cwd=t,
                       env=_env(t), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert _listed(bdir) == []


BROKEN = "#include <WiFi.h>\nvoid setup() {}\nvoid loop() {}\n"


def _rtod(tree: Path, *args: str, coverage: bool = False, timeout: float = 1800) -> subprocess.CompletedProcess:
    env = _env(tree, RTOD_COVERAGE="1" if coverage else "0")
    env.pop("RTOD_NATIVE_DIR")   # the copy builds its own modules (its core differs from the checkout's)
    return subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_a_sketch_that_does_not_compile_breaks_no_other_build(tmp_path, small_gcov_tree):
    """The issue's sequence, reduced, on a copy of the tree with a build
    description of its own (the root conftest's small_gcov_tree: trim_build,
    so every module is built there; its gcov build made once per session,
    from scratch, by the coverage build step, and shared with
    test_coverage.py): a sketch that does not compile is built, another
    listed sketch is broken after its build; then `python -m rtod_emu.native`
    still builds a board image, the coverage build step builds the copy's
    `all` (its modules, not the listed sketches: ninja's query of `all`),
    and board tests pass."""
    t = small_gcov_tree
    listed = _sketch(tmp_path / "sk" / "listed")
    broken = _sketch(tmp_path / "sk" / "broken", BROKEN)
    for cov in (False, True):
        bdir = t / "build" / ("coverage" if cov else "native")
        r = _rtod(t, "-m", "rtod_tools.cli", "sketch", "build", str(listed), coverage=cov)
        assert r.returncode == 0, r.stderr[-3000:]
        # the build said what it was doing as it went (which steps: the compiler
        # cache can make the core's compiles too quick to be sampled)
        assert re.search(r"^rtod: building sketch_romeo_\w+: \[\d+/\d+\] \w+", r.stderr, re.M), r.stderr
        r = _rtod(t, "-m", "rtod_tools.cli", "sketch", "build", str(broken), coverage=cov)
        assert r.returncode == 1
        err = r.stderr.splitlines()
        first = next(x for x in err if x.startswith("rtod sketch build: "))
        assert first.startswith(f"rtod sketch build: {t}/emu/core/WiFi.h:") and "only the HUZZAH32" in first
        assert len(_listed(bdir)) == 1                       # the broken one left the list
    (listed / "listed.ino").write_text(BROKEN)               # still listed twice, and does not compile now
    r = _rtod(t, "-m", "rtod_emu.native", "romeo_ble")
    assert r.returncode == 0, r.stderr[-3000:]
    built = dict(x.split()[::2] for x in r.stdout.splitlines())
    assert set(built) == {"romeo_ble"} and built["romeo_ble"].startswith(f"{t}/build/native/"), built
    assert "rebuilt firmware image romeo_ble" in r.stderr
    # the coverage build step builds `all` (romeo_ble's gcov module stays
    # built: test_coverage.py may be loading it on the other worker)
    cov_dir = t / "build" / "coverage"
    r = _rtod(t, "-m", "rtod_tools.cli", "coverage", "build", coverage=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert len(list(cov_dir.glob("_romeo_ble.*.so"))) == 1
    assert json.loads((cov_dir / "_romeo_ble.manifest.json").read_text())["image"] == "romeo_ble"
    # what `all` holds, from ninja itself: the copy's module, not the listed
    # sketch's (a target of the same folder, built only by name)
    ninja = re.search(r"^CMAKE_MAKE_PROGRAM:\w+=(.+)$", (cov_dir / "CMakeCache.txt").read_text(), re.M).group(1)
    q = subprocess.run([ninja, "-C", str(cov_dir), "-t", "query", "all"], capture_output=True, text=True, check=True)
    inputs = q.stdout.split("outputs:")[0].split()
    assert any(x.startswith("_romeo_ble.") for x in inputs), q.stdout
    targets = subprocess.run([ninja, "-C", str(cov_dir), "-t", "targets", "all"], capture_output=True, text=True,
                             check=True).stdout
    sketch_mods = set(re.findall(r"^(_sketch_romeo_\w+\.\S+\.so):", targets, re.M))
    assert sketch_mods, targets[-2000:]                      # the listed sketch is a target of the folder
    assert not sketch_mods & set(inputs), (sketch_mods, inputs)
    r = _rtod(t, "-m", "pytest", "-q", "-p", "no:cacheprovider", "emu/tests/test_fw_romeo.py",
              "-k", "test_consistent_readings_one_tof_per_four_with_first_value or test_single_outlier")
    assert r.returncode == 0 and " passed" in r.stdout, r.stdout[-3000:]


# ------------------------------------------------------------------ the identity's file walk and hash cache
def _build_id():
    from rtod_link import native

    return native.build_id_module(REPO)


def _pathlib_files(root: Path, suffixes, recursive: bool) -> list[Path]:
    """What build_id's walk finds, the way it found it before (pathlib)."""
    if not root.is_dir():
        return []
    it = root.rglob("*") if recursive else root.iterdir()
    return sorted(p for p in it if p.is_file() and p.suffix in suffixes and not p.name.startswith("."))


def test_the_identity_walk_finds_what_pathlib_finds_in_its_order(tmp_path):
    bid = _build_id()
    r = tmp_path / "root"
    for rel in ("a.h", "a/b.h", "a/c.cpp", "a.cpp", "b/.hidden.h", ".dot/x.h", "c/d/e/f.inc", "x.", "y.txt",
                "dir.h/z.h", "A.h", "a-b.h", "a_b.h"):
        (r / rel).parent.mkdir(parents=True, exist_ok=True)
        (r / rel).write_text(rel)
    (r / "linkdir").symlink_to(r / "c", target_is_directory=True)     # not walked through
    (r / "linkfile.h").symlink_to(r / "a.h")                           # a file, as pathlib's is_file()
    (r / "broken.h").symlink_to(r / "nowhere.h")
    def walk(root, suffixes, rec):
        found = bid._entries(root, suffixes, rec)
        assert all(Path(path).relative_to(root).as_posix() == key for key, path, _ in found)
        return [Path(path) for _, path, _ in found]
    for rec in (True, False):
        for suffixes in (bid.SOURCE_SUFFIXES, bid.SKETCH_SUFFIXES):
            assert walk(r, suffixes, rec) == _pathlib_files(r, suffixes, rec), (rec, suffixes)
    assert walk(tmp_path / "none", bid.SOURCE_SUFFIXES, True) == []


def test_the_core_linker_script_is_part_of_the_module_identity_only(tmp_path, monkeypatch):
    """emu/core/binding.ld decides which objects the fast-forward leaves out
    of its compare: an edit makes the stale guard rebuild (module_hash), and
    is no change of the firmware (firmware_id, what a board reports)."""
    bid = _build_id()
    monkeypatch.setattr(bid, "_SETTLED_NS", -1)
    t = tmp_path / "tree"
    (t / "sketch").mkdir(parents=True)
    (t / "sketch" / "sketch.ino").write_text("void setup(){}\nvoid loop(){}\n")
    core = t / bid.CORE_ROOT
    core.mkdir(parents=True)
    (core / "core.cpp").write_text("int x;\n")
    ld = core / "binding.ld"
    ld.write_text("SECTIONS { rtod_binding : { *(.data.a) } } INSERT AFTER .data;\n")
    monkeypatch.setattr(bid, "arduino_avr_dir", lambda: tmp_path / "no-avr")
    first = bid.identity(t, "x", "sketch", [], board="HUZZAH32")
    assert "core/binding.ld" in first["files"]
    ld.write_text("SECTIONS { rtod_binding : { *(.data.a) *(.data.b) } } INSERT AFTER .data;\n")
    second = bid.identity(t, "x", "sketch", [], board="HUZZAH32")
    assert second["module_hash"] != first["module_hash"]
    assert second["firmware_id"] == first["firmware_id"]
    assert bid.changed_files(first, second) == ["core/binding.ld"]


def test_an_edit_that_keeps_size_and_mtime_still_changes_the_identity(tmp_path, monkeypatch):
    """The per-process hash cache (build_id._HASHES) trusts a file's stat; an
    edit of the same size with its mtime put back (touch -r, cp -p) changes
    its ctime, so the edited content is read. A file changed within
    _SETTLED_NS of its read is not cached at all."""
    bid = _build_id()
    t = tmp_path / "tree"
    sk = t / "sketch"
    sk.mkdir(parents=True)
    f = sk / "config.h"
    f.write_text("#define MAX_HITS 4\n")
    monkeypatch.setattr(bid, "_HASHES", {})
    assert bid.file_hashes(t, "sketch", native=False)          # just written: not settled, not kept
    assert str(f) not in bid._HASHES
    monkeypatch.setattr(bid, "_SETTLED_NS", -1)                 # every read kept from here on
    first = bid.identity(t, "x", "sketch", [], native=False)
    assert str(f) in bid._HASHES
    reads = []
    real_open = open
    monkeypatch.setattr("builtins.open", lambda p, *a, **k: reads.append(p) or real_open(p, *a, **k))
    assert bid.identity(t, "x", "sketch", [], native=False) == first and not reads   # the cached hash
    st = f.stat()
    f.write_text("#define MAX_HITS 3\n")                        # the same size
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))            # and the same mtime
    second = bid.identity(t, "x", "sketch", [], native=False)
    assert reads == [str(f)]
    assert second["firmware_id"] != first["firmware_id"]
    assert bid.changed_files(first, second) == ["sketch/config.h"]
