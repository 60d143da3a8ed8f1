#!/usr/bin/env python3
"""Instruction counts of the native modules on E4 (callgrind), for changes
to the core or the kernel whose cost a noisy machine cannot time.

One E4 run, `LockstepRig(Scenario.load("e4_arena").with_overrides(
duration_s=D), trace=True, fast_forward=FF).run()`, under valgrind's
callgrind; the count is that of the native modules (the board copies and
the kernel), and the figure is D = 20 minus D = 2 (ff on) or D = 8 minus
D = 2 (ff off), so start-up cancels. PYTHONHASHSEED=0. The counts are
exact: they do not move with the machine's load.

    python tools/bench/callgrind_e4.py                     # this tree
    python tools/bench/callgrind_e4.py --tree /tmp/base    # and another checkout, side by side
    python tools/bench/callgrind_e4.py --tree /work/main --base-python python3   # its own interpreter too
    python tools/bench/callgrind_e4.py --scenario e2_ramp --ff on   # another scenario, ff on only

Each run also prints the whole process's count (the Python host stack,
network and scheduler included). That one compares two trees only when
each runs its own Python code: --base-python names an interpreter whose
install is the base tree's (this interpreter imports this tree's packages).

A tree's modules are the ones `rtod_link.native` finds for it (RTOD_REPO):
build them there first (`RTOD_REPO=/tmp/base python -m rtod_emu.native`).
Needs valgrind. Takes a few minutes per tree.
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

RUN = ("from rtod_tools.cosim import LockstepRig\nfrom rtod_emu.scenario import Scenario\n"
       "LockstepRig(Scenario.load({scenario!r}).with_overrides(duration_s={d}), trace=True, "
       "fast_forward={ff}).run()\n")
CONFIGS = {True: (20, 2), False: (8, 2)}   # ff -> (long, short) durations
OBJECT = re.compile(r"\[(.*)\]\s*$")


def module_instructions(out: Path) -> int:
    """Ir of the functions in the rig's native modules (the board copies
    /tmp/rtod_<image>_*.so and the kernel _kernel*.so)."""
    r = subprocess.run(["callgrind_annotate", "--inclusive=no", "--threshold=100", str(out)],
                       capture_output=True, text=True, check=True)
    total = 0
    for ln in r.stdout.splitlines():
        m = OBJECT.search(ln)
        if not m:
            continue
        name = os.path.basename(m.group(1))
        if name.startswith("rtod_") or name.startswith("_kernel"):
            head = ln.strip().split()[0].replace(",", "")
            if head.isdigit():
                total += int(head)
    return total


def _interpreter(executable: str | None = None) -> str:
    """This interpreter as valgrind must run it: its own path (a venv's
    python is a link whose path makes it the venv's: resolved, the run would
    import the base interpreter's packages), resolved only when it is a shim
    script (valgrind must see the ELF binary)."""
    exe = executable or sys.executable
    with open(exe, "rb") as f:
        shim = f.read(2) == b"#!"
    if shim and executable is not None:
        # a pyenv shim: the interpreter it runs
        r = subprocess.run([exe, "-c", "import sys; print(sys.executable)"], capture_output=True, text=True, check=True)
        return r.stdout.strip()
    return os.path.realpath(exe) if shim else exe


def process_instructions(out: Path) -> int:
    """Ir of the whole process (callgrind's total)."""
    for ln in out.read_text(errors="replace").splitlines():
        if ln.startswith("totals:") or ln.startswith("summary:"):
            return int(ln.split()[1])
    raise RuntimeError(f"no totals in {out}")


def run_one(tree: Path | None, ff: bool, d: float, work: Path, python: str | None = None,
            scenario: str = "e4_arena") -> tuple[int, int]:
    out = work / f"cg.{'on' if ff else 'off'}.{d:g}.out"
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    if tree is not None:
        env["RTOD_REPO"] = str(tree)
    py = _interpreter() if python is None else _interpreter(shutil.which(python) or python)
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", py, "-c",
                    RUN.format(scenario=scenario, d=d, ff=ff)], env=env, check=True, capture_output=True)
    return module_instructions(out), process_instructions(out)


def measure(tree: Path | None, python: str | None = None, scenario: str = "e4_arena",
            ffs: tuple[bool, ...] = tuple(CONFIGS)) -> dict[bool, int]:
    with tempfile.TemporaryDirectory(prefix="rtod_cg_") as w:
        res = {}
        for ff in ffs:
            long_d, short_d = CONFIGS[ff]
            a, pa = run_one(tree, ff, long_d, Path(w), python, scenario)
            b, pb = run_one(tree, ff, short_d, Path(w), python, scenario)
            res[ff] = a - b
            print(f"  {'ff on ' if ff else 'ff off'}: {a - b:>13,} instructions of the native modules, "
                  f"{pa - pb:>14,} of the whole process ({long_d - short_d} simulated s)", flush=True)
        return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tree", type=Path, help="another checkout to measure first (the base)")
    ap.add_argument("--base-python", help="the base tree's interpreter (an install of that tree's packages)")
    ap.add_argument("--scenario", default="e4_arena", help="the scenario run (default e4_arena; its durations "
                    "as above, so a shorter one runs to its end)")
    ap.add_argument("--ff", choices=("on", "off", "both"), default="both", help="fast-forward on, off or both (default)")
    args = ap.parse_args(argv)
    ffs = {"on": (True,), "off": (False,), "both": tuple(CONFIGS)}[args.ff]
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None:
        print("callgrind_e4: needs valgrind (apt-get install valgrind)", file=sys.stderr)
        return 2
    base = None
    if args.tree:
        print(f"base: {args.tree}")
        base = measure(args.tree.resolve(), args.base_python, args.scenario, ffs)
    print(f"this tree ({args.scenario}):")
    this = measure(None, scenario=args.scenario, ffs=ffs)
    if base:
        for ff in ffs:
            print(f"change {'ff on ' if ff else 'ff off'}: {100.0 * (this[ff] - base[ff]) / base[ff]:+.2f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
