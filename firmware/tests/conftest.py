"""Shared fixtures of the firmware tests: build the native C++ test programs
once per session with the host's g++ (ASan/UBSan when the compiler has them).

The units under test come from the rig's source tree (`$RTOD_REPO` if set,
as for the native modules, e.g. a mutant's copy: rtod coverage mutate).
With RTOD_COVERAGE=1 the programs are built with gcov instrumentation into
`<tree>/build/coverage/fw_tests/<worker>` (kept for the coverage report).
"""
from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import subprocess
from pathlib import Path

import pytest

FW = (Path(os.environ["RTOD_REPO"]).resolve() if os.environ.get("RTOD_REPO")
      else Path(__file__).resolve().parents[1].parent) / "firmware"
COVERAGE = os.environ.get("RTOD_COVERAGE", "") not in ("", "0")
NATIVE = FW / "tests" / "native"
CXX = os.environ.get("CXX", "g++")

LINK_SRC = [FW / "rtod_link/src/rtod_link.cpp", FW / "rtod_link/src/rtod_auth.cpp"]
UNIT_SRC = LINK_SRC + [
    FW / "romeo_ble/maxhits.cpp",
    FW / "romeo_ble/drive.cpp",
    FW / "romeo_ble/synth.cpp",
    FW / "huzzah32/bridge.cpp",
    FW / "huzzah32/console.cpp",
]
INCLUDES = [f"-I{FW / 'rtod_link/src'}", f"-I{FW / 'romeo_ble'}", f"-I{FW / 'huzzah32'}"]
WARN = ["-Wall", "-Wextra", "-Werror"] if os.environ.get("RTOD_WERROR", "1") == "1" else ["-Wall", "-Wextra"]


def _sanitizer_flags(tmp: Path) -> list[str]:
    flags = ["-fsanitize=address,undefined", "-fno-sanitize-recover=undefined"]
    probe = tmp / "probe.cpp"
    probe.write_text("int main() { return 0; }\n")
    r = subprocess.run([CXX, *flags, str(probe), "-o", str(tmp / "probe")], capture_output=True)
    return flags if r.returncode == 0 else []


# every file a test program can include: its build's identity with the flags
SOURCE_DIRS = [FW / "rtod_link/src", FW / "romeo_ble", FW / "huzzah32", NATIVE]
SOURCE_SUFFIXES = {".c", ".cpp", ".h", ".hpp", ".inc", ".ino"}


def _identity(cmd: list[str]) -> str:
    h = hashlib.sha256("\0".join(cmd).encode())
    h.update(subprocess.run([CXX, "--version"], capture_output=True).stdout)     # a new compiler: a new build
    for d in SOURCE_DIRS:
        for f in sorted(d.rglob("*")):
            if f.suffix in SOURCE_SUFFIXES and f.is_file():
                h.update(str(f.relative_to(FW)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


@pytest.fixture(scope="session")
def native_build(tmp_path_factory):
    """build(name, sources) -> the program. Outside coverage runs a program
    is built once for its sources and flags and kept in <tree>/build/fw_tests
    (under a lock): the two xdist workers, a later session and a pytest run
    from a docs command share it instead of each compiling its own (the unit
    tests' ASan build is the firmware tests' longest step)."""
    if shutil.which(CXX) is None:
        pytest.skip(f"{CXX} not found: native firmware tests need a C++11 compiler")
    out = FW.parent / "build" / "fw_tests"
    cov: list[str] = []
    if COVERAGE:
        out = FW.parent / "build" / "coverage" / "fw_tests" / os.environ.get("PYTEST_XDIST_WORKER", "main")
        cov = ["--coverage", "-O0"]
    out.mkdir(parents=True, exist_ok=True)
    # the sanitizers' checks would be branches of their own: the counts merge with the modules'
    san = [] if COVERAGE else _sanitizer_flags(tmp_path_factory.mktemp("fw_native"))

    def build(name: str, sources: list[Path]) -> Path:
        # -g1: line tables, enough for a sanitizer report's file:line (as `make
        # test-asan`); full -g made the unit tests' build 1.7x the CPU (16.2 -> 9.3 s)
        flags = [CXX, "-std=c++11", "-O1", "-g1", *WARN, *san, *cov, *INCLUDES, *map(str, sources)]
        if COVERAGE:                       # a fresh build: its .gcno files go with this run's counts
            exe = out / name
            cmd = [*flags, "-o", str(exe)]
            r = subprocess.run(cmd, capture_output=True, text=True)
            assert r.returncode == 0, f"build of {name} failed:\n{' '.join(cmd)}\n{r.stderr}"
            return exe
        exe = out / f"{name}-{_identity(flags)}"
        with open(out / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not exe.is_file():
                tmp = exe.with_suffix(".tmp")
                cmd = [*flags, "-o", str(tmp)]
                r = subprocess.run(cmd, capture_output=True, text=True)
                assert r.returncode == 0, f"build of {name} failed:\n{' '.join(cmd)}\n{r.stderr}"
                os.replace(tmp, exe)
                for old in out.glob(f"{name}-*"):       # earlier sources' builds
                    if old != exe:
                        old.unlink(missing_ok=True)
        return exe

    return build


@pytest.fixture(scope="session")
def link_driver(native_build):
    return native_build("link_driver", [NATIVE / "link_driver.cpp", *LINK_SRC])


@pytest.fixture(scope="session")
def unit_tests_exe(native_build):
    return native_build("unit_tests", [NATIVE / "unit_tests.cpp", *UNIT_SRC])
