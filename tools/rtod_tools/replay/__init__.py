"""Replay regression: record a run's stimulus, replay it into any firmware
build, and diff the behaviour (docs/replay.md).

    from rtod_tools.replay import Recording, record_emu, replay_and_diff

    rec = record_emu(Scenario.load("e3_appear"))          # or Recording.load("run.rtodrec")
    result = replay_and_diff(rec, romeo_image="path/to/changed/romeo_ble")
    assert result.ok, result.report()

`rtod record` and `rtod replay` are the same on the command line;
replay_and_diff is also a test's helper. The rig does not import this
package: the replay sits above it (its bench recordings run on the rig).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .diff import CLOSED_LOOP_KINDS, OPEN_LOOP_KINDS, DiffResult, diff
from .record import record_emu
from .recording import Ping, Recording, RecordingError
from .replayer import ReplayError, ReplayRun, replay

__all__ = ["Recording", "RecordingError", "Ping", "record_emu", "replay", "ReplayRun", "ReplayError", "diff",
           "DiffResult", "ReplayResult", "replay_and_diff", "compare_settings", "OPEN_LOOP_KINDS",
           "CLOSED_LOOP_KINDS"]


@dataclass
class ReplayResult:
    """A replay and its comparison with a recording."""
    run: ReplayRun
    diff: DiffResult
    against: Recording
    replayed: list   # the replay's records as compared (a bench recording's view of them)

    def figure(self, path, span_ns: int = 300_000_000):
        """Both timelines around the first divergence (None when they match)."""
        return self.diff.figure(self.against.events, self.replayed, path, span_ns)

    @property
    def ok(self) -> bool:
        return self.diff.ok

    def report(self, max_diffs: int = 10) -> str:
        s = self.run.summary
        e = s["echo_replay"]
        head = (f"replay ({s['loop']} loop, spike line {s['spike_line']}) of {s['sim_time_s']:g} s: romeo "
                f"{s['boards']['romeo']['image']} {s['boards']['romeo']['firmware_id']}, huzzah32 "
                f"{s['boards']['huzzah32']['image']} {s['boards']['huzzah32']['firmware_id']}; "
                f"{e['pings']} pings ({e['replayed']} from the recording, {e['unrecorded']} beyond it, "
                f"{e['trig_moved']} triggered off the recorded instant)")
        return head + "\n" + self.diff.report(max_diffs)


def compare_settings(rec: Recording, loop: str = "open", kinds=None, tolerance_us: float | None = None,
                     from_ns: int | None = None) -> dict:
    """The kinds, tolerance and start of the comparison: the caller's, else
    the recording's own (a bench recording says what it can be compared on),
    with the host's kinds added in closed loop."""
    c = dict(rec.meta.get("compare", {}))
    if kinds is None:
        kinds = list(c.get("kinds", OPEN_LOOP_KINDS))
        if loop == "closed" and rec.target == "emu":
            kinds += [k for k in CLOSED_LOOP_KINDS if k not in kinds]
    until = c.get("until_ns")
    return {"kinds": list(kinds),
            "tolerance_ns": int(round(1000 * (c.get("tolerance_us", 0.0) if tolerance_us is None else tolerance_us))),
            "from_ns": int(c.get("from_ns", 0) if from_ns is None else from_ns),
            "until_ns": None if until is None else int(until),
            "tof_tolerance_us": int(c.get("tof_tolerance_us", 0))}


def replay_and_diff(recording: Recording | str | Path, against: Recording | str | Path | None = None,
                    kinds=None, tolerance_us: float | None = None, **replay_kw) -> ReplayResult:
    """Replay `recording` (replay() keywords: romeo_image, huzzah_image,
    romeo_core, loop, spike_line, fast_forward) and compare the result with
    `against` (default: the recording itself)."""
    rec = recording if isinstance(recording, Recording) else Recording.load(recording)
    ref = rec if against is None else (against if isinstance(against, Recording) else Recording.load(against))
    run = replay(rec, **replay_kw)
    cs = compare_settings(ref, replay_kw.get("loop", "open"), kinds, tolerance_us)
    view = ref.meta.get("view")
    replayed = run.trace.records
    if view:
        from .bench import project

        replayed = project(replayed, view)
    d = diff(ref.events, replayed, cs["tolerance_ns"], cs["kinds"], cs["from_ns"], cs["until_ns"],
             tof_tolerance_us=cs["tof_tolerance_us"])
    return ReplayResult(run=run, diff=d, against=ref, replayed=replayed)
