"""Everything the rig ships runs: every sweep spec (reduced: the same code
path, shorter runs, a sample of the grid), a sweep per sensor source, every
scenario through `rtod demo`; and the demo's summary tells losses from
bookkeeping."""
from __future__ import annotations

import json

import pytest

pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

from rtod_emu.scenario import shipped  # noqa: E402
from rtod_tools.cli import main  # noqa: E402
from rtod_tools.sweep import load_spec, shipped_specs, spec_dir  # noqa: E402
from rtod_tools.sweep.runner import run_sweep  # noqa: E402

SPECS = shipped_specs()


def _rows(out):
    return pq.read_table(out / "results.parquet").to_pylist()


def test_the_e4_sweep_of_the_issue_has_no_error_row(tmp_path, capsys):
    """Arena source: the detection metric uses the run's own ray cast."""
    spec = tmp_path / "e4.toml"
    spec.write_text('scenario = "e4_arena"\nduration_s = 20.0\nseeds = [1, 2]\n'
                    '[grid]\n"links.udp.loss" = [0.0, 0.2]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "2", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rows = _rows(tmp_path / "out")
    assert summary["runs_run"] == 4 and len(rows) == 4
    assert [r["error"] for r in rows] == [None] * 4
    # the robot starts facing a wall 0.4-0.6 m ahead: it first fires well inside the 100 cm range
    assert all(r["first_detection_cm"] is not None and 10.0 < r["first_detection_cm"] < 60.0 for r in rows)


@pytest.mark.parametrize("name", SPECS)
def test_every_shipped_spec_runs_reduced_with_no_error_row(name, tmp_path):
    spec = load_spec(spec_dir() / f"{name}.toml").reduced(duration_s=3.0, sample=4)
    res = run_sweep(spec, tmp_path / "out", workers=2, progress=False)
    rows = _rows(tmp_path / "out")
    assert res.runs_total == len(rows) == min(4, len(load_spec(spec_dir() / f"{name}.toml").points()))
    assert [r["error"] for r in rows] == [None] * len(rows), rows


@pytest.mark.parametrize("source,scenario,duration,over", [
    ("arena", "e4_arena", 12.0, ""),
    ("profile", "e3_appear", 4.0, ""),
    ("none", "e1_threshold", 4.0, '[overrides]\n"synth.mode" = "fixed"\n"synth.a" = 1177\n'),
])
def test_a_sweep_for_every_sensor_source(source, scenario, duration, over, tmp_path):
    from rtod_emu.scenario import Scenario

    assert Scenario.load(scenario).sensor["source"] == source
    spec = tmp_path / "s.toml"
    spec.write_text(f'scenario = "{scenario}"\nduration_s = {duration}\nseeds = [1]\n{over}'
                    '[grid]\n"links.udp.latency_ms" = [1.0, 5.0]\n')
    run_sweep(load_spec(spec), tmp_path / "out", workers=1, progress=False)
    rows = _rows(tmp_path / "out")
    assert [r["error"] for r in rows] == [None, None]
    # each source has its ground truth at the first output spike
    assert all(r["output_spikes"] > 0 and r["first_detection_cm"] is not None for r in rows), rows


@pytest.mark.parametrize("name", shipped())
def test_every_shipped_scenario_runs_through_rtod_demo(name, capsys):
    assert main(["demo", "--scenario", name, "--duration", "2", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["scenario"] == name and s["sim_time_s"] == pytest.approx(2.0)


def _demo(capsys, *args) -> dict:
    assert main(["demo", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_a_nominal_e4_run_loses_nothing(capsys):
    s = _demo(capsys)
    assert s["losses_total"] == 0 and set(s["losses"].values()) == {0}
    # what used to read as drops is bookkeeping: the boot hello before the
    # bridge's UART was open, the session opening
    assert s["bookkeeping"]["uart_lost_no_receiver"] > 0
    assert s["bookkeeping"]["sessions_opened"] == 1


def test_injected_udp_loss_is_counted_once_in_losses_total(capsys):
    s = _demo(capsys, "--scenario", "e1_threshold", "--duration", "30", "--set", "links.udp.loss=0.2",
              "--set", 'synth={mode="fixed", a=1177}')
    injected = sum(c["lost"] + c["corrupted"] for c in s["drops"]["udp"].values())
    assert injected > 20
    assert s["losses_total"] == injected == s["losses"]["udp_robot_to_host"] + s["losses"]["udp_host_to_robot"]


def test_wifi_down_losses_are_the_datagrams_the_bridge_could_not_send_or_receive(capsys):
    s = _demo(capsys, "--scenario", "e4_wifi_loss")
    assert s["losses"]["udp_robot_to_host"] > 0 and s["losses"]["udp_host_to_robot"] > 100
    assert s["losses_total"] == sum(s["losses"].values())


def test_demo_set_rejects_unknown_keys_and_bad_items(capsys):
    assert main(["demo", "--set", "links.udp.nope=1"]) == 2
    assert "links.udp.nope" in capsys.readouterr().err
    assert main(["demo", "--set", "nokey"]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err
