"""The rig's installed pytest plugin (tools/rtod_tools/pytest_plugin.py), used
the way another repository would use it: pytest run in a folder outside
this checkout, against the installed package."""
from __future__ import annotations

import importlib.metadata
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

OUTSIDE_TEST = '''
import pytest

def test_near_fires_far_is_silent(make_rig, rig_target):
    rig = make_rig("e1_threshold", synth={"mode": "fixed", "a": 1177})
    rig.run_for(3.0)
    assert len(rig.output_spikes_ms()) > 5
    m = rig.expect_frame("TOF", timeout_s=2.0)
    assert m.values[0] in (1177, 5883)

@pytest.mark.emu_only
def test_ground_truth(make_rig):
    rig = make_rig("e3_appear", duration_s=2.0)
    rig.run_for(2.0)
    assert rig.emu.summary()["pings"] > 20
'''


def pytest_run(args: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def test_the_plugin_is_registered_as_a_pytest11_entry_point():
    values = [e.value for e in importlib.metadata.entry_points(group="pytest11")]
    assert "rtod_tools.pytest_plugin" in values


@pytest.fixture
def outside(tmp_path):
    d = tmp_path / "firmware_repo_tests"
    d.mkdir()
    (d / "test_outside.py").write_text(OUTSIDE_TEST)
    return d


@pytest.mark.parametrize("target,expect", [("emu", "2 passed"),
                                           pytest.param("emu-rt", "1 passed, 1 skipped", marks=pytest.mark.realtime)])
def test_a_scenario_test_outside_the_repo_passes(outside, target, expect):
    r = pytest_run(["-q", "-rs", "--rig-target", target, str(outside)], cwd=outside)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert expect in r.stdout
    assert "fixture 'make_rig' not found" not in r.stdout
    assert "PytestUnknownMarkWarning" not in r.stdout


@pytest.mark.parametrize("args,msg", [
    (["--rig-robot", "garbage"], "--rig-robot: expected IP:PORT, got 'garbage'"),
    (["--rig-bind", "1.2.3.4:99999"], "--rig-bind"),
    (["--rig-target", "moon"], "invalid choice: 'moon'"),
    (["--rig-console", "/dev/ttyUSB0"], "--rig-console is for --rig-target bench"),
])
def test_bad_options_are_one_clear_usage_error(outside, args, msg):
    r = pytest_run(["-q", *args, str(outside)], cwd=outside)
    assert r.returncode == 4   # pytest's usage error
    assert msg in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.realtime
def test_bench_with_nothing_listening_fails_once_with_one_message():
    """`pytest hil_tests --rig-target bench --rig-robot 127.0.0.9:8888` and
    no robot: the preflight fails once for the session, no test times out."""
    t0 = time.monotonic()
    r = pytest_run(["-q", "hil_tests", "--rig-target", "bench", "--rig-robot", "127.0.0.9:8888",
                    "--rig-bind", "127.0.0.1:0"], cwd=REPO, timeout=120)
    wall = time.monotonic() - t0
    out = r.stdout + r.stderr
    print(f"bench preflight with nothing listening: rc {r.returncode}, {wall:.1f} s wall")
    assert r.returncode == 1
    assert out.count("rtod rig preflight: no answer from the robot at 127.0.0.9:8888") == 1
    assert " passed" not in out.split("!!!")[-1] or "0 passed" in out


def test_bench_refuses_overrides_it_cannot_honour(outside):
    (outside / "test_outside.py").write_text(
        "def test_x(make_rig):\n    make_rig('e4_arena', links={'udp': {'loss': 0.5}})\n")
    r = pytest_run(["-q", "--rig-target", "bench", "--rig-robot", "127.0.0.9:8888", "--rig-bind", "127.0.0.1:0",
                    str(outside)], cwd=outside)
    assert r.returncode == 1
    assert "the bench cannot honour overrides of links" in r.stdout


@pytest.mark.realtime
def test_emu_rt_logs_identity_and_junit_properties(tmp_path):
    """The bench code path (BenchRig: pyserial console, CMD_HELLO identity
    check against the tree, per-test logs) against `rtod emu`."""
    logdir, junit = tmp_path / "logs", tmp_path / "junit.xml"
    r = pytest_run(["-q", "hil_tests/test_loop_synthetic.py", "-k", "near_distance", "--rig-target", "emu-rt",
                    "--rig-logdir", str(logdir), f"--junitxml={junit}"], cwd=REPO)
    assert r.returncode == 0, r.stdout[-3000:]
    folders = [p for p in logdir.iterdir() if p.is_dir()]
    assert len(folders) == 1
    f = folders[0]
    console = (f / "huzzah32_console.log").read_text()
    frames = (f / "romeo_frames.log").read_text()
    dgrams = (f / "host_datagrams.log").read_text()
    assert "ev=ident fw=huzzah32" in console            # the bridge answered CMD_HELLO on its console
    assert "TLM_IDENT" in frames and "TOF" in frames
    assert "rx 127.0.0" in dgrams and "CMD_HELLO" in dgrams and "[accepted]" in dgrams
    props = {p.get("name"): p.get("value") for p in ET.parse(junit).iter("property")}
    assert props["rig_target"] == "emu-rt"
    assert props["romeo_image"] == "romeo_ble_test"
    assert len(props["romeo_firmware_id"]) == 8 and len(props["huzzah32_firmware_id"]) == 8


def test_a_relative_scenario_path_outside_the_repo_passes_from_any_folder(tmp_path):
    """An outside repository with its own scenario file beside its test:
    make_rig("box.toml") finds it from any working directory, with no
    PytestAssertRewriteWarning in the output; a missing file lists the
    paths tried."""
    tests = tmp_path / "robot_repo" / "tests"
    tests.mkdir(parents=True)
    (tests / "box.toml").write_text('name = "box"\nduration_s = 2.0\nseed = 1\nfirmware = "romeo_ble"\n'
                                    '[sensor]\nsource = "profile"\nprofile = [[0.0, 20.0]]\n')
    (tests / "test_box.py").write_text(
        "def test_box_is_seen(make_rig):\n"
        "    rig = make_rig('box.toml')\n"
        "    rig.wait_ready()\n"
        "    assert 1100 <= rig.tof_received()[0][1] <= 1250   # 20 cm\n")
    for cwd in (tests, tmp_path, Path("/")):
        r = pytest_run(["-q", str(tests)], cwd=cwd)
        assert r.returncode == 0, (cwd, r.stdout[-2000:], r.stderr[-1000:])
        assert "1 passed" in r.stdout
        assert "PytestAssertRewriteWarning" not in r.stdout + r.stderr
    (tests / "test_box.py").write_text(
        "def test_missing(make_rig):\n    make_rig('scenarios/none.toml')\n")
    r = pytest_run(["-q", str(tests)], cwd=tmp_path)
    assert r.returncode == 1
    assert (f"scenario file 'scenarios/none.toml' not found; tried: {tests / 'scenarios' / 'none.toml'}, "
            f"{tmp_path / 'scenarios' / 'none.toml'}") in r.stdout


def test_the_romeo_image_under_test_comes_from_the_command_line(outside):
    """--rig-romeo-image replaces every scenario's `firmware` on the emulator."""
    (outside / "test_outside.py").write_text(
        "def test_image(make_rig):\n"
        "    rig = make_rig('e3_appear', duration_s=2.0)\n"
        "    rig.wait_ready()\n"
        "    assert rig.identify()['romeo']['build'] == 'test'\n")
    r = pytest_run(["-q", str(outside)], cwd=outside)
    assert r.returncode == 1   # e3_appear runs the production image
    r = pytest_run(["-q", "--rig-romeo-image", "romeo_ble_test", str(outside)], cwd=outside)
    assert r.returncode == 0, r.stdout[-2000:]
    r = pytest_run(["-q", "--rig-romeo-image", "x.elf", str(outside)], cwd=outside)
    assert r.returncode == 4 and "a file to flash is for --rig-target bench" in r.stderr
