"""The main-job commands end to end: rtod demo, rtod threshold, rtod emu."""
from __future__ import annotations

import json

import pytest

from rtod_tools import emu_process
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


def test_demo_no_fast_forward_gives_the_same_run_and_says_so(tmp_path, capsys):
    """--json keeps the summary keys and adds fast_forward and passes_skipped;
    the run with fast-forward off is the same run, byte for byte."""
    keys = None
    runs = {}
    for flag in ([], ["--no-fast-forward"]):
        out = tmp_path / ("off" if flag else "on")
        assert main(["demo", "--duration", "6", "--json", "--out", str(out)] + flag) == 0
        s = json.loads(capsys.readouterr().out)
        runs["off" if flag else "on"] = s
        keys = keys or set(s)
        assert set(s) == keys
    on, off = runs["on"], runs["off"]
    assert on["fast_forward"] is True and off["fast_forward"] is False
    assert on["passes_skipped"] > 100_000 and off["passes_skipped"] == 0
    for k in ("tof_messages", "injected_spikes", "output_spikes", "spike_pulses", "turns", "pings", "final_pose"):
        assert on[k] == off[k], k
    assert (tmp_path / "on" / "events.tsv").read_bytes() == (tmp_path / "off" / "events.tsv").read_bytes()


def test_threshold_no_fast_forward_finds_the_same_bracket(capsys):
    args = ["threshold", "--lo", "38", "--hi", "40", "--resolution", "0.5", "--duration", "2", "--json"]
    assert main(args) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(args + ["--no-fast-forward"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert (a["fires_cm"], a["silent_cm"], a["tried"]) == (b["fires_cm"], b["silent_cm"], b["tried"])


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
    # no host, so no session: the bridge sends nothing (it counts what it could not send)
    assert s["udp_out"] == 0
    assert all(p.startswith("/dev/") for p in s["consoles"].values())


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.startswith("rtod (spiking-rtod-rig) ")


def _start_emu(tmp_path, *extra):
    return emu_process.start("e1_threshold", tmp_path / "ready.json", *extra)


def _stop_emu(p) -> dict:
    """SIGTERM to a `rtod emu` from _start_emu: it must end like Ctrl-C, rc 0
    and its JSON summary (killed if it does not)."""
    return emu_process.stop(p)


@pytest.mark.realtime
def test_rtod_emu_sigterm_ends_like_ctrl_c_with_its_summary(tmp_path):
    import time

    p, info = _start_emu(tmp_path)
    try:
        assert info["robot"][0] == "127.0.0.1" and info["robot"][1] > 0   # port 0: a free one, told back
        time.sleep(0.5)
    finally:
        s = _stop_emu(p)
    assert 0.3 < s["sim_time_s"] < 60


@pytest.mark.realtime
def test_rtod_console_decodes_the_emulated_romeo_uart(tmp_path):
    import subprocess
    import sys

    p, info = _start_emu(tmp_path)
    try:
        r = subprocess.run([sys.executable, "-m", "rtod_tools.cli", "console", info["consoles"]["romeo"],
                            "--duration", "1.0"], capture_output=True, text=True, timeout=30)
    finally:
        p.kill()
        p.communicate()
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()]
    assert lines and all(" TOF " in ln or "ROMEO_STATUS" in ln for ln in lines)
    assert " 5883" in r.stdout     # nobody sent the synthetic profile: the robot on the stand reads far
    assert "bad crc 0" in r.stderr


def test_rtod_console_unknown_port_is_a_clear_error(capsys):
    assert main(["console", "/dev/does-not-exist-rtod"]) == 2
    assert "cannot open /dev/does-not-exist-rtod" in capsys.readouterr().err


def test_rtod_emu_warns_once_when_pacing_slips():
    import time

    from rtod_emu.realtime import SLIP_WARN_NS, RealtimeRobot
    from rtod_emu.scenario import Scenario
    from rtod_tools.rig import free_udp_port

    rt = RealtimeRobot(Scenario.load("e3_appear"), bind=("127.0.0.1", free_udp_port()),
                       host_real=("127.0.0.1", 9), consoles=False)
    warned = []
    rt.on_slip = lambda t_ns, lag_ns: warned.append(lag_ns)
    try:
        start = time.perf_counter_ns() - 2 * SLIP_WARN_NS    # as if 60 ms late already
        for _ in range(5):
            rt._quantum(start)
    finally:
        rt.close()
    assert len(warned) == 1 and warned[0] > SLIP_WARN_NS
    assert rt.behind_quanta == 5


def test_firmware_check_names_the_mismatch_and_the_flash_command():
    from rtod_emu.scenario import Scenario
    from rtod_tools import rig as rigmod

    r = rigmod.EmuRig(Scenario.load("e1_threshold"))     # runs romeo_ble_test
    try:
        ident = r.identify()
        assert ident["romeo"]["build"] == "test" and ident["huzzah32"]["wifi_mode"] == "ap"
        assert rigmod.check_firmware(r, "romeo_ble_test", ident)["romeo"] == f"{ident['romeo']['firmware_id']:08x}"
        with pytest.raises(rigmod.RigError) as e:
            rigmod.check_firmware(r, "romeo_ble", ident)     # the tree's production image differs
        assert "rtod flash romeo --image romeo_ble" in str(e.value)
        assert "the huzzah32 runs" not in str(e.value)          # the bridge does match
    finally:
        r.close()


# a host as its own process: opens its session with the robot, sends N
# spikes, says so, then keeps the session alive (heartbeats) until killed
_HOST_SCRIPT = """
import sys, time
from rtod_host.link import RobotLink, UdpTransport
bind, robot, n = ("127.0.0.1", int(sys.argv[1])), ("127.0.0.1", int(sys.argv[2])), int(sys.argv[3])
link = RobotLink(UdpTransport(bind), robot)
t0, sent = time.monotonic(), 0
while True:
    t_ms = int((time.monotonic() - t0) * 1000)
    link.service(t_ms)
    link.poll()
    if link.session_open and sent < n:
        link.send_spike(t_ms)
        sent += 1
        if sent == n:
            print("sent", sent, flush=True)
    time.sleep(0.001)
"""


@pytest.mark.realtime
def test_a_killed_and_restarted_host_gets_its_first_spike_to_the_spike_line(tmp_path):
    """D1: a restarted host starts its datagram counter again. With sessions
    the bridge takes the new host's session and its first spike makes a
    pulse on the spike line (the emulator counts the pulses)."""
    import signal
    import subprocess
    import sys
    import time

    from rtod_host.link import RobotLink, UdpTransport
    from rtod_tools.rig import free_udp_port

    host_port = free_udp_port("127.0.0.1")
    p, info = _start_emu(tmp_path, "--host", f"127.0.0.1:{host_port}")
    robot_port = info["robot"][1]
    try:
        h1 = subprocess.Popen([sys.executable, "-c", _HOST_SCRIPT, str(host_port), str(robot_port), "3"],
                              stdout=subprocess.PIPE, text=True)
        try:
            assert h1.stdout.readline().split() == ["sent", "3"]
            time.sleep(0.3)
        finally:
            h1.send_signal(signal.SIGKILL)     # no goodbye: the bridge still has its session
            h1.wait(10)
        link = RobotLink(UdpTransport(("127.0.0.1", host_port)), ("127.0.0.1", robot_port))
        t0 = time.monotonic()
        first = None
        try:
            while time.monotonic() - t0 < 10:
                t_ms = int((time.monotonic() - t0) * 1000)
                link.service(t_ms)
                link.poll()
                if link.session_open and first is None:
                    first = t_ms
                    link.send_spike(t_ms)      # the new host's first spike
                if first is not None and t_ms > first + 300:
                    break
                time.sleep(0.001)
            c = link.counters()
        finally:
            link.close()
        assert first is not None, "the restarted host never got a session"
        assert c["tx_spikes"] == 1 and c["sessions_opened"] == 1
    finally:
        s = _stop_emu(p)
    assert s["spike_pulses"] == 3 + 1


def test_demo_e4_wifi_loss_stops_on_the_fail_safe_and_drives_on(tmp_path, capsys):
    """E4 with the WiFi down from 5 s to 20 s: no collision, the Romeo's
    fail-safe stops the motors within 1.1 s of the loss (no heartbeat for
    HOST_SILENCE_STOP_MS) and they run again once the link is back."""
    from rtod_link.trace import Kind, read

    assert main(["demo", "--scenario", "e4_wifi_loss", "--json", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    s = json.loads(out[out.index("{"):])
    assert s["collisions"] == 0 and s["failsafe_stops"] >= 1 and s["motor_stops"] == s["failsafe_stops"]
    motor = [(t, d[0]) for t, k, d in read(tmp_path / "events.tsv") if k == Kind.MOTOR]
    stops = [t for t, state in motor if state == 2]
    assert stops and 5.0e9 < stops[0] <= 6.1e9
    assert [t for t, state in motor if state != 2 and t > stops[0]][0] >= 20.0e9   # drives on after the link is back
