"""The main-job commands end to end: rtod demo, rtod threshold, rtod emu."""
from __future__ import annotations

import json

import pytest

from rtod_tools.cli import main


def test_demo_json_summary_and_output_folder(tmp_path, capsys):
    rc = main(["demo", "--duration", "15", "--json", "--out", str(tmp_path / "out")])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    for key in ("sim_time_s", "wall_time_s", "output_spikes", "turns", "collisions",
                "tof_messages", "injected_spikes", "drops"):
        assert key in s
    assert s["sim_time_s"] == pytest.approx(15.0)
    assert s["tof_messages"] > 30 and s["collisions"] == 0
    out = tmp_path / "out"
    for name in ("events.tsv", "trace.asc", "pins.vcd", "run.png", "summary.json", "host/summary.json"):
        assert (out / name).is_file(), name
    assert (out / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "$var wire 1" in (out / "pins.vcd").read_text()


def test_demo_bad_scenario_is_a_clear_error(capsys):
    assert main(["demo", "--scenario", "no_such_scenario"]) == 2
    assert "not found" in capsys.readouterr().err


def test_threshold_comes_from_the_loop_and_matches_the_neuron(capsys):
    """The closed-loop answer brackets the threshold the neuron alone
    predicts: output iff the injector's ISI (in ticks) is within the firing
    window of a constant train (rtod_host.snn.windows)."""
    from rtod_host.encoder import isi_ticks
    from rtod_host.snn import load_network
    from rtod_host.snn.windows import predict_output_for_isi

    rc = main(["threshold", "--lo", "30", "--hi", "45", "--resolution", "0.2", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    assert r["silent_cm"] - r["fires_cm"] <= 0.2 + 1e-9
    assert 30 < r["fires_cm"] < r["silent_cm"] < 45
    spec = load_network()
    assert predict_output_for_isi(spec, isi_ticks(r["fires_tof_us"]), 4000)
    assert not predict_output_for_isi(spec, isi_ticks(r["silent_tof_us"]), 4000)
    # every distance tried was a real closed-loop run with ToF messages
    assert all(t["tof_messages"] > 5 for t in r["tried"])


def test_threshold_rejects_a_production_template(capsys):
    assert main(["threshold", "--scenario", "e4_arena"]) == 2
    assert "test build" in capsys.readouterr().err


@pytest.mark.realtime
def test_rtod_emu_runs_in_real_time_with_consoles(capsys):
    from rtod_tools.rig import free_udp_port

    port = free_udp_port("127.0.0.1")
    rc = main(["emu", "--scenario", "e3_appear", "--bind", f"127.0.0.1:{port}",
               "--host", f"127.0.0.1:{free_udp_port('127.0.0.1')}", "--duration", "1.5", "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["sim_time_s"] == pytest.approx(1.5)
    assert s["pings"] >= 20
    assert s["udp_out"] >= 1          # TOF datagrams went out to the (absent) host
    assert all(p.startswith("/dev/") for p in s["consoles"].values())
