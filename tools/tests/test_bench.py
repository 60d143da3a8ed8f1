"""The bench made trustworthy (tools/rtod_tools/bench): the bench file, the
strategy's states, the reset path both firmwares honour, the firmware
under test on the command line, shards; checked against `rtod emu`, the
stand-in for a real robot, and on the lockstep emulator."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from rtod_tools.bench import benchfile
from rtod_tools.bench.benchfile import BenchEnv, BenchFileError
from rtod_tools.bench.reset import ResetError, link_reset, modem_line_reset
from rtod_tools.bench.strategy import BenchStrategy, StrategyError

REPO = Path(__file__).resolve().parents[2]


def pytest_run(args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


class RtodEmu:
    """`rtod emu` in the background on a free loopback pair (so it can run
    beside other tests under pytest-xdist)."""

    def __init__(self, tmp: Path, scenario: str, flash: bool = False):
        from rtod_tools.rig import _can_bind, free_udp_port

        self.host = ("127.0.0.1", free_udp_port("127.0.0.1"))
        robot_ip = "127.0.0.2" if _can_bind("127.0.0.2") else "127.0.0.1"
        ready = tmp / "ready.json"
        self.sock = str(tmp / "flash.sock") if flash else None
        cmd = [sys.executable, "-m", "rtod_tools.cli", "emu", "--scenario", scenario, "--bind", f"{robot_ip}:0",
               "--host", f"{self.host[0]}:{self.host[1]}", "--ready-file", str(ready), "--status-every", "0"]
        if flash:
            cmd += ["--flash-socket", self.sock]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        end = time.monotonic() + 60
        while not ready.is_file():
            assert self.proc.poll() is None, self.proc.stderr.read()
            assert time.monotonic() < end, "rtod emu not ready"
            time.sleep(0.05)
        self.info = json.loads(ready.read_text())
        self.robot = tuple(self.info["robot"])
        self.console = self.info["consoles"]["huzzah32"]

    def flags(self):
        return ["--rig-target", "bench", "--rig-robot", f"{self.robot[0]}:{self.robot[1]}",
                "--rig-bind", f"{self.host[0]}:{self.host[1]}", "--rig-console", self.console]

    def stop(self) -> dict:
        self.proc.send_signal(signal.SIGTERM)
        out, err = self.proc.communicate(timeout=20)
        return {"rc": self.proc.returncode, "out": out, "err": err}


# ---------------------------------------------------------------- the bench file
def test_the_shipped_example_bench_file_is_valid():
    env = benchfile.load(REPO / "examples" / "bench.toml")
    assert env.robot == ("192.168.4.1", 8888) and env.bind == ("0.0.0.0", 8889)
    assert env.consoles == {"huzzah32": ("/dev/ttyUSB0", 115200), "romeo": ("/dev/ttyACM0", 115200)}
    assert env.reset == "link" and env.power == "none"
    assert env.images == {"romeo": "romeo_ble_test", "huzzah32": "huzzah32"}
    assert env.flash_command_for("romeo", "romeo_ble_test") == \
        "rtod flash romeo --image romeo_ble_test --port /dev/ttyACM0"


@pytest.mark.parametrize("text, key", [
    ("[robot]\nadress = '1.2.3.4:5'\n", "'robot.adress'"),
    ("[consoles.huzzah32]\nport = 'x'\n", "'consoles'"),
    ("[console.huzzah32]\nport = 'x'\nbaudrate = 9600\n", "'console.huzzah32.baudrate'"),
    ("[reset]\nmethod = 'dtr'\n", "reset.method must be one of link, modem-lines, none"),
    ("[power]\nmethod = 'shell'\noff = 'x'\n", "power.method = \"shell\" needs power.on"),
    ("[robot]\naddress = 5\n", "robot.address must be a string"),
    ("[flash]\ncommand = 'flash {bord}'\n", "flash.command: unknown placeholder 'bord'"),
])
def test_a_bad_bench_file_is_one_error_naming_the_key(tmp_path, text, key):
    f = tmp_path / "bench.toml"
    f.write_text(text)
    with pytest.raises(BenchFileError) as e:
        benchfile.load(f)
    assert key in str(e.value) and str(f) in str(e.value)


def test_an_unknown_key_stops_pytest_with_one_usage_error(tmp_path):
    f = tmp_path / "bench.toml"
    f.write_text("[robot]\naddress = '127.0.0.9:8888'\n[reset]\nmethd = 'link'\n")
    r = pytest_run(["-q", "hil_tests/test_loop_synthetic.py", "--rig-target", "bench", "--rig-env", str(f)], REPO)
    assert r.returncode == pytest.ExitCode.USAGE_ERROR
    err = [ln for ln in r.stderr.splitlines() if "error" in ln.lower()]
    assert len(err) == 1 and "unknown key 'reset.methd'" in err[0], r.stderr


# ---------------------------------------------------------------- the reset path
def test_the_link_reset_brings_both_boards_back_to_their_boot_state():
    """Lockstep emulator: after a synthetic ramp with telemetry on, CMD_RESET
    gives a fresh TLM_HELLO, a ROMEO_STATUS of zeros, a new session; then the
    Romeo reads its sensor again (5883: nothing in front) and sends no
    telemetry, and the bridge's next BRIDGE_STATUS starts from zero. A
    Romeo that does not answer is one clear error."""
    from rtod_emu.scenario import Scenario
    from rtod_tools.rig import EmuRig

    r = EmuRig(Scenario.load("e1_threshold").with_overrides(synth={"mode": "sensor"}))
    r.wait_ready()
    r.telemetry(0x03)
    r.synth_triangle(60, 3000, 20)
    r.run_for(3.0)
    assert r.telemetry_records("TLM_SPIKE") and r.host_counters()["sessions_opened"] == 1
    t_hello = r.reset()
    assert r.origin_ms == t_hello and r.host_ms >= 0
    assert r.host_counters()["sessions_opened"] == 2
    assert any(line.startswith("EVENT") and "ev=reset" in line for line in r.console_lines)
    r.run_for(6.0)
    assert {v for _, v in r.tof_received()} == {5883}
    assert [n for _, n, _ in r.telemetry_records() if n.startswith("TLM_") and n != "TLM_HELLO"] == []
    st = [v for _, n, v in r.telemetry_records("ROMEO_STATUS")]
    assert st[0] == (0, 0, 0, 0, 0, 0)
    b = r._stack().link.last_bridge_status   # uart_bad, uart_lost, udp_bad, udp_lost, udp_rejected, ...
    assert b is not None and b[:4] == (0, 0, 0, 0) and b[4] <= 2   # the old session's heartbeats only


def test_a_reset_nobody_answers_is_one_clear_error():
    from rtod_emu.scenario import Scenario
    from rtod_tools.rig import EmuRig

    r = EmuRig(Scenario.load("e1_threshold").with_overrides(synth={"mode": "sensor"}))
    r.wait_ready()
    r._stack().link.robot = ("192.168.4.99", 8888)   # the robot's datagrams are now foreign: it cannot be heard
    with pytest.raises(ResetError, match="no TLM_HELLO from the Romeo within 0.5 s of CMD_RESET"):
        link_reset(r, timeout_s=0.5)


class FakeSerial:
    def __init__(self, log):
        self.log = log
        self._dtr = self._rts = None

    dtr = property(lambda s: s._dtr, lambda s, v: (s.log.append(("dtr", v)), setattr(s, "_dtr", v)))
    rts = property(lambda s: s._rts, lambda s, v: (s.log.append(("rts", v)), setattr(s, "_rts", v)))

    def close(self):
        self.log.append(("close",))


def test_modem_line_resets_are_the_auto_reset_sequences():
    romeo, esp = [], []
    modem_line_reset("/dev/ttyACM0", "romeo", serial_factory=lambda p, b: FakeSerial(romeo))
    modem_line_reset("/dev/ttyUSB0", "huzzah32", serial_factory=lambda p, b: FakeSerial(esp))
    assert romeo == [("dtr", False), ("dtr", True), ("dtr", False), ("close",)]   # an edge on DTR: RESET
    assert esp == [("dtr", False), ("rts", True), ("rts", False), ("close",)]     # EN low, IO0 high: app boot


def test_a_pty_has_no_modem_lines_and_the_error_says_so():
    import os
    import tty

    m, s = os.openpty()
    tty.setraw(s)
    try:
        with pytest.raises(ResetError, match="has none: use reset method \"link\""):
            modem_line_reset(os.ttyname(s), "romeo")
    finally:
        os.close(m)
        os.close(s)


def test_strategy_off_needs_a_power_method_and_shell_power_runs_its_commands(tmp_path):
    st = BenchStrategy(BenchEnv(source="b.toml"), open_rig=None, images={})
    with pytest.raises(StrategyError, match="needs a power method"):
        st.transition("off")
    ran = []
    env = BenchEnv(source="b.toml", power="shell", power_commands={"off": "relay 0", "on": "relay 1"},
                   power_settle_s=0)
    st = BenchStrategy(env, open_rig=None, images={},
                       run=lambda cmd, shell: (ran.append(cmd), SimpleNamespace(returncode=0))[1])
    st.transition("off")
    assert st.state == "off" and ran == ["relay 0"]
    with pytest.raises(StrategyError, match="unknown bench state 'of'"):
        st.transition("of")


# ------------------------------------------------ against one long-running rtod emu
@pytest.mark.realtime
def test_two_bench_sessions_against_one_emulator_both_pass_and_so_does_the_bench_file(tmp_path):
    """The acceptance run of issue 21: `pytest hil_tests/test_loop_synthetic.py
    --rig-target bench ...` twice against one `rtod emu --scenario
    e1_threshold`; both pass (every test starts from a reset robot). The
    second session names the same bench in a --rig-env file instead of
    options, and passes the same way."""
    emu = RtodEmu(tmp_path, "e1_threshold")
    try:
        runs = [pytest_run(["-q", "hil_tests/test_loop_synthetic.py", *emu.flags()], REPO)]
        env = tmp_path / "bench.toml"
        env.write_text(textwrap.dedent(f"""\
            [robot]
            address = "{emu.robot[0]}:{emu.robot[1]}"
            bind = "{emu.host[0]}:{emu.host[1]}"
            [console.huzzah32]
            port = "{emu.console}"
            baud = 115200
            [reset]
            method = "link"
            """))
        runs.append(pytest_run(["-q", "hil_tests/test_loop_synthetic.py", "--rig-target", "bench",
                                "--rig-env", str(env)], REPO))
    finally:
        emu.stop()
    for r in runs:
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-1500:]
        assert "4 passed" in r.stdout


FIVE_TESTS = "".join(f'''
def test_{i}(make_rig):
    rig = make_rig("e1_threshold", synth={{"mode": "sensor"}})
    rig.wait_ready()
    rig.synth_fixed(1177)
    rig.run_for(0.5)
    assert rig.expect_frame("TOF", timeout_s=2.0, where=lambda v: v[0] == 1177)
''' for i in range(5))


@pytest.mark.realtime
def test_an_identity_mismatch_stops_the_session_once_or_is_flashed(tmp_path):
    """`rtod emu` runs the production Romeo; five tests want the test build.
    Without --rig-flash-if-mismatch: one error naming the flash command, no
    test run; with it, the emulator is flashed (its image swapped) and all
    five pass."""
    scn = tmp_path / "prod.toml"
    scn.write_text('name = "prod"\nduration_s = 4.0\nseed = 1\nfirmware = "romeo_ble"\n'
                   '[sensor]\nsource = "none"\n[synth]\nmode = "sensor"\n')
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "test_five.py").write_text(FIVE_TESTS)
    emu = RtodEmu(tmp_path, str(scn), flash=True)
    try:
        env = tmp_path / "bench.toml"
        env.write_text(f'[flash]\ncommand = "{sys.executable} -m rtod_tools.cli flash {{board}} --image {{image}} '
                       f'--emu {emu.sock}"\n')
        stopped = pytest_run(["-q", str(suite), *emu.flags(), "--rig-env", str(env)], suite)
        flashed = pytest_run(["-q", str(suite), *emu.flags(), "--rig-env", str(env), "--rig-flash-if-mismatch"],
                             suite)
    finally:
        summary = emu.stop()
    out = stopped.stdout + stopped.stderr
    assert stopped.returncode == pytest.ExitCode.TESTS_FAILED
    assert out.count("firmware under test is not what the robot runs") == 1
    assert f"flash romeo --image romeo_ble_test --emu {emu.sock}" in out
    assert " failed" not in out and " passed" not in out
    assert flashed.returncode == 0, flashed.stdout[-3000:] + flashed.stderr[-1500:]
    assert "5 passed" in flashed.stdout
    assert "rtod rig: flashed because the firmware under test differed: $" in flashed.stdout
    assert summary["rc"] == 0


def test_shards_split_a_suite_deterministically(tmp_path):
    (tmp_path / "test_many.py").write_text("".join(f"def test_{i}():\n    pass\n" for i in range(12)))
    got = []
    for k in (1, 2, 3):
        r = pytest_run(["-q", "--collect-only", "--rig-shard", f"{k}/3", str(tmp_path)], tmp_path)
        ids = sorted(ln for ln in r.stdout.splitlines() if "::" in ln)
        again = pytest_run(["-q", "--collect-only", "--rig-shard", f"{k}/3", str(tmp_path)], tmp_path)
        assert ids == sorted(ln for ln in again.stdout.splitlines() if "::" in ln)
        got.append(set(ids))
    assert sum(len(s) for s in got) == 12 and len(set().union(*got)) == 12
    assert all(got)
    bad = pytest_run(["-q", "--rig-shard", "4/3", str(tmp_path)], tmp_path)
    assert bad.returncode == pytest.ExitCode.USAGE_ERROR and "--rig-shard must be K/N" in bad.stderr


@pytest.mark.avr
def test_the_avr_elf_on_simavr_honours_the_reset_too():
    """The image that gets flashed (the Romeo's AVR ELF, on simavr): the
    same fresh hello and zero status, and the sensor again after it."""
    from rtod_emu.scenario import Scenario
    from rtod_tools.rig import EmuRig

    r = EmuRig(Scenario.load("e1_threshold").with_overrides(synth={"mode": "sensor"}, romeo_core="simavr"))
    r.wait_ready()
    r.synth_fixed(1177)
    r.run_for(1.0)
    r.reset()
    r.run_for(0.5)
    hello = [(t, v) for t, n, v in r.telemetry_records() if n in ("TLM_HELLO", "ROMEO_STATUS")]
    from rtod_link.protocol import VERSION

    assert [v for _, v in hello[:2]] == [(1, VERSION), (0, 0, 0, 0, 0, 0)] and hello[0][0] == 0
    assert r.tof_received() and {v for _, v in r.tof_received()} == {5883}


def test_rig_options_override_the_bench_file(tmp_path):
    env = tmp_path / "bench.toml"
    env.write_text('[robot]\naddress = "10.0.0.1:7000"\nbind = "10.0.0.2:7001"\n[images]\nromeo = "romeo_ble"\n')
    r = pytest_run(["--collect-only", "--rig-target", "bench", "--rig-env", str(env),
                    "--rig-robot", "127.0.0.9:8888", "--rig-romeo-image", "romeo_ble_test",
                    str(tmp_path)], tmp_path)
    head = r.stdout + r.stderr
    assert "robot 127.0.0.9:8888" in head, head
    assert f"rtod rig bench: {env}, reset link, power none, initial state flashed, images romeo=romeo_ble_test" in head
