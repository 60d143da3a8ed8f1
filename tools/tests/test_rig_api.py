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

    def run_for(self, seconds):
        pass


def test_expect_console_exact_and_lists_on_known_lines():
    r = Lines(["BOOT a", "EVENT t=5 ev=x", "EVENT t=6 ev=y", "STATUS"])
    assert r.expect_console("EVENT t=5 ev=x", exact=True, timeout_s=0).t_ms == 1
    m = r.expect_console(["STATUS", "EVENT t=6 ev=y"], exact=True, timeout_s=0)
    assert (m.index, m.value, m.t_ms) == (1, "EVENT t=6 ev=y", 2)
    r = Lines(["EVENT t=5 ev=x"])
    with pytest.raises(RigTimeout, match="no console line equal to 'EVENT t=5'"):
        r.expect_console("EVENT t=5", exact=True, timeout_s=0)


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


def test_the_first_tof_of_one_scene_agrees_on_emu_and_emu_rt():
    """t = 0 is the robot's power-on on both (emu-rt: the instant `rtod emu`
    reports in its ready file), so the first ToF of a box at 30 cm comes
    at the same time within the real-time target's tolerance (5 ms)."""
    scn = Scenario.load("e3_appear").with_overrides(**BOX_30CM)
    first = {}
    for cls in (EmuRig, EmuRtRig):
        r = cls(scn)
        try:
            r.wait_ready()
            first[r.target] = r.tof_received()[0]
        finally:
            r.close()
    (t_emu, v_emu), (t_rt, v_rt) = first["emu"], first["emu-rt"]
    print(f"first ToF: emu {t_emu} ms ({v_emu} us), emu-rt {t_rt} ms ({v_rt} us)")
    assert v_emu == v_rt
    assert abs(t_emu - t_rt) <= 5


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
