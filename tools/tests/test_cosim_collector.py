"""Python's cyclic collector during a LockstepRig run (tools/rtod_tools/cosim.py:
run, _collect_after_move): off inside each scheduler move, its young
generations' due collection made as the move ends, so no collection lands
inside a move, garbage waits for one move at most, the collector is on again
after the run (also one that raised), and the run's results are those of a
run with the collector on throughout."""
from __future__ import annotations

import gc
import weakref

import pytest

from rtod_emu.scenario import Scenario
from rtod_tools.cosim import LockstepRig, _collect_after_move
from rtod_tools import trace_reference


class _Cycle:
    def __init__(self):
        self.me = self


def _rig(ff: bool = True) -> LockstepRig:
    return LockstepRig(Scenario.load("e2_ramp").with_overrides(duration_s=3.0), trace=True, fast_forward=ff)


@pytest.mark.parametrize("ff", [True, False], ids=["ff", "no-ff"])
def test_no_collection_inside_a_move(ff, monkeypatch):
    rig = _rig(ff)
    inside = {"move": False, "moves": 0}
    seen = {"inside": 0, "between": 0}
    advance = rig._advance

    def move(end):
        inside["move"] = True
        inside["moves"] += 1
        try:
            advance(end)
        finally:
            inside["move"] = False

    def watch(phase, info):
        if phase == "start":
            seen["inside" if inside["move"] else "between"] += 1

    monkeypatch.setattr(rig, "_advance", move)
    gc.collect()
    gc.callbacks.append(watch)
    try:
        rig.run()
    finally:
        gc.callbacks.remove(watch)
    assert gc.isenabled()
    assert inside["moves"] > 0
    assert seen["inside"] == 0
    # at most one young collection per move (a move allocates past the threshold or not)
    assert seen["between"] <= inside["moves"] + 2


def test_a_move_s_cycles_are_collected_as_it_ends():
    assert gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        cycle = _Cycle()
        gone = weakref.ref(cycle)
        del cycle
        keep = [[] for _ in range(gc.get_threshold()[0] + 1)]   # the move's allocations past the threshold
    finally:
        gc.enable()
    assert gone() is not None   # no collection ran while it was off
    _collect_after_move()
    assert gone() is None
    assert gc.get_count()[0] < len(keep)


def test_collector_on_again_after_a_run_that_raised(monkeypatch):
    rig = _rig()

    def broken(end):
        raise RuntimeError("a move that fails")

    monkeypatch.setattr(rig, "_advance", broken)
    with pytest.raises(RuntimeError, match="a move that fails"):
        rig.run()
    assert gc.isenabled()


def test_collector_left_off_when_the_caller_had_it_off():
    gc.disable()
    try:
        _rig().run(0.5)
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_trace_as_with_the_collector_on_throughout(monkeypatch):
    """The shipped reference trace whether the collector runs inside the
    moves or not (the run's results never depend on when it runs)."""
    scn = "e2_ramp"
    seed = Scenario.load(scn).seed
    ref = trace_reference.load()["hashes"][trace_reference.key(scn, seed)]
    assert trace_reference.trace_hash(scn, seed) == ref
    monkeypatch.setattr("rtod_tools.cosim.gc.disable", lambda: None)
    assert trace_reference.trace_hash(scn, seed) == ref


def test_a_run_in_pieces_has_the_decision_records_of_one_run():
    """LockstepRig filters the trace's DECISION records by their kind (the
    int _DECISION) before each derivation: a run in pieces re-derives them
    over the whole trace and holds each once, as one run does."""
    from rtod_link.trace import Kind
    from rtod_tools.cosim import _DECISION

    assert _DECISION == Kind.DECISION and type(_DECISION) is int
    def e4():
        return LockstepRig(Scenario.load("e4_arena").with_overrides(duration_s=3.0), trace=True, fast_forward=True)

    one = e4()
    one.run()
    pieces = e4()
    for d in (1.0, 2.0, 3.0):
        pieces.run(d)
    dec = [r for r in one.trace.records if r[1] == Kind.DECISION]
    assert len(dec) >= 3   # E4's first 3 s hold marginal decisions (from 0.31 s on)
    assert [r for r in pieces.trace.records if r[1] == Kind.DECISION] == dec
    assert pieces.decisions() == one.decisions()
