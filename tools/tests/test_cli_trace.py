"""`rtod trace`: show, convert, compare; the host's own trace lines up with
the emulator's view of the same run."""
from __future__ import annotations

import json

import pytest

from rtod_tools.cli import main


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--duration", "8", "--json", "--out", str(out)]) == 0
    return out


def test_show_counts_and_decodes(run_dir, capsys):
    capsys.readouterr()
    assert main(["trace", "show", str(run_dir / "trace.asc"), "--json", "--events", "5"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["counts"]["SENSOR"] >= 100          # ~16 pings per second
    assert d["first"][0][1] == "WIFI" and d["first"][0][2] == "link up"


def test_convert_roundtrip_tsv_asc_blf(run_dir, tmp_path):
    from rtod_host.trace import read

    assert main(["trace", "convert", str(run_dir / "events.tsv"), str(tmp_path / "x.blf")]) == 0
    assert main(["trace", "convert", str(tmp_path / "x.blf"), str(tmp_path / "y.tsv")]) == 0
    a = read(run_dir / "events.tsv")
    b = read(tmp_path / "y.tsv")
    assert [(k, d) for _, k, d in a] == [(k, d) for _, k, d in b]
    assert max(abs(x[0] - y[0]) for x, y in zip(a, b)) < 2_000   # BLF keeps ~us timestamps


def test_host_trace_matches_the_emulator_view(run_dir, capsys):
    """`rtod host --out` writes the host's own trace; on the emulator the
    same host records are in the full trace, event for event."""
    capsys.readouterr()
    assert main(["trace", "compare", str(run_dir / "events.tsv"), str(run_dir / "host" / "host_events.tsv"),
                 "--kind", "HOST_RX", "--kind", "HOST_INJECT", "--kind", "HOST_SPIKE", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["kinds"]
    assert set(rows) == {"HOST_RX", "HOST_INJECT", "HOST_SPIKE"}
    for name, r in rows.items():
        assert r["a"]["count"] == r["b"]["count"] > 0, name
        assert r["max_offset_ms"] == 0.0


def test_bad_inputs_are_clear_errors(tmp_path, capsys):
    assert main(["trace", "show", str(tmp_path / "missing.asc")]) == 2
    assert "no trace file" in capsys.readouterr().err
    bad = tmp_path / "bad.tsv"
    bad.write_text("t_ns\tkind\tdata\n12\tNOT_A_KIND\t00\n")
    assert main(["trace", "show", str(bad)]) == 2
    assert "bad record" in capsys.readouterr().err
    (tmp_path / "ok.tsv").write_text("t_ns\tkind\tdata\n")
    assert main(["trace", "show", str(tmp_path / "ok.tsv"), "--kind", "NOPE"]) == 2
    assert "unknown kind" in capsys.readouterr().err


def test_host_rx_records_carry_the_robot_sequence_numbers(run_dir):
    """HOST_RX has the bridge's UDP seq of each accepted message, the same
    numbers the emulator saw leave the robot (UDP_UP)."""
    import struct

    from rtod_host.trace import Kind, read

    emu = read(run_dir / "events.tsv")
    host = read(run_dir / "host" / "host_events.tsv")
    up = sorted(struct.unpack_from("<H", d, 1)[0] for _, k, d in emu if k == Kind.UDP_UP)
    rx = sorted(struct.unpack_from("<H", d, 1)[0] for _, k, d in host if k == Kind.HOST_RX)
    assert rx and rx == up[:len(rx)]
    assert len(set(rx)) == len(rx)
