"""The measured tolerances between the two Romeo tiers (native core, AVR
ELF on simavr): what `rtod conformance` passes against (rtod_emu.conformance)
and what a firmware decision's margin is judged by (rtod_emu.decisions).
A module of its own so that both read it and neither imports the other."""
from __future__ import annotations

# the pass criteria (issue 9, docs/fidelity.md): AVR - native
TOLERANCES = {
    "tof_diff_us_median": 2.0,          # |median| <=
    "tof_diff_us_max_abs": 8.0,         # <=
    "spike_to_turn_diff_us_median": 5.0,
    "timeout_diff_us_median": 20.0,
    "echo_end_to_tx_diff_us_median": 10.0,
    "ping_period_diff_us_median": 2.0,
}
