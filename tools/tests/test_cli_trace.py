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
    from rtod_link.trace import read

    assert main(["trace", "convert", str(run_dir / "events.tsv"), str(tmp_path / "x.blf")]) == 0
    assert main(["trace", "convert", str(tmp_path / "x.blf"), str(tmp_path / "y.tsv")]) == 0
    a = read(run_dir / "events.tsv")
    b = read(tmp_path / "y.tsv")
    assert a == b   # nanoseconds survive BLF


@pytest.mark.parametrize("fmt", ["asc", "blf"])
def test_a_run_and_its_round_tripped_conversion_compare_equal(run_dir, tmp_path, capsys, fmt):
    conv = tmp_path / f"rt.{fmt}"
    assert main(["trace", "convert", str(run_dir / "events.tsv"), str(conv)]) == 0
    assert main(["trace", "convert", str(conv), str(tmp_path / "back.tsv")]) == 0
    assert (tmp_path / "back.tsv").read_bytes() == (run_dir / "events.tsv").read_bytes()
    capsys.readouterr()
    assert main(["trace", "compare", str(run_dir / "events.tsv"), str(conv)]) == 0
    assert "traces match (tolerance 0 us)" in capsys.readouterr().out


def test_two_different_runs_differ_exit_1_with_the_first_differences(run_dir, tmp_path, capsys):
    other = tmp_path / "other"
    assert main(["demo", "--duration", "8", "--seed", "99", "--json", "--out", str(other)]) == 0
    capsys.readouterr()
    assert main(["trace", "compare", str(run_dir / "events.tsv"), str(other / "events.tsv")]) == 1
    out = capsys.readouterr().out
    assert "traces differ:" in out and "first " in out
    assert main(["trace", "compare", str(run_dir / "events.tsv"), str(other / "events.tsv"), "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["verdict"] == "differ" and d["differences"] > 0
    first = d["first_differences"][0]
    assert first["t_ns"] == min(x["t_ns"] for x in d["first_differences"])


def test_tolerance_and_kinds(tmp_path, capsys):
    from rtod_link.trace import Kind, Trace

    Trace(records=[(1_000, Kind.SENSOR, b"\x01"), (5_000, Kind.MOTOR, b"\x00")]).write_tsv(tmp_path / "a.tsv")
    Trace(records=[(1_700, Kind.SENSOR, b"\x01"), (5_000, Kind.MOTOR, b"\x01")]).write_tsv(tmp_path / "b.tsv")
    a, b = str(tmp_path / "a.tsv"), str(tmp_path / "b.tsv")
    assert main(["trace", "compare", a, b, "--kinds", "SENSOR"]) == 1             # 0.7 us apart
    assert main(["trace", "compare", a, b, "--kinds", "SENSOR", "--tolerance-us", "0.7"]) == 0
    assert main(["trace", "compare", a, b, "--tolerance-us", "1"]) == 1           # MOTOR payload differs
    capsys.readouterr()
    for bad in ("-1", "nan", "inf"):
        with pytest.raises(SystemExit) as e:
            main(["trace", "compare", a, b, "--tolerance-us", bad])
        assert e.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--tolerance-us" in err[0]


def test_headers_carry_the_runs_date(run_dir):
    import datetime as dt

    year = str(dt.date.today().year)
    asc = (run_dir / "trace.asc").read_text().splitlines()[:6]
    assert any(line.startswith("Begin Triggerblock") and year in line for line in asc)
    assert not any("1970" in line for line in asc)
    vcd = (run_dir / "pins.vcd").read_text().splitlines()[0]
    assert vcd.startswith("$date") and year in vcd


def test_show_reads_a_vcd(run_dir, capsys):
    capsys.readouterr()
    assert main(["trace", "show", str(run_dir / "pins.vcd"), "--json", "--events", "3"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["signals"]) == {"trig", "echo", "spike_line", "m1_dir", "m2_dir"}
    assert d["signals"]["trig"] > 200 and d["signals"]["echo"] == d["signals"]["trig"]
    assert len(d["first"]) == 3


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

    from rtod_link.trace import Kind, read

    emu = read(run_dir / "events.tsv")
    host = read(run_dir / "host" / "host_events.tsv")
    from rtod_link.protocol import MsgType
    # the session's SESSION_STATE datagrams are the link's own, never HOST_RX
    up = sorted(struct.unpack_from("<H", d, 1)[0] for _, k, d in emu
                if k == Kind.UDP_UP and d[0] != MsgType.SESSION_STATE)
    rx = sorted(struct.unpack_from("<H", d, 1)[0] for _, k, d in host if k == Kind.HOST_RX)
    assert rx and rx == up[:len(rx)]
    assert len(set(rx)) == len(rx)


def test_convert_error_half_way_leaves_no_file(tmp_path, capsys):
    """A record BLF cannot hold (t_ns = 1e27) fails the conversion: rc 2, a
    message, and no header-only or partial output file."""
    fmt = "blf"
    src = tmp_path / "big.tsv"
    src.write_text("t_ns\tkind\tdata\n5\tWIFI\t01\n1000000000000000000000000000\tWIFI\t01\n")
    dst = tmp_path / f"out.{fmt}"
    rc = main(["trace", "convert", str(src), str(dst)])
    assert rc == 2 and "rtod trace:" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.tsv"]
