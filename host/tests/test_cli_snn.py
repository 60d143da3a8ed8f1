import argparse
import json

import pytest

from rtod_host import cli_snn


def run(argv, capsys):
    p = argparse.ArgumentParser()
    sub = p.add_subparsers()
    cli_snn.register(sub)
    a = p.parse_args(argv)
    rc = a.func(a)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_response_json_known_case(capsys):
    rc, out, _ = run(["snn", "response", "--isi-ms", "20", "--duration-ms", "300", "--json"], capsys)
    assert rc == 0
    d = json.loads(out)
    assert d["output_spikes_ms"] == [42, 64, 88, 121, 143, 166, 201, 223, 246, 281]
    assert d["input_spikes_ms"] == list(range(20, 300, 20))
    assert d["mode"] == "fixed" and d["v_min_mV"] == -65.0 and d["v_max_mV"] < -59.5 + 0.01


def test_response_train_and_float(capsys):
    rc, out, _ = run(["snn", "response", "--train", "5,10,15,20,25", "--duration-ms", "100", "--json",
                      "--mode", "float64"], capsys)
    d = json.loads(out)
    assert rc == 0 and d["mode"] == "float64" and d["input_spikes_ms"] == [5, 10, 15, 20, 25]
    assert len(d["output_spikes_ms"]) >= 1


def test_response_tof(capsys):
    # ToF 1000 us -> ISI 1 + ceil(1000 * 1000^2 / 5883^2) = 30 ms
    rc, out, _ = run(["snn", "response", "--tof-us", "1000", "--duration-ms", "100", "--json"], capsys)
    assert rc == 0 and json.loads(out)["input_spikes_ms"] == [30, 60, 90]


def test_response_text(capsys):
    rc, out, _ = run(["snn", "response", "--isi-ms", "10", "--duration-ms", "200"], capsys)
    assert rc == 0 and "output spikes" in out and "minimum firing potential" in out


def test_constants_json(capsys):
    rc, out, _ = run(["snn", "constants", "--json"], capsys)
    d = json.loads(out)
    assert rc == 0
    assert d["exp_TC_raw"] == 32442 and d["exp_TC"] == 32442 / 2**15
    assert d["decay_raw"] == 3516490311 and d["decay"] == 3516490311 / 2**32
    assert d["init_raw"] == 3892384920 and d["init"] == 3892384920 / 2**32
    assert d["R"] == 100.0 and d["increment_nA"] == 0.90625 and d["increment_raw"] == 29696


def test_constants_float_and_param(capsys):
    rc, out, _ = run(["snn", "constants", "--json", "--mode", "float64"], capsys)
    assert rc == 0 and f"{json.loads(out)['increment_nA']:.7f}" == "0.9063462"
    rc, out, _ = run(["snn", "constants", "--json", "--param", "tau_m=20"], capsys)
    assert rc == 0 and json.loads(out)["R"] == 20.0


@pytest.mark.parametrize("argv", [
    ["snn", "response", "--param", "bogus=1"],
    ["snn", "response", "--param", "tau_m=0"],
    ["snn", "response", "--param", "v_thresh"],
    ["snn", "response", "--train", "1,x,3"],
    ["snn", "response", "--train", "1.5"],
    ["snn", "response", "--isi-ms", "0"],
    ["snn", "constants", "--param", "cm=-1"],
    ["snn", "response", "--config", "/nonexistent.toml"],
])
def test_bad_input_exit_2(argv, capsys):
    rc, out, err = run(argv, capsys)
    assert rc == 2 and err.startswith("rtod snn: ")


def test_windows_json(capsys, tmp_path):
    png = tmp_path / "w.png"
    rc, out, _ = run(["snn", "windows", "--max-isi", "160", "--json", "--out", str(png)], capsys)
    d = json.loads(out)
    assert rc == 0 and d["largest_firing_isi_ms"] == 154 and d["prediction_mismatches"] == []
    assert png.stat().st_size > 1000
