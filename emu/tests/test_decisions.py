"""Decision margins (rtod_emu.decisions) and the tier differential that uses
them (rtod_emu.conformance: outside stimulus files, closed-loop scenarios,
the first divergence explained). docs/fidelity.md, "Decision margins"."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rtod_emu import conformance, decisions
from rtod_emu.decisions import Decision

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples" / "conformance"
ECHOES, SPIKES = EXAMPLES / "boundary_echoes.txt", EXAMPLES / "boundary_spikes.txt"
MS = 1_000_000


def _avr():
    missing = [t for t in ("avr-gcc", "avr-nm", "make") if shutil.which(t) is None]
    if missing:
        pytest.skip(f"AVR toolchain missing ({', '.join(missing)}): tools/setup.sh installs it")


# ------------------------------------------------------------ the derivations
def test_millis_model_is_the_avr_cores_arithmetic():
    # k timer0 overflows -> k + floor(3k/125) ms (MILLIS_INC 1, FRACT_INC 3, FRACT_MAX 125)
    t0, p = decisions.TIMER0_START_NS, decisions.TIMER0_PERIOD_NS
    assert decisions.millis_at(t0 + p - 1) == 0
    assert decisions.millis_at(t0 + p) == 1
    assert decisions.millis_at(t0 + 125 * p) == 128
    assert decisions.millis_at(t0 + 1000 * p) == 1024
    for ms in (1, 2, 41, 42, 500, 1000, 123_457):
        t = decisions.instant_of_millis(ms)
        assert decisions.millis_at(t) >= ms > decisions.millis_at(t - 1)


def test_the_columns_give_the_lists_decisions_and_summary():
    """Decisions (the columns a run's end reads) against the Decision list:
    the same decisions in (t, kind, index) order, the same summary, the
    near ones by margin, in order."""
    obs = [(t * MS, 1, 1500 + (t * 37) % 200, 1500, t % 3) for t in range(1, 60)]
    pings = [(t * 40 * MS, t * 40 * MS + w) for t, w in enumerate((1_000_000, 7_990_000, 8_000_000, 8_010_000, 38_000_000))]
    spikes, beats = [100 * MS, 601 * MS, 1_101 * MS + 4_000, 1_200 * MS], [300 * MS, 1_300 * MS, 2_301 * MS]
    cols = decisions.derive_columns(obs, pings, spikes, beats)
    ds = cols.list()
    assert ds == decisions.derive(obs, pings, spikes, beats) and len(ds) == len(cols) > 40
    assert {d.kind for d in ds} == set(decisions.KINDS)
    assert ds == sorted(ds, key=lambda d: (d.t_ns, decisions.KIND_ID[d.kind], d.index))
    assert all(type(d.t_ns) is int and type(d.outcome) is bool and type(d.margin_us) is float for d in ds)
    assert decisions.summary(cols) == decisions.summary(ds)
    assert cols.within(50.0) == [d for d in ds if d.margin_us <= 50.0] != []
    assert decisions.summary([])["by_kind"]["maxhits"] == {"count": 0, "outcome_true": 0, "min_margin_us": None,
                                                          "tolerance_us": decisions.tolerance_us("maxhits"), "marginal": 0}


def test_maxhits_margin_is_the_distance_from_the_window():
    # (t, point, m, first, hits): the first reading of a count compares nothing
    obs = [(0, 1, 1500, 0, 0), (1, 1, 1620, 1500, 1), (2, 1, 1621, 1620, 2), (3, 1, 1742, 1621, 1),
           (4, 1, 1500, 1742, 1)]
    ds = decisions.maxhits(obs, max_error_us=120)
    assert [(d.index, d.outcome, d.margin_us) for d in ds] == [(1, True, 0.0), (2, True, 119.0), (3, False, 1.0),
                                                               (4, False, 122.0)]


def test_turn_timeout_race_against_the_next_spike():
    blocked = decisions._Blocked([])
    t_due = decisions.instant_of_millis(decisions.millis_at(10 * MS + decisions.SPIKE_STAMP_DELAY_NS) + 500)
    # a spike 30 us before the 500 ms run out restarts it; one 30 us after comes after a forward
    early = t_due - 30_000 - decisions.SPIKE_STAMP_DELAY_NS
    late = t_due + 30_000 - decisions.SPIKE_STAMP_DELAY_NS
    (a,) = decisions.turn_timeout([10 * MS, early], blocked)
    (b,) = decisions.turn_timeout([10 * MS, late], blocked)
    assert (a.outcome, a.margin_us) == (False, 30.0)
    assert (b.outcome, b.margin_us) == (True, 30.0)
    # the loop blocked in a ping when the timeout ran out: it is judged when pulseIn returns
    (c,) = decisions.turn_timeout([10 * MS, late], decisions._Blocked([(t_due - 1000, t_due + 100_000)]))
    assert c.outcome is False and c.margin_us == pytest.approx(70.0)


def test_first_difference_names_the_decision_and_whether_it_was_marginal():
    a = [Decision(1, "maxhits", 1, True, 90.0), Decision(5, "maxhits", 2, True, 2.0)]
    b = [Decision(1, "maxhits", 1, True, 91.0), Decision(6, "maxhits", 2, False, 5.0)]
    d = decisions.first_difference(a, b)
    assert d["decision"] == "maxhits" and d["index"] == 2 and d["marginal"] is True
    assert decisions.first_difference(a, b, before_ns=4) is None
    far = [Decision(1, "maxhits", 1, True, 90.0), Decision(6, "maxhits", 2, False, 9.0)]
    assert decisions.first_difference(a, far)["marginal"] is False   # 9 us > the 8 us ToF tolerance


def test_decision_trace_record_round_trips_through_the_trace_tools():
    from rtod_tools.cli_trace import describe
    from rtod_link.trace import Kind

    d = Decision(123, "no_echo_timeout", 4, False, 3.25)
    assert describe(Kind.DECISION, d.trace_data()) == "no_echo_timeout false, margin 3.250 us"


# ------------------------------------------------------------ both tiers
def test_both_tiers_report_the_same_maxhits_inputs_on_the_boundary_stimulus():
    """The native hook and the simavr probe at MaxHits::push see the same
    pushes (one per ping) with readings within the ToF tolerance."""
    _avr()
    stim = conformance.file_stimulus(str(ECHOES), None)
    stim.end_ns = 2000 * MS
    nat = conformance.run_core("romeo_ble", "native", stim)
    avr = conformance.run_core("romeo_ble", "simavr", stim)
    on, oa = nat.observations, avr.observations
    assert len(on) == len(oa) == len(nat.trig_fall) >= 30
    assert {o[1] for o in on + oa} == {decisions.OBS_MAXHITS}
    assert max(abs(x[2] - y[2]) for x, y in zip(on, oa)) <= conformance.TOF_TOLERANCE_US
    # the readings are the echo widths less the ISR time pulseIn does not count (timer0, the
    # heartbeat bytes' RX ISRs: up to ~45 us), as on the chip
    for x in on:
        assert any(-50 <= x[2] - w <= 8 for w in (1500, 1560, 1620)), x


def test_the_derived_turn_timeout_outcomes_are_what_the_motor_pin_did():
    stim = conformance.stimulus("romeo_ble", quick=True)
    log = conformance.run_core("romeo_ble", "native", stim)
    m2 = [(t, v) for t, p, k, v in log.pin_events if p == 7 and k == 0]
    ds = [d for d in decisions.from_log(log) if d.kind == "turn_timeout"]
    spikes = sorted(log.spikes)
    assert len(ds) == len(spikes) - 1 >= 5
    for d in ds:
        prev, nxt = spikes[d.index - 1], spikes[d.index]
        went_forward = any(v == 1 and prev < t < nxt for t, v in m2)
        assert d.outcome == went_forward, d


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "rtod_tools.cli", "conformance", *args], capture_output=True,
                          text=True, timeout=600)


def test_conformance_on_the_boundary_stimulus_explains_the_divergence_by_maxhits():
    _avr()
    r = _cli("--echo-file", str(ECHOES), "--spike-file", str(SPIKES), "--json")
    rep = json.loads(r.stdout)
    assert rep["stimulus"] == "files" and rep["first_divergence"] is not None
    cause = rep["explained_by"]
    assert cause["decision"] == "maxhits" and cause["outcome_native"] != cause["outcome_other"]
    assert cause["margin_us_native"] <= 8 and cause["margin_us_other"] <= 8
    assert rep["unexplained"] == 0 and rep["checks"]["frames_equal"] is True
    # the divergence comes after the decision, within a ping or so
    assert 0 <= rep["first_divergence"]["t_s"] - cause["t_s"] < 0.2
    # pass is false only for a tolerance: here the ping period's median (a
    # sawtooth; mean ~0) and, since the explained divergence puts the tiers'
    # pings 180 ms apart, the spike -> turn latency (a spike meets one tier
    # between pings and the other inside pulseIn)
    failed = {k for k, ok in rep["checks"].items() if not ok}
    assert rep["pass"] is (not failed) and r.returncode == (0 if rep["pass"] else 1)
    assert failed <= {"ping_period_diff_us_median", "spike_to_turn_diff_us_median"}


@pytest.mark.parametrize("content, why", [("1500\nabc\n", "'abc' is not a number"), ("# none\n", "no values"),
                                          ("-5\n", "outside 0..")])
def test_bad_stimulus_files_exit_2_with_one_line(tmp_path, content, why):
    f = tmp_path / "echo.txt"
    f.write_text(content)
    r = _cli("--echo-file", str(f))
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and why in r.stderr and "Traceback" not in r.stderr
    r = _cli("--spike-file", str(tmp_path / "missing.txt"))
    assert r.returncode == 2 and "cannot read it" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = _cli("--scenario", "e3_appear", "--echo-file", str(f))
    assert r.returncode == 2 and "closed loop" in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("scenario", ["e1_threshold", "e3_appear"])
def test_closed_loop_scenario_agrees_on_both_tiers(scenario):
    _avr()
    r = _cli("--scenario", scenario, "--json")
    rep = json.loads(r.stdout)
    assert rep["pass"] is True and r.returncode == 0, rep["first_divergence"]
    assert rep["unexplained"] == 0 and rep["differences"] == 0
    assert rep["events_native"] == rep["events_avr"] > 100
    # the tiers' pings line up (before the UART reset fix the ELF's first ping came 1.85 ms late)
    assert rep["max_offset_ms"]["SENSOR"] < 1.0
    for key in ("decisions_native", "decisions_avr"):
        assert rep[key]["by_kind"]["maxhits"]["count"] > 40


def test_demo_json_reports_the_smallest_decision_margin():
    r = subprocess.run([sys.executable, "-m", "rtod_tools.cli", "demo", "--scenario", "e4_arena", "--duration",
                        "30", "--json"], capture_output=True, text=True, timeout=600)
    s = json.loads(r.stdout)
    assert r.returncode == 0
    low = s["min_decision"]
    assert s["min_decision_margin_us"] == low["margin_us"] >= 0 and low["kind"] in decisions.KINDS
    by = s["decisions"]["by_kind"]
    assert by["maxhits"]["count"] > 300 and by["no_echo_timeout"]["count"] >= by["maxhits"]["count"]
    assert min(v["min_margin_us"] for v in by.values() if v["min_margin_us"] is not None) == low["margin_us"]
