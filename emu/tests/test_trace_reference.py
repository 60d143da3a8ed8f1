"""Traces are the oracle: every shipped scenario, with its own seed and two
more, writes an `events.tsv` whose SHA-256 is recorded in
trace_reference.json (recorded before the event-driven kernel and the
idle-pass fast-forward existed; both must reproduce it). A change that is not meant to change behaviour keeps
them; one that is re-records them with a reason
(`python -m rtod_tools.trace_reference --update --reason "..."`)."""
from __future__ import annotations

import pytest

from rtod_tools import trace_reference as tr

REF = tr.load()["hashes"]
POINTS = tr.reference_points()


def test_every_reference_point_is_recorded():
    missing = [tr.key(s, seed) for s, seed in POINTS if tr.key(s, seed) not in REF]
    assert not missing, f"not recorded (run python -m rtod_tools.trace_reference --update): {missing}"


@pytest.mark.parametrize("fast_forward", [True, False], ids=["ff", "no-ff"])
@pytest.mark.parametrize("scenario,seed", POINTS, ids=[tr.key(s, seed) for s, seed in POINTS])
def test_events_tsv_is_byte_identical_to_the_reference(scenario, seed, fast_forward, tmp_path):
    """With fast-forward on (skipped idle passes, run to the next event) and
    off (every quantum stepped, every loop() pass run): the same bytes, and
    the bytes the kernel wrote before fast-forward existed."""
    path = tr.events_tsv(scenario, seed, tmp_path / "events.tsv", fast_forward=fast_forward)
    got = tr.sha256_of(path)
    want = REF.get(tr.key(scenario, seed))
    assert want is not None, "no reference hash recorded"
    assert got == want, (f"{tr.key(scenario, seed)} (fast-forward {'on' if fast_forward else 'off'}): "
                         f"events.tsv changed ({got[:16]} != {want[:16]}); if the change is meant, "
                         f"re-record with a reason")
