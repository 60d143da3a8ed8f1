"""Scenarios: the shipped ones load; malformed ones fail with a ScenarioError
that names the key (never a traceback from deep inside a model)."""
from __future__ import annotations

import pytest

from rtod_emu.scenario import Scenario, ScenarioError, shipped


def test_shipped_scenarios_load_and_cover_e1_to_e4():
    names = shipped()
    assert {"e1_threshold", "e2_ramp", "e3_appear", "e4_arena"} <= set(names)
    for n in names:
        Scenario.load(n)


@pytest.mark.parametrize("over, words", [
    ({"duration_s": -5}, "duration_s"),
    ({"duration_s": True}, "duration_s"),
    ({"duration_s": float("inf")}, "finite"),
    ({"bogus": 1}, "unknown scenario key 'bogus'"),
    ({"robot": {"heading_deg": "north"}}, "robot.heading_deg"),
    ({"arena": {"boxes": [{"cx": 1, "cy": 1, "w": 0.3, "h": 0.3, "colour": "red"}]}}, "unknown key 'colour'"),
    ({"arena": {"boxes": [{"cx": 1, "w": 0.3, "h": 0.3}]}}, "missing cy"),
    ({"arena": {"boxes": [{"cx": 1, "cy": 1, "w": -0.3, "h": 0.3}]}}, "arena.boxes[0].w"),
    ({"arena": {"walled": {"width": 3.0, "height": 2.0}}, "robot": {"x": 5.0, "y": 5.0}}, "outside the walled"),
    ({"links": {"udp": {"loss": "lots"}}}, "links.udp.loss"),
    ({"links": {"udp": {"latency_ms": 1.0, "jitter_ms": 2.0}}}, "jitter_ms"),
    ({"sensor": {"rays": 0}}, "sensor.rays"),
    ({"sensor": {"temperature_c": -1000}}, "temperature_c"),
    ({"sensor": {"source": "profile", "profile": [[0, "far"]]}}, "sensor.profile[0]"),
    ({"firmware": "romeo_ble_test", "synth": {"mode": "fixed", "a": 100000}}, "synth.a"),
    ({"synth": {"mode": "fixed", "a": 1000}}, "test build"),
    ({"events": [["soon", "wifi_down"]]}, "events[0]"),
    ({"seed": "abc"}, "seed"),
    ({"telemetry": "all"}, "telemetry"),
    ({"links": {"spike_line": {"min_pulse_ns": -5}}}, "min_pulse_ns"),
])
def test_malformed_scenarios_name_the_key(over, words):
    with pytest.raises(ScenarioError) as e:
        Scenario.from_dict(over)
    assert words in str(e.value)


def test_build_time_problems_are_scenario_errors():
    from rtod_tools.cosim import LockstepRig

    scn = Scenario.from_dict({"robot": {"x": 1.0, "y": 1.0},
                              "arena": {"walled": {"width": 3.0, "height": 2.0},
                                        "boxes": [{"cx": 1.0, "cy": 1.0, "w": 0.5, "h": 0.5}]}})
    with pytest.raises(ScenarioError, match="overlaps box 'box0'"):
        LockstepRig(scn)
    with pytest.raises(ScenarioError, match="unknown SNN backend"):
        LockstepRig(Scenario.from_dict({"host": {"backend": "bogus"}}))


def test_unreadable_files(tmp_path):
    bad = tmp_path / "b.toml"
    bad.write_bytes(b"\xff\xfe")
    with pytest.raises(ScenarioError, match="not a valid TOML"):
        Scenario.load(bad)
    with pytest.raises(ScenarioError, match="not found"):
        Scenario.load("no_such_scenario")


@pytest.mark.parametrize("over,msg", [
    ({"duration_s": 1e308}, "duration_s must be <="),
    ({"sensor": {"rays": 100_000_000}}, "sensor.rays must be an integer 1..1024"),
])
def test_values_that_would_blow_up_time_or_memory_are_clear_errors(over, msg):
    from rtod_emu.scenario import Scenario, ScenarioError

    with pytest.raises(ScenarioError, match=msg.replace(".", r"\.")):
        Scenario.load("e4_arena").with_overrides(**over)


def test_rtod_demo_duration_out_of_range_exits_2(capsys):
    from rtod_tools.cli import main

    assert main(["demo", "--duration", "1e308"]) == 2
    assert "duration_s must be <=" in capsys.readouterr().err
