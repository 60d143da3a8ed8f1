"""The link reset's wait (rtod_tools.bench.reset.link_reset) on a slow
caller and on a loaded machine: which session the Romeo's hello came in is
noted when the host handles it, and the deadline is the host's ticks; a
new session that never opens, or a host that stops, still fails it."""
from __future__ import annotations

import pytest

from rtod_emu.scenario import Scenario
from rtod_tools.bench.reset import STALLED_STEPS, ResetError, link_reset
from rtod_tools.rig import EmuRig


@pytest.fixture
def rig():
    r = EmuRig(Scenario.load("e1_threshold").with_overrides(synth={"mode": "sensor"}))
    r.wait_ready()
    yield r
    r.close()


def test_a_caller_that_looks_late_still_sees_the_new_session(rig):
    """The caller looks every 0.5 s of rig time (a test thread starved on a
    loaded machine): by its first look the hello, the zero status and the
    new session have all come. Noting the sessions opened at that look
    (instead of at the hello) waited for one more session, and timed out."""
    rig._wait_step_s = lambda: 0.5
    opened = rig.host_counters()["sessions_opened"]
    t = link_reset(rig)
    assert rig.host_counters()["sessions_opened"] == opened + 1
    hello = [T for T, m in rig._messages if m.type.name == "TLM_HELLO"]
    assert t == hello[-1] and rig.host_counters()["session_open"]


def test_no_new_session_after_the_reset_fails_it(rig):
    """The host never takes the bridge's challenge after CMD_RESET, so no
    new session opens: the reset says so, after 1 s of rig time."""
    link = rig._stack().link
    link._on_challenge = lambda challenge, echo: False
    t0 = rig.host_ms
    with pytest.raises(ResetError, match="the bridge did not close its session after CMD_RESET within 1 s"):
        link_reset(rig, timeout_s=1.0)
    assert 1000 <= rig.host_ms - t0 <= 1000 + 10   # the deadline is the host's ticks


class _Stopped:
    """A rig whose host stopped ticking (no error, no ticks)."""

    def __init__(self, rig):
        self._rig = rig
        self._messages = rig._messages
        self.steps = 0

    def _stack(self):
        return self._rig._stack()

    def _send_command(self, *a):
        self._rig._send_command(*a)

    def _wait_step_s(self):
        return 0.05

    def run_for(self, seconds):
        self.steps += 1


def test_a_host_that_stopped_ticking_is_one_error_not_a_hang(rig):
    stopped = _Stopped(rig)
    with pytest.raises(ResetError, match="the host's ticks stopped at"):
        link_reset(stopped, timeout_s=3.0)
    assert stopped.steps == STALLED_STEPS
