"""The rig's observation API (tools/rtod_tools/rig.py): expect_console and
expect_frame as users know them, and one time origin on every target."""
from __future__ import annotations

import pytest

from rtod_emu.scenario import Scenario
from rtod_tools.rig import EmuRig, EmuRtRig, Rig, RigTimeout


@pytest.fixture(scope="module")
def rig():
    r = EmuRig(Scenario.load("e1_threshold").with_overrides(synth={"mode": "sensor"}))
    r.wait_ready()
    yield r
    r.close()


def test_expect_console_a_pattern_a_list_exact_and_not_matching(rig):
    rig.hello()
    m = rig.expect_console(r"ev=ident fw=huzzah32 id=([0-9a-f]{8})", timeout_s=1.0)
    assert m.index == 0 and len(m[1]) == 8 and m.value.startswith("EVENT t=") and m.t_ms > 0
    rig.hello()
    m = rig.expect_console([r"ev=no_such_event", r"ev=ident"], timeout_s=1.0)
    assert m.index == 1 and m.pattern == r"ev=ident"
    rig.hello()
    line = rig.expect_console(r"ev=ident", timeout_s=1.0).value
    rig.hello()   # the same event again, at another time: not the same line
    with pytest.raises(RigTimeout, match="no console line equal to"):
        rig.expect_console(line, exact=True, timeout_s=0.3)
    rig.hello()
    with pytest.raises(RigTimeout, match="matches not_matching='ev=ident'"):
        rig.expect_console("ev=never", not_matching="ev=ident", timeout_s=1.0)


class Lines(Rig):
    """A rig whose console already holds some lines (no robot)."""
    target = "lines"

    def __init__(self, lines):
        super().__init__()
        self.console_lines[:] = lines
        self._console_t[:] = range(len(lines))
        self.now_s = 0.0

    def run_for(self, seconds):   # its clock moves; no line comes
        self.now_s += seconds


def test_expect_console_exact_and_lists_on_known_lines():
    r = Lines(["BOOT a", "EVENT t=5 ev=x", "EVENT t=6 ev=y", "STATUS"])
    assert r.expect_console("EVENT t=5 ev=x", exact=True, timeout_s=0).t_ms == 1
    m = r.expect_console(["STATUS", "EVENT t=6 ev=y"], exact=True, timeout_s=0)
    assert (m.index, m.value, m.t_ms) == (1, "EVENT t=6 ev=y", 2)
    r = Lines(["EVENT t=5 ev=x"])
    with pytest.raises(RigTimeout, match="no console line equal to 'EVENT t=5'"):
        r.expect_console("EVENT t=5", exact=True, timeout_s=0)
    with pytest.raises(RigTimeout):   # a timeout counts the rig's clock: 0.25 s, then it gives up
        r.expect_console("EVENT t=5", exact=True, timeout_s=0.25)
    assert r.now_s == pytest.approx(0.25)


def test_expect_frame_types_payload_filter_and_not_matching(rig):
    rig.synth_fixed(1177)
    f = rig.expect_frame("TOF", timeout_s=2.0, where=lambda v: v[0] == 1177)
    assert f.values[0] == 1177 and len(f.values) == 2 and f.type.name == "TOF" and f.index == 0   # tof_us, tof_seq
    rig.hello()
    f = rig.expect_frame(["BRIDGE_IDENT", "TLM_IDENT"], timeout_s=1.0)
    assert f.index in (0, 1) and f.values[2] != 0
    with pytest.raises(RigTimeout, match="matches not_matching=<MsgType.TOF"):
        rig.expect_frame("TLM_RAW", not_matching="TOF", timeout_s=1.0)
    t0 = rig.now_s
    with pytest.raises(RigTimeout, match="no TLM_RAW from the robot within 0.3 s"):
        rig.expect_frame("TLM_RAW", timeout_s=0.3)
    assert rig.now_s - t0 == pytest.approx(0.3, abs=0.02)   # virtual time on emu


BOX_30CM = {"sensor": {"source": "profile", "profile": [[0.0, 30.0]]}, "duration_s": 5.0}


# the real-time target's tolerance on an idle machine (the emulated link's
# latency, which loopback does not have, and the 1 ms grids)
RT_TOLERANCE_MS = 5
# the emu's run of the scene whose ToF values give their spread (83 ToFs)
EMU_SPAN_S = 20.0


def _first_tof_on_emu_rt_and_emu(rt_rig=EmuRtRig):
    """The first TOF the emu-rt host heard and the emu's TOF of the same
    tof_seq (the Romeo's TOF counter): on a loaded machine the host process
    opens its session after the robot's first ToF, and hears a later one.
    Returns (emu's (t_ms, values), the spread of emu's tof_us after its
    first, emu-rt's (t_ms, values), emu-rt's (early, late) from its own
    lateness records)."""
    scn = Scenario.load("e3_appear").with_overrides(**BOX_30CM)
    r = rt_rig(scn)
    try:
        r.wait_ready()
        rt = r.expect_frame("TOF", timeout_s=1.0)
    finally:
        r.close()
    slack = r.lateness_ms(rt.t_ms)
    e = EmuRig(scn)
    try:
        e.run_for(max(EMU_SPAN_S, rt.t_ms / 1000 + 1.0))
        tofs = [(T - e.origin_ms, m.values) for T, m in e._messages if m.type.name == "TOF"]
    finally:
        e.close()
    emu = next((t, v) for t, v in tofs if v[1] == rt.values[1])
    later = [v[0] for _, v in tofs if v[1] > 0]
    return emu, max(later) - min(later), (rt.t_ms, rt.values), slack


def _check_the_same_instant(emu, emu_spread, rt, slack):
    """The same ToF: its time within the tolerance and the lateness; its
    value the emu's when it is the Romeo's first (no heartbeat has reached
    the Romeo yet on either target), else within the spread of the emu's
    own values of the box: from the first heartbeat on, a UART byte during
    an echo shortens pulseIn's count, and which pings that hits follows the
    host's heartbeat grid, whose phase is the host's start."""
    (t_emu, v_emu), (t_rt, v_rt), (early, late) = emu, rt, slack
    print(f"TOF (tof_us, tof_seq) {v_rt}: emu {t_emu} ms {v_emu}, emu-rt {t_rt} ms; emu-rt may be early by "
          f"{RT_TOLERANCE_MS} + {early:.1f} ms (its host's lateness), late by {RT_TOLERANCE_MS} + {late:.1f} ms "
          f"(its robot's); the emu's ToFs after its first spread over {emu_spread} us")
    assert v_emu[1] == v_rt[1]
    assert abs(v_rt[0] - v_emu[0]) <= (0 if v_rt[1] == 0 else emu_spread)
    lo, hi = -(RT_TOLERANCE_MS + early), RT_TOLERANCE_MS + late
    assert lo <= t_rt - t_emu <= hi, f"emu-rt - emu = {t_rt - t_emu} ms: not in {lo:.1f}..{hi:.1f} ms"


def test_the_first_tof_of_one_scene_agrees_on_emu_and_emu_rt():
    """t = 0 is the robot's power-on on both (emu-rt: the instant `rtod emu`
    reports in its ready file), so a ToF of a box at 30 cm comes at the same
    time on both: within the real-time target's tolerance (5 ms) widened by
    what that run's own lateness records say its clocks slipped (the host's
    ticks behind the wall clock make it early, the robot's quanta late)."""
    _check_the_same_instant(*_first_tof_on_emu_rt_and_emu())


@pytest.mark.realtime
@pytest.mark.parametrize("fault_ms", [250, -250])
def test_a_time_origin_off_by_a_quarter_second_fails_the_agreement_check(fault_ms):
    """The lateness records widen the check only as far as the run's clocks
    slipped: t = 0 off the robot's power-on by 250 ms either way (the
    instant of the ready file misread; > 0: later) still fails it."""
    class Faulty(EmuRtRig):
        def _set_origin(self, robot_t0_ns):
            super()._set_origin(robot_t0_ns + fault_ms * 1_000_000)

    emu, spread, rt, (early, late) = _first_tof_on_emu_rt_and_emu(Faulty)
    hides = early if fault_ms > 0 else late
    if RT_TOLERANCE_MS + hides >= abs(fault_ms):
        pytest.skip(f"this run's clocks slipped by {hides:.1f} ms: a {abs(fault_ms)} ms error is within them")
    with pytest.raises(AssertionError, match=r"emu-rt - emu = -?\d+ ms: not in"):
        _check_the_same_instant(emu, spread, rt, (early, late))


def test_docs_plugin_md_lists_every_option_fixture_marker_and_rig_method(pytestconfig):
    """docs/plugin.md is the reference: nothing the plugin offers is missing."""
    import inspect
    from pathlib import Path

    from rtod_tools import rig as rigmod

    doc = (Path(__file__).resolve().parents[2] / "docs" / "plugin.md").read_text()
    group = pytestconfig._parser.getgroup("rtod-rig")
    options = [name for opt in group.options for name in opt.names() if name.startswith("--")]
    assert len(options) >= 15
    missing = [o for o in options if f"`{o}`" not in doc]
    fixtures = ["make_rig", "rig", "rig_target", "rig_fast_forward", "rig_scenario_overrides", "rig_strategy"]
    fm = pytestconfig._getini("markers") if hasattr(pytestconfig, "_getini") else pytestconfig.getini("markers")
    markers = [m.split(":")[0].split("(")[0] for m in fm if m.startswith(("emu_only", "rig_"))]
    assert {"emu_only", "rig_scenario", "rig_state"} <= set(markers)
    methods = [n for n, v in inspect.getmembers(rigmod.Rig) if not n.startswith("_")
               and (callable(v) or isinstance(v, property))]
    missing += [f for f in fixtures if f"`{f}`" not in doc and f"`{f}(" not in doc]
    missing += [m for m in markers if f"`{m}`" not in doc and f"`{m}(" not in doc]
    missing += [m for m in methods + ["origin_ms", "console_lines"] if f"`{m}`" not in doc and f"`{m}(" not in doc]
    assert not missing, f"docs/plugin.md does not list: {missing}"
