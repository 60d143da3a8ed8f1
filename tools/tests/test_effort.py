"""rtod_tools.effort: the share of a randomized search make test runs."""
from __future__ import annotations

import pytest

from rtod_tools import effort


def test_ci_runs_a_share_and_full_runs_every_case(monkeypatch):
    monkeypatch.delenv("RTOD_TEST_EFFORT", raising=False)
    assert effort.level() == "ci" and effort.cases(300) == 75 and effort.cases(1) == 1
    monkeypatch.setenv("RTOD_TEST_EFFORT", "full")
    assert effort.level() == "full" and effort.cases(300) == 300


def test_an_unknown_level_is_refused(monkeypatch):
    monkeypatch.setenv("RTOD_TEST_EFFORT", "most")
    with pytest.raises(ValueError, match="RTOD_TEST_EFFORT='most': one of ci, full"):
        effort.cases(10)
