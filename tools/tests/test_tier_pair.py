"""pytest --romeo-core both (rtod_tools.tier_pair): one verdict per test from
its native and simavr runs; a difference fails unless a marginal decision
explains it. The inner sessions run fake rigs (no boards): what is tested is
the verdict logic and the report."""
from __future__ import annotations

import re

import pytest

pytest_plugins = ["pytester"]

INNER = '''
import pytest
from rtod_tools import cosim
from rtod_emu.decisions import Decision


class FakeRig:
    """What tier_pair reads of a LockstepRig: its scenario's core and decisions."""
    def __init__(self, core, margin):
        self.scn = type("S", (), {"romeo_core": core})()
        self.margin = margin

    def decisions(self):
        return [Decision(5_000_000, "maxhits", 7, True, self.margin)]


@pytest.fixture
def core(pytestconfig):
    return pytestconfig._rtod_rig.romeo_core


def made(core, margin):
    for observe in cosim.RIG_OBSERVERS:
        observe(FakeRig(core, margin))


def test_same_on_both(core):
    made(core, 50.0)


def test_fails_on_simavr_with_a_marginal_decision(core):
    made(core, 3.0)
    assert core == "native"


def test_fails_on_simavr_without_one(core):
    made(core, 50.0)
    assert core == "native"


def test_fails_on_both(core):
    assert False
'''


def test_verdicts_compared_and_explained(pytester):
    pytester.makepyfile(test_inner=INNER)
    r = pytester.runpytest("--romeo-core", "both", "-p", "no:cacheprovider", "-W", "default")
    r.assert_outcomes(passed=2, failed=2)
    assert re.search(r"PytestWarning: ?rtod rig: verdicts differ \(native passed, simavr failed\)", r.stdout.str())
    out = r.stdout.str()
    assert "test_fails_on_simavr_with_a_marginal_decision: verdicts differ (native passed, simavr failed), " \
           "explained by a marginal decision: maxhits #7 at 0.005000 s, margin 3.000 us" in out
    assert "FAILED test_inner.py::test_fails_on_simavr_without_one" in out
    assert "verdicts differ and no decision of the Romeo was within the tier tolerance" in out
    assert "failed on native and on simavr" in out
    # each marginal decision met, with its tier
    assert "2 marginal decision(s) met" in out
    assert "test_inner.py::test_fails_on_simavr_with_a_marginal_decision [native] maxhits #7 at 0.005000 s: " \
           "true, margin 3.000 us" in out
    assert "[simavr] maxhits #7" in out


def test_the_core_option_knows_both(pytester):
    pytester.makepyfile(test_x="def test_x(pytestconfig):\n    assert pytestconfig._rtod_rig.romeo_core in ('native', 'simavr')\n")
    pytester.runpytest("--romeo-core", "both", "-p", "no:cacheprovider").assert_outcomes(passed=1)
    r = pytester.runpytest("--romeo-core", "all", "-p", "no:cacheprovider")
    assert r.ret == pytest.ExitCode.USAGE_ERROR
