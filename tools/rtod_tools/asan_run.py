"""`make test-asan`: the closed loop on the sanitizer build.

    RTOD_SANITIZE=1 LD_PRELOAD=<libasan.so> python -m rtod_tools.asan_run [--seconds S]

Runs E1-E4 and the fault scenarios (WiFi loss and stalls, one-way loss, a
cut wire, UART bit flips, UDP loss, duplicates and reordering) on the
lockstep emulator with every native module (both boards' cores, the kernel)
built with AddressSanitizer and UBSan (build/asan, rtod_link.native
RTOD_SANITIZE=1), each shortened to at most S virtual seconds (default 12:
every scenario's events fall inside it, shifted where needed). A sanitizer
report aborts the process (halt_on_error, no UBSan recovery) and is written
under build/asan-reports; the run prints how many scenarios ran and how many
reports there are, and exits 1 if any.

Fast-forward is off in these runs (every quantum stepped, every loop() pass
run; the same trace by the oracle's test): its proof of an idle pass copies
and compares the module's whole data and bss sections, redzones included,
which ASan reports as a global-buffer-overflow by design of the check, not
as a bug of the rig.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

# (scenario, overrides): E1-E4 and the faults; the events of the 40 s fault
# scenarios moved into the shortened run
RUNS: list[tuple[str, dict]] = [
    ("e1_threshold", {}),
    ("e2_ramp", {}),
    ("e2_jumps", {}),
    ("e3_appear", {}),
    ("e3_distances", {}),
    ("e4_arena", {}),
    ("e4_wifi_loss", {"events": [[3.0, "wifi_down"], [6.0, "wifi_up"]]}),
    ("e4_uplink_loss", {"events": [[3.0, "uplink_down"], [6.0, "uplink_up"]]}),
    ("e4_uart_cut", {"events": [[3.0, "uart_cut"], [6.0, "uart_restore"]]}),
    ("e4_arena", {"events": [[3.0, "downlink_down"], [6.0, "downlink_up"]]}),
    ("wifi_stall", {}),
    ("e4_arena", {"links": {"udp": {"loss": 0.3, "duplicate": 0.1, "reorder": 0.1, "corrupt": 0.05}}}),
    ("e1_threshold", {"links": {"uart": {"drop": 0.01, "flip": 0.01}}}),
    ("e4_arena", {"link": {"authenticated": True}}),
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtod_tools.asan_run", description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=12.0, help="virtual seconds per scenario at most [12]")
    ap.add_argument("--reports", default="build/asan-reports", help="where the sanitizers write [build/asan-reports]")
    a = ap.parse_args(argv)
    if os.environ.get("RTOD_SANITIZE", "") in ("", "0"):
        print("rtod asan_run: set RTOD_SANITIZE=1 (and preload the ASan runtime): `make test-asan`", file=sys.stderr)
        return 2
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    reports = Path(a.reports)
    t0 = time.perf_counter()
    ran = 0
    for name, over in RUNS:
        scn = Scenario.load(name)
        scn = scn.with_overrides(duration_s=min(scn.duration_s, a.seconds), fast_forward=False, **over)
        rig = LockstepRig(scn, trace=True)
        s = rig.run()
        ran += 1
        print(f"asan: {name:<14} {scn.duration_s:5.1f} s  turns {s['turns']:>2}  collisions {s['collisions']}  "
              f"output spikes {s['output_spikes']:>4}  motor stops {s['motor_stops']}", flush=True)
    # a report is an error of either sanitizer; ASan's one-time warning that it
    # does not fully support swapcontext (the boards' fibers) is not one
    n = 0
    for f in (reports.glob("*") if reports.is_dir() else ()):
        text = f.read_text(errors="replace")
        n += text.count("ERROR: AddressSanitizer") + text.count("runtime error:")
    print(f"test-asan: {ran} scenarios on the ASan+UBSan build in {time.perf_counter() - t0:.1f} s, "
          f"{n} sanitizer reports")
    return 1 if n else 0


if __name__ == "__main__":
    sys.exit(main())
