"""Recordings of a run (tools/rtod_tools/view, docs/view.md): read back with
rerun's dataframe API they hold what the run's summary says; a bad
recording is one line and exit 2."""
from __future__ import annotations

import io
import json
import math
import urllib.request

import numpy as np
import pytest

pytest.importorskip("rerun", reason="rerun-sdk (the view extra) is not installed")

from rtod_tools.cli import main  # noqa: E402
from rtod_tools.view import cli as view_cli  # noqa: E402
from rtod_tools.view.read import column, load  # noqa: E402
from rtod_tools.view.record import ARENA_RGB, path_headings  # noqa: E402

# long enough for the E4 robot to meet a wall and turn (its first turn is at ~7.5 s)
DEMO = ["demo", "--duration", "20"]


@pytest.fixture(scope="module")
def demo_rrd(tmp_path_factory):
    import contextlib
    import io

    out = tmp_path_factory.mktemp("rrd")
    rrd = out / "x.rrd"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main([*DEMO, "--rrd", str(rrd), "--json"]) == 0
    return rrd, json.loads(buf.getvalue())


def test_demo_rrd_holds_the_runs_spikes_turns_and_final_pose(demo_rrd):
    rrd, s = demo_rrd
    assert rrd.is_file() and s["files"]["recording"] == str(rrd)
    store = load(rrd)
    t, v = column(store, "spikes/output", "Scalars:scalars")
    assert s["output_spikes"] > 0 and len(t) == s["output_spikes"]      # one event per spike
    t, v = column(store, "spikes/input", "Scalars:scalars")
    assert len(t) == s["injected_spikes"]
    t, states = column(store, "motors/state", "StateChange:state")
    assert s["turns"] >= 1 and sum(1 for x in states if x == ["turn_right"]) == s["turns"]
    t, pos = column(store, "world/robot", "Points2D:positions")
    assert t[-1] == int(round(s["sim_time_s"] * 1e9))                  # the last pose is at the run's end
    x, y = pos[-1][0]
    fx, fy, fh = s["final_pose"]
    assert math.hypot(x - fx, y - fy) < 1e-3
    _, head = column(store, "world/robot/heading_rad", "Scalars:scalars")
    assert abs(math.remainder(head[-1][0] - fh, 2 * math.pi)) < 1e-3
    _, tof = column(store, "tof/sent_us", "Scalars:scalars")
    assert len(tof) == s["tof_messages"]
    _, echo = column(store, "tof/echo_us", "Scalars:scalars")
    assert len(echo) == s["pings"]
    _, con = column(store, "console/huzzah32", "TextLog:text")
    assert con[0][0].startswith("BOOT t=0 fw=huzzah32")                 # the HUZZAH32's console, line by line
    for link, n in s["losses"].items():
        _, v = column(store, f"links/{link}/losses", "Scalars:scalars")
        assert v[-1] == [float(n)]


def test_the_path_and_neuron_are_on_the_runs_timeline(demo_rrd):
    rrd, s = demo_rrd
    store = load(rrd)
    t, v = column(store, "neuron/v", "Scalars:scalars")
    assert len(t) == int(s["sim_time_s"] * 1000)                      # one value per host tick (ms)
    assert np.all(np.diff(t) == 1_000_000)
    t, _ = column(store, "world/robot", "Points2D:positions")
    assert np.all(np.diff(t) == 20_000_000)                            # the path's 20 ms samples


def test_headings_follow_the_direction_of_travel_and_bridge_a_turn_in_place():
    # east 3 steps, turn in place (2 samples at the same point), then north
    xy = np.array([[0, 0], [0.01, 0], [0.02, 0], [0.03, 0], [0.03, 0], [0.03, 0], [0.03, 0.01], [0.03, 0.02]])
    h = path_headings(xy, start=0.0, end=math.pi / 2)
    assert np.allclose(h[:4], 0.0) and np.allclose(h[6:], math.pi / 2)
    assert 0.0 < h[4] < h[5] < math.pi / 2                             # interpolated through the turn


def test_demo_out_writes_run_rrd_that_view_check_opens(tmp_path, capsys):
    assert main(["demo", "--scenario", "e1_threshold", "--duration", "1", "--out", str(tmp_path), "--json"]) == 0
    capsys.readouterr()
    assert (tmp_path / "run.rrd").is_file()
    assert main(["view", "--check", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "/tof/echo_us:Scalars:scalars:" in out


@pytest.mark.parametrize("case", ["missing", "garbage", "empty", "cut_short", "folder_without_run_rrd"])
def test_view_of_a_bad_recording_is_one_line_and_exit_2(demo_rrd, tmp_path, capsys, case):
    rrd, _ = demo_rrd
    p = tmp_path / "bad.rrd"
    if case == "garbage":
        p.write_text("not a recording\n")
    elif case == "empty":
        p.write_bytes(b"")
    elif case == "cut_short":
        p.write_bytes(rrd.read_bytes()[: rrd.stat().st_size // 2])
    elif case == "folder_without_run_rrd":
        p = tmp_path
    rc = main(["view", str(p)])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("rtod view: "), err


def test_demo_rrd_into_a_missing_folder_fails_before_the_run(tmp_path, capsys):
    rc = main(["demo", "--rrd", str(tmp_path / "no" / "x.rrd"), "--json"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "no folder" in err


def test_web_viewer_answers_on_loopback(demo_rrd):
    rrd, _ = demo_rrd
    proc, url = view_cli.serve_web(rrd)
    try:
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url, timeout=5) as r:
            assert r.status == 200 and b"<html" in r.read(4096).lower()
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_replay_rrd_marks_the_first_divergence_at_its_instant(tmp_path, capsys):
    a, b = tmp_path / "a.rtodrec", tmp_path / "b.rtodrec"
    for rec, seed in ((a, "4"), (b, "5")):   # two seeds: a divergent pair
        assert main(["record", "--target", "emu", "--scenario", "e4_arena", "--duration", "3", "--seed", seed,
                     "--out", str(rec), "--json"]) == 0
    capsys.readouterr()
    rrd = tmp_path / "d.rrd"
    assert main(["replay", str(a), "--against", str(b), "--rrd", str(rrd), "--json"]) == 1
    s = json.loads(capsys.readouterr().out)
    first = s["comparison"]["first_divergence"]
    t, text = column(load(rrd), "replay/divergence", "TextLog:text")
    assert list(t) == [first["t_ns"]]                                  # one event, at the divergence
    assert s["comparison"]["first_divergence_text"] in text[0][0]
    side = lambda v: f"{v[0] / 1e9:.9f} s {v[1]}"   # noqa: E731
    assert f"recorded: {side(first['a'])}" in text[0][0] and f"replayed: {side(first['b'])}" in text[0][0]
    _, echo = column(load(rrd), "tof/echo_us", "Scalars:scalars")
    assert len(echo) == s["echo_replay"]["pings"]


def test_record_rrd_writes_the_recorded_run(tmp_path, capsys):
    rrd = tmp_path / "r.rrd"
    assert main(["record", "--target", "emu", "--scenario", "e4_arena", "--duration", "2", "--out",
                 str(tmp_path / "r.rtodrec"), "--rrd", str(rrd), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["recording"] == str(rrd)
    _, echo = column(load(rrd), "tof/echo_us", "Scalars:scalars")
    assert len(echo) == s["pings"]
    assert main(["record", "--target", "emu-rt", "--out", str(tmp_path / "x.rtodrec"), "--rrd", str(rrd)]) == 2
    assert "--rrd is for --target emu" in capsys.readouterr().err


@pytest.mark.realtime
def test_emu_live_web_view_answers_while_the_host_runs_against_it(tmp_path):
    """`rtod emu --view --web` with `rtod host` against it: the printed URL
    answers on loopback during the run, and both runs end normally."""
    import re
    import subprocess
    import sys
    import time

    from rtod_tools.rig import free_udp_port

    robot = ("127.0.0.1", free_udp_port("127.0.0.1"))
    host = ("127.0.0.1", free_udp_port("127.0.0.1"))
    rtod = [sys.executable, "-m", "rtod_tools.cli"]
    emu = subprocess.Popen([*rtod, "emu", "--no-consoles", "--view", "--web", "--duration", "8", "--json",
                            "--bind", f"{robot[0]}:{robot[1]}", "--host", f"{host[0]}:{host[1]}"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = emu.stderr.readline()
        m = re.search(r"live view at (http://127\.0\.0\.1:\d+/\S*)", line)
        assert m, line
        h = subprocess.Popen([*rtod, "host", "--robot", f"{robot[0]}:{robot[1]}", "--bind", f"{host[0]}:{host[1]}",
                              "--duration", "4", "--status-every", "0", "--json"],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        time.sleep(1.0)
        assert h.poll() is None and emu.poll() is None            # both still running
        with urllib.request.urlopen(m.group(1), timeout=5) as r:
            assert r.status == 200
        out, _ = h.communicate(timeout=60)
        assert h.returncode == 0 and json.loads(out)["run"]["ticks"] == 4000
        out, _ = emu.communicate(timeout=60)
        assert emu.returncode == 0 and json.loads(out)["udp_in"] > 0
    finally:
        for p in (emu,):
            if p.poll() is None:
                p.terminate()
                p.wait(timeout=10)


def test_view_flags_are_checked(capsys, monkeypatch):
    assert main(["emu", "--web", "--duration", "1"]) == 2
    assert "--web goes with --view" in capsys.readouterr().err
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["emu", "--view", "--duration", "1"]) == 2            # before the robot binds its socket
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "use --view --web" in err
    assert main(["host", "--view", "--duration", "1", "--bind", "127.0.0.1:0"]) == 2
    assert "use --view --web" in capsys.readouterr().err


def test_web_viewer_draws_the_recording_in_headless_chromium(demo_rrd, tmp_path):
    """The web viewer served on loopback, Debian's chromium headless (no
    GPU: WebGL on its software rasterizer) takes a screenshot once the
    recording has streamed in; it is not blank (no colour covers 90 % of
    it). Skipped, with why, where chromium is missing or cannot render it."""
    from rtod_tools.view import browser

    if browser.chromium() is None:
        pytest.skip("chromium is not installed (tools/setup.sh installs Debian's chromium)")
    rrd, _ = demo_rrd
    proc, url = view_cli.serve_web(rrd)
    png = tmp_path / "viewer.png"
    def shows_arena(data: bytes) -> bool:   # the recording itself, not the welcome page: the walls' colour
        from PIL import Image

        px = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=np.int32)
        return int((np.abs(px - np.array(ARENA_RGB)).sum(axis=2) < 30).sum()) > 1000

    try:
        share = browser.screenshot(url, png, timeout_s=120, ready=shows_arena)
    except browser.BrowserError as e:
        pytest.skip(f"the web viewer could not be rendered here: {e}")
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert share < browser.DRAWN_MAX_SHARE
    from PIL import Image

    im = Image.open(png)
    assert im.size == (1400, 900)
    assert len(im.convert("RGB").getcolors(maxcolors=1 << 20)) > 50   # drawn content, not one flat page
    assert shows_arena(png.read_bytes()), "the viewer drew, but not the recording (its arena) within 120 s"


def test_without_rerun_the_demo_writes_its_other_files_and_says_so(tmp_path, capsys, monkeypatch):
    from rtod_tools.view import record

    monkeypatch.setattr(record, "available", lambda: False)
    assert main(["demo", "--scenario", "e1_threshold", "--duration", "1", "--out", str(tmp_path), "--json"]) == 0
    err = capsys.readouterr().err
    assert "run.rrd not written: rerun-sdk is not installed" in err
    assert (tmp_path / "summary.json").is_file() and not (tmp_path / "run.rrd").exists()
    assert main(["demo", "--duration", "1", "--rrd", str(tmp_path / "x.rrd")]) == 2
    assert "--rrd needs rerun-sdk" in capsys.readouterr().err


def test_sweep_view_reruns_one_point_as_the_sweep_ran_it(tmp_path, capsys):
    pytest.importorskip("dask.distributed", reason="the sweep extra is not installed")
    import pyarrow.parquet as pq

    out = tmp_path / "sw"
    assert main(["sweep", "e3_quick", "--out", str(out), "--workers", "1", "--sample", "2", "--duration", "3",
                 "--json"]) == 0
    capsys.readouterr()
    row = pq.read_table(out / "results.parquet").to_pylist()[0]
    rrd = tmp_path / "p.rrd"
    assert main(["sweep", "view", str(out), "--point", row["point_id"], "--rrd", str(rrd), "--check"]) == 0
    assert f"turns {row['turns']}," in capsys.readouterr().out          # the same run as the sweep's row
    store = load(rrd)
    t, v = column(store, "spikes/output", "Scalars:scalars")
    assert len(t) == row["output_spikes"]
    _, states = column(store, "motors/state", "StateChange:state")
    assert sum(1 for x in states if x == ["turn_right"]) == row["turns"]
    assert main(["sweep", "view", str(out), "--point", "nope", "--check"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "no point 'nope'" in err


def test_threshold_rrd_records_the_run_at_the_threshold(tmp_path, capsys):
    rrd = tmp_path / "t.rrd"
    assert main(["threshold", "--resolution", "5", "--duration", "3", "--rrd", str(rrd), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    (at,) = [t for t in r["tried"] if t["cm"] == r["fires_cm"]][:1]
    t, _ = column(load(rrd), "spikes/output", "Scalars:scalars")
    assert r["recording"] == str(rrd) and len(t) == at["output_spikes"] > 0
    _, sent = column(load(rrd), "tof/sent_us", "Scalars:scalars")
    vals = [v[0] for v in sent]
    assert max(set(vals), key=vals.count) == float(r["fires_tof_us"])   # mostly the synthetic ToF of that distance
