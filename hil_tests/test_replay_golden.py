"""The golden recordings (hil_tests/recordings, README there) replayed into
this tree's firmware: the behaviour must be the recorded one. After an
intended change of the firmware's behaviour, re-make them with a reason
(`python -m rtod_tools.replay.golden --update --reason "..."`)."""
from __future__ import annotations

import pytest

from rtod_tools.replay import replay_and_diff
from rtod_tools.replay.golden import GOLDEN, path_of

pytestmark = pytest.mark.emu_only(reason="a replay runs on the lockstep emulator whatever the target")


@pytest.mark.parametrize("name", list(GOLDEN))
def test_golden_recording_replays_into_this_firmware_unchanged(name, rig_fast_forward, rig_evidence_dir):
    result = replay_and_diff(path_of(name), fast_forward=rig_fast_forward)
    _keep_divergence(result, rig_evidence_dir)
    assert result.ok, f"{name}: {result.report()}"
    # at most the ping the run ended on; on the bench path also the one
    # whose TLM_RAW was still on its way when the host stopped listening,
    # and the pings before the host's CMD_TELEMETRY reached the Romeo (a
    # real-time recording's start: ping 0, and more on a loaded machine)
    from rtod_tools.replay.recording import Recording

    allowed = 1
    if GOLDEN[name]["target"] != "emu":
        allowed = 1 + Recording.load(path_of(name)).pings[0][0]
    assert result.run.summary["echo_replay"]["unrecorded"] <= allowed


@pytest.mark.parametrize("name", [n for n, spec in GOLDEN.items() if spec["target"] == "emu"])
def test_golden_recording_closed_loop_is_the_recorded_run(name, rig_fast_forward, rig_evidence_dir):
    """With the host live (the network re-run), an emulator recording's whole
    run comes back, the host's records included."""
    result = replay_and_diff(path_of(name), loop="closed", fast_forward=rig_fast_forward)
    _keep_divergence(result, rig_evidence_dir)
    assert result.ok, f"{name}: {result.report()}"


def _keep_divergence(result, evidence_dir) -> None:
    """A divergent replay leaves its report and figure as CI evidence (--rig-artifacts)."""
    if result.ok:
        return
    d = evidence_dir()
    if d is not None:
        (d / "report.txt").write_text(result.report() + "\n")
        result.figure(d / "divergence.png")
