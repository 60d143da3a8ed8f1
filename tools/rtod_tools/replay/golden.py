"""The golden recordings in hil_tests/recordings/ (README there): what each
one is and how it is made, in one place for the tests and for re-making
them after an intended change of the firmware's behaviour:

    python -m rtod_tools.replay.golden --update --reason "MAX_HITS 4 -> 3 on purpose (issue N)"
    python -m rtod_tools.replay.golden --update e3_appear --reason "..."

The emulator recordings are deterministic (the same tree makes the same
bytes); the bench-path one is made in real time (`rtod emu` and the bench
code over loopback) and differs a little each time it is made.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

GOLDEN_DIR = Path(__file__).resolve().parents[3] / "hil_tests" / "recordings"

# name -> how it is made (rtod record's options); `why`: what it covers
GOLDEN: dict[str, dict] = {
    "e3_appear": {"target": "emu", "scenario": "e3_appear",
                  "why": "production firmware, real sensor path: an object appears twice; maxHits, spikes, turns"},
    "e4_arena_20s": {"target": "emu", "scenario": "e4_arena", "duration": 20.0,
                     "why": "the arena: echoes from the ray cast with noise, the robot drives and turns at walls"},
    "e2_ramp_5s": {"target": "emu", "scenario": "e2_ramp", "duration": 5.0,
                   "why": "test build: CMD_TELEMETRY and CMD_SYNTH over the link, telemetry frames, no pings"},
    "wifi_stall": {"target": "emu", "scenario": "wifi_stall",
                   "why": "WiFi stalls: held and flushed datagrams against the 500 ms turn timeout"},
    "e3_appear_bench_path": {"target": "emu-rt", "scenario": "e3_appear", "firmware": "romeo_ble_test",
                             "why": "a bench recording: the bench code (host, console, TLM_RAW) against `rtod emu`"},
}


def path_of(name: str) -> Path:
    return GOLDEN_DIR / f"{name}.rtodrec"


def make(name: str, note: str = ""):
    """Make golden recording `name` (not written; see main)."""
    from rtod_emu.scenario import Scenario

    spec = GOLDEN[name]
    over = {}
    if "duration" in spec:
        over["duration_s"] = spec["duration"]
    if "firmware" in spec:
        over["firmware"] = spec["firmware"]
    scn = Scenario.load(spec["scenario"])
    if over:
        scn = scn.with_overrides(**over)
    note = f"{spec['why']}. {note}".strip()
    if spec["target"] == "emu":
        from .record import record_emu

        return record_emu(scn, name=name, note=note)
    from .bench import record_emu_rt

    return record_emu_rt(scn, name=name, note=note)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtod_tools.replay.golden",
                                 description="List or re-make the golden recordings of hil_tests/recordings.")
    ap.add_argument("names", nargs="*", help=f"which (default: all of {', '.join(GOLDEN)})")
    ap.add_argument("--update", action="store_true", help="re-make them (after an intended behaviour change)")
    ap.add_argument("--reason", default="", help="why (kept in each recording's note; say it in the commit too)")
    a = ap.parse_args(argv)
    unknown = [n for n in a.names if n not in GOLDEN]
    if unknown:
        ap.error(f"unknown golden recording(s) {', '.join(unknown)}; known: {', '.join(GOLDEN)}")
    if a.update and not a.reason:
        ap.error("--update needs --reason")
    for name in a.names or list(GOLDEN):
        p = path_of(name)
        if a.update:
            rec = make(name, a.reason)
            rec.save(p)
            print(f"{p}: {rec.summary()['duration_s']:g} s, {len(rec.pings)} pings, {p.stat().st_size / 1024:.0f} KiB")
        else:
            print(f"{p}{'' if p.is_file() else ' (missing)'}: {GOLDEN[name]['why']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
