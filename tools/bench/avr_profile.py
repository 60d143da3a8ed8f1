#!/usr/bin/env python3
"""Where the Romeo's AVR ELF spends its cycles: a call profile under simavr.

    python tools/bench/avr_profile.py [--image romeo_ble] [--quick] [--top N] [--json FILE]

Runs the AVR ELF on the simavr Romeo (rtod_emu.simavr) through the
conformance stimulus (rtod_emu.conformance) with PC probes at the entry and
at every RET of each function of the ELF (avr-nm, avr-objdump), and prints,
per function, how many calls completed and their cycles from entry to the
end of the RET (4 cycles of the caller's CALL not included), with the calls
during which an interrupt ran left out. Interrupt vectors are reported the
same way (entry of __vector_N to the end of its RETI; the 3-cycle JMP of the
vector table and the 4-cycle interrupt response come on top). Also prints
the idle loop() pass (the interval between the first serviceSpikes() calls
of successive passes, when nothing else happened).

These figures are where the native core's ROMEO costs come from
(emu/core/README.md, docs/fidelity.md). Prints figures; asserts nothing.
"""
from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchinfo import machine_line  # noqa: E402

F_CPU = 16_000_000


def functions(elf: Path) -> dict[int, tuple[str, int]]:
    """start byte address -> (demangled name, size) of the ELF's code symbols."""
    out = subprocess.run(["avr-nm", "-C", "-S", "--defined-only", str(elf)], check=True, capture_output=True,
                         text=True).stdout
    fns = {}
    for line in out.splitlines():
        m = re.match(r"([0-9a-f]+) ([0-9a-f]+) [tTwW] (.+)", line)
        if m:
            fns[int(m.group(1), 16)] = (m.group(3), int(m.group(2), 16))
    return fns


def returns(elf: Path) -> list[int]:
    """Byte addresses of every RET and RETI."""
    out = subprocess.run(["avr-objdump", "-d", str(elf)], check=True, capture_output=True, text=True).stdout
    return [int(m.group(1), 16) for m in re.finditer(r"^\s*([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*ret[i]?\b", out, re.M)]


def profile(hits, fns, rets) -> dict[str, list[int]]:
    starts = sorted(fns)
    ret_owner = {}
    for r in rets:
        for a in starts:
            name, size = fns[a]
            if a <= r < a + size:
                ret_owner[r] = a
    # per probe hit (millions): one dict lookup per kind, the names looked up once
    vectors = {a for a, (name, _) in fns.items() if name.startswith("__vector_")}
    names = {a: name for a, (name, _) in fns.items()}
    open_calls: dict[int, list[tuple[int, int]]] = {a: [] for a in fns}   # fn -> stack of (entry cycle, isr count)
    isr_seen = 0
    samples: dict[str, list[int]] = {}
    for cyc, pc in hits:
        st = open_calls.get(pc)
        if st is not None:
            if pc in vectors:
                isr_seen += 1
            st.append((cyc, isr_seen))
        f = ret_owner.get(pc)
        if f is not None:
            st = open_calls[f]
            if st:
                c0, isr0 = st.pop()
                if isr_seen == isr0 or f in vectors:
                    samples.setdefault(names[f], []).append(cyc + 4 - c0)
    return samples


def idle_pass(hits, fns) -> list[int]:
    ss = next((a for a, (n, _) in fns.items() if n.startswith("serviceSpikes")), None)
    if ss is None:
        return []
    t = [c for c, pc in hits if pc == ss]
    firsts = t[::2]   # loop(): serviceSpikes, serviceUart, serviceRanging, serviceSpikes, serviceStatus
    return [b - a for a, b in zip(firsts, firsts[1:])]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--image", default="romeo_ble", choices=("romeo_ble", "romeo_ble_test", "romeo_multi"))
    ap.add_argument("--quick", action="store_true", help="the short conformance stimulus")
    ap.add_argument("--top", type=int, default=40, help="functions to list [40]")
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args(argv)
    from rtod_emu import conformance
    from rtod_emu.simavr import ensure_elf

    elf, _ = ensure_elf(a.image)
    fns, rets = functions(elf), returns(elf)
    stim = conformance.stimulus(a.image, quick=a.quick)
    log = conformance.run_core(a.image, "simavr", stim, pc_probes=list(fns) + rets)
    samples = profile(log.pc_hits, fns, rets)
    passes = idle_pass(log.pc_hits, fns)
    print(f"avr_profile: {a.image} ({elf}), {stim.end_ns / 1e9:g} simulated s, {len(log.pc_hits)} probe hits")
    print(f"machine: {machine_line()}")
    rows = sorted(samples.items(), key=lambda kv: -len(kv[1]))[:a.top]
    print(f"  {'function':48s} {'calls':>8s} {'min':>6s} {'median':>7s} {'max':>6s}  cycles (us at 16 MHz)")
    for name, v in rows:
        med = statistics.median(v)
        print(f"  {name[:48]:48s} {len(v):8d} {min(v):6d} {med:7.0f} {max(v):6d}  ({med / 16:.2f} us)")
    if passes:
        common = statistics.mode(passes)
        print(f"  idle loop() pass: {common} cycles ({common / 16:.2f} us) most often; "
              f"median {statistics.median(passes):.0f}, n {len(passes)}")
    if a.json:
        Path(a.json).write_text(json.dumps({"image": a.image, "functions": {k: {"n": len(v), "min": min(v),
                                            "median": statistics.median(v), "max": max(v)} for k, v in samples.items()},
                                            "idle_pass_cycles": passes[:2000]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
