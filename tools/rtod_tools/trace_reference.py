"""Reference hashes of the shipped scenarios' event traces: the rig's oracle.

A change that is not meant to change behaviour leaves every shipped
scenario's `events.tsv` byte-identical; `emu/tests/test_trace_reference.py`
checks that against `emu/tests/trace_reference.json`. A change that is meant
to change behaviour (a calibration, a protocol change) re-records them in the
same commit and says why:

    python -m rtod_tools.trace_reference --update --reason "why the traces changed"
    python -m rtod_tools.trace_reference            # check only, prints the differences

Each scenario runs for its shipped duration with its own seed and two more
(REFERENCE_SEEDS), on the lockstep emulator, trace on, default options.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import sys
import tempfile
from pathlib import Path

REFERENCE_FILE = Path(__file__).resolve().parents[2] / "emu" / "tests" / "trace_reference.json"
EXTRA_SEEDS = (11, 23)


def reference_points() -> list[tuple[str, int]]:
    """(scenario, seed) of every reference run: each shipped scenario with
    its own seed and EXTRA_SEEDS."""
    from rtod_emu.scenario import Scenario, shipped

    pts = []
    for name in shipped():
        own = Scenario.load(name).seed
        for seed in (own, *EXTRA_SEEDS):
            if (name, seed) not in pts:
                pts.append((name, seed))
    return pts


def key(scenario: str, seed: int) -> str:
    return f"{scenario}/seed={seed}"


def events_tsv(scenario: str, seed: int, out: Path, **rig_kw) -> Path:
    """Run one reference point and write its events.tsv to `out`."""
    from rtod_tools.cosim import LockstepRig
    from rtod_emu.scenario import Scenario

    scn = Scenario.load(scenario).with_overrides(seed=seed)
    rig = LockstepRig(scn, trace=True, **rig_kw)
    rig.run()
    return rig.trace.write_tsv(out)


def sha256_of(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def trace_hash(scenario: str, seed: int, **rig_kw) -> str:
    with tempfile.TemporaryDirectory(prefix="rtod-ref-") as d:
        return sha256_of(events_tsv(scenario, seed, Path(d) / "events.tsv", **rig_kw))


def load() -> dict:
    if not REFERENCE_FILE.is_file():
        return {"hashes": {}, "history": []}
    return json.loads(REFERENCE_FILE.read_text())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtod_tools.trace_reference",
                                 description="Check (default) or re-record the shipped scenarios' trace hashes.")
    ap.add_argument("--update", action="store_true", help="write the current hashes to the reference file")
    ap.add_argument("--reason", help="why the traces changed (required with --update when hashes change)")
    args = ap.parse_args(argv)
    ref = load()
    old = ref.get("hashes", {})
    new = {}
    changed = []
    for scn, seed in reference_points():
        k = key(scn, seed)
        h = trace_hash(scn, seed)
        new[k] = h
        status = "same" if old.get(k) == h else ("new" if k not in old else "CHANGED")
        if status != "same":
            changed.append(k)
        print(f"{k:32s} {h[:16]}  {status}", flush=True)
    gone = sorted(set(old) - set(new))
    for k in gone:
        print(f"{k:32s} (no longer a reference point)")
    if not args.update:
        return 1 if changed or gone else 0
    if (changed or gone) and old and not args.reason:
        print("--update changes reference hashes: say why with --reason", file=sys.stderr)
        return 2
    history = ref.get("history", [])
    if changed or gone or not old:
        history.append({"date": _dt.date.today().isoformat(), "changed": changed, "removed": gone,
                        "reason": args.reason or "first recording"})
    REFERENCE_FILE.write_text(json.dumps({"hashes": new, "history": history}, indent=2) + "\n")
    print(f"wrote {REFERENCE_FILE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
