import pytest

from rtod_host.snn.network import DEFAULT_TOML, NetworkError, NetworkSpec, parse_param
from rtod_host.snn.registry import load_network


def test_default_file_matches_defaults():
    assert load_network() == NetworkSpec()
    assert DEFAULT_TOML.is_file()


def test_toml_and_overrides(tmp_path):
    p = tmp_path / "n.toml"
    p.write_text("weight_nA = 0.5\n[cell]\ntau_refrac = 2.0\ni_offset = 0.1\nv_reset = -70.0\n")
    s = load_network(p, {"v_thresh": -60.0})
    assert s.weight_nA == 0.5 and s.cell["tau_refrac"] == 2.0 and s.cell["v_thresh"] == -60.0
    assert s.cell["tau_m"] == 100.0


@pytest.mark.parametrize("text,msg", [
    ("bogus = 1\n", "unknown key"),
    ("[cell]\nfoo = 1\n", "unknown key cell.foo"),
    ("[cell]\ntau_m = 0\n", "tau_m must be > 0"),
    ("[cell]\ncm = -1\n", "cm must be > 0"),
    ("dt_ms = 0\n", "dt_ms must be > 0"),
    ("delay_ms = 1.5\n", "not a multiple"),
    ("[cell]\ntau_refrac = -1\n", "tau_refrac"),
    ("weight_nA = 10\n", "does not fit"),
    ("[cell]\nv_rest = 'x'\n", "expected a number"),
    ("this is not toml", "not valid TOML"),
])
def test_bad_files(tmp_path, text, msg):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(NetworkError, match=msg):
        load_network(p)


def test_overrides_errors():
    with pytest.raises(NetworkError, match="unknown network parameter"):
        NetworkSpec().with_overrides({"nope": 1})
    with pytest.raises(NetworkError):
        parse_param("v_thresh")
    assert parse_param("v_thresh=-60") == ("v_thresh", -60.0)


def test_pynn_valid_sets_accepted():
    NetworkSpec().with_overrides({"tau_refrac": 0.1, "i_offset": 0.5, "v_reset": -70.0, "v_thresh": -50.0,
                                  "tau_m": 20.0, "delay_ms": 3.0})
