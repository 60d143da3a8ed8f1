"""`pytest --romeo-core both`: every selected rig test on both Romeo tiers.

Each test runs twice in a row, its Romeo first native, then as its AVR ELF
on simavr (the plugin's `romeo_core` option set for that run, so `make_rig`
and `rig_scenario_overrides` pick it up), and is reported once:

* the same verdict on both tiers: that verdict;
* different verdicts: a failure, unless a decision of the Romeo's firmware
  sat within the tier tolerance of its threshold in either run (a marginal
  decision, rtod_emu.decisions): then it passes with a warning naming the
  decision and its margins -- both tiers were right within their timing
  tolerance, the verdict fell on a coin edge.

Every marginal decision the runs met is printed at the end of the session
(test, tier, decision, instant, margin). The decisions come from every
LockstepRig the test made (rtod_tools.cosim.RIG_OBSERVERS).
"""
from __future__ import annotations

import copy

import pytest

CORES = ("native", "simavr")
PROPERTY = "rtod_tier_pair"   # the teardown report's attribute with the pair's marginal decisions


def install(config) -> None:
    """Called by the rig plugin when --romeo-core is `both`."""
    config._rtod_rig.romeo_core = CORES[0]
    config.pluginmanager.register(TierPair(config), "rtod_tier_pair")


def _marginal(rigs: list) -> list:
    """(the rig's Romeo core, Decision) of every marginal decision of these rigs
    (a rig made by hand, e.g. a replay, may run native in both runs)."""
    from rtod_emu.decisions import tolerance_us

    out = []
    for rig in rigs:
        out += [(rig.scn.romeo_core, d) for d in rig.decisions() if d.margin_us <= tolerance_us(d.kind)]
    return out


def _verdict(reports: list) -> str:
    if any(r.failed for r in reports):
        return "failed"
    call = next((r for r in reports if r.when == "call"), None)
    if call is None:   # skipped at setup
        return "skipped" if any(r.skipped for r in reports) else "failed"
    return call.outcome


class TierPair:
    def __init__(self, config):
        self.config = config
        # collected from the reports (their attribute PROPERTY, which
        # pytest's report serialisation carries), so that the session's end
        # lists them under pytest-xdist too (the workers' reports reach the
        # controller, their terminal summaries do not)
        self.met: list[tuple[str, str, dict]] = []         # (nodeid, core, Decision.as_dict())
        self.explained: list[tuple[str, str]] = []          # (nodeid, why)

    @pytest.hookimpl(tryfirst=True)
    def pytest_runtest_protocol(self, item, nextitem):
        from _pytest.runner import runtestprotocol
        from rtod_tools import cosim

        opts = item.config._rtod_rig
        item.ihook.pytest_runtest_logstart(nodeid=item.nodeid, location=item.location)
        runs = {}
        for i, core in enumerate(CORES):
            opts.romeo_core = core
            rigs: list = []
            cosim.RIG_OBSERVERS.append(rigs.append)
            try:
                if i:
                    item._initrequest()   # fresh fixtures for the second run
                # between the runs only the test's own fixtures are torn down
                last = i == len(CORES) - 1
                reports = runtestprotocol(item, log=False, nextitem=nextitem if last else item.parent)
            finally:
                cosim.RIG_OBSERVERS.remove(rigs.append)
                opts.romeo_core = CORES[0]
            marginal = _marginal(rigs)
            runs[core] = (reports, _verdict(reports), marginal)
        self._report(item, runs)
        item.ihook.pytest_runtest_logfinish(nodeid=item.nodeid, location=item.location)
        return True

    def _report(self, item, runs: dict) -> None:
        """One set of reports for the pair (module docstring): the native
        run's when the verdicts agree, else the failing or, when a marginal
        decision explains the difference, the passing run's."""
        (rn, vn, mn), (ra, va, ma) = runs["native"], runs["simavr"]
        reports = [copy.copy(r) for r in rn]
        explained = None
        if vn != va and "failed" in (vn, va):
            marginal = [d for _, d in mn + ma]
            failing, passing = (rn, ra) if vn == "failed" else (ra, rn)
            if marginal:
                d = min(marginal, key=lambda d: d.margin_us)
                why = (f"verdicts differ (native {vn}, simavr {va}), explained by a marginal decision: "
                       f"{d.kind} #{d.index} at {d.t_ns / 1e9:.6f} s, margin {d.margin_us:.3f} us "
                       f"({len(marginal)} marginal decision(s) met)")
                explained = why
                item.warn(pytest.PytestWarning(f"rtod rig: {why}"))
                reports = [copy.copy(r) for r in passing]
            else:
                reports = [copy.copy(r) for r in failing]
                for r in reports:
                    if r.failed:
                        r.sections = list(r.sections) + [(
                            "tier verdicts", f"native {vn}, simavr {va}: the verdicts differ and no decision of "
                                             f"the Romeo was within the tier tolerance of its threshold (unexplained)")]
        elif vn == va == "failed":
            for r in reports:
                if r.failed:
                    r.sections = list(r.sections) + [("tier verdicts", "failed on native and on simavr")]
        met = [(c, d.as_dict()) for c, d in mn + ma]
        for r in reports:
            if r.when == "teardown":
                setattr(r, PROPERTY, {"met": met, "explained": explained})
                # the item's properties after both runs (a property a plugin
                # keeps per item, e.g. the CPU the root conftest.py counts,
                # covers the pair, not the first run alone)
                r.user_properties = list(item.user_properties)
            item.ihook.pytest_runtest_logreport(report=r)

    def pytest_runtest_logreport(self, report):
        value = getattr(report, PROPERTY, None)
        if value is not None:
            self.met += [(report.nodeid, c, d) for c, d in value["met"]]
            if value["explained"]:
                self.explained.append((report.nodeid, value["explained"]))

    def pytest_terminal_summary(self, terminalreporter):
        tr = terminalreporter
        tr.section("rtod rig: Romeo tiers (--romeo-core both)")
        for nodeid, why in self.explained:
            tr.write_line(f"{nodeid}: {why}")
        if not self.met:
            tr.write_line("no marginal decision met (none within the tier tolerance of its threshold)")
            return
        tr.write_line(f"{len(self.met)} marginal decision(s) met (margin <= the tier tolerance):")
        for nodeid, core, d in self.met:
            tr.write_line(f"  {nodeid} [{core}] {d['kind']} #{d['index']} at {d['t_s']:.6f} s: "
                          f"{'true' if d['outcome'] else 'false'}, margin {d['margin_us']:.3f} us")
