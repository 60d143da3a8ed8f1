"""Real-time mode as on the bench: `rtod emu` and `rtod host` as two
processes over loopback UDP; spikes flow both ways."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from rtod_tools.rig import free_udp_port

pytestmark = pytest.mark.realtime


def test_rtod_emu_and_rtod_host_as_two_processes(rig_fast_forward):
    robot_ip = "127.0.0.2"
    try:
        robot_port = free_udp_port(robot_ip)
    except OSError:
        robot_ip, robot_port = "127.0.0.1", free_udp_port("127.0.0.1")
    host_port = free_udp_port("127.0.0.1")
    rtod = [sys.executable, "-m", "rtod_tools.cli"]
    emu = subprocess.Popen(rtod + ["emu", "--scenario", "e1_threshold", "--firmware", "romeo_ble_test",
                                   "--bind", f"{robot_ip}:{robot_port}", "--host", f"127.0.0.1:{host_port}",
                                   "--duration", "9", "--json"] + ([] if rig_fast_forward else ["--no-fast-forward"]),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        host = subprocess.run(rtod + ["host", "--robot", f"{robot_ip}:{robot_port}",
                                      "--bind", f"127.0.0.1:{host_port}", "--duration", "6",
                                      "--synth-tof", "1177", "--telemetry", "1", "--json"],
                              capture_output=True, text=True, timeout=60)
        emu_out, emu_err = emu.communicate(timeout=60)
    finally:
        if emu.poll() is None:
            emu.kill()
    assert host.returncode == 0, host.stderr
    assert emu.returncode == 0, emu_err
    h = json.loads(host.stdout)["stack"]
    e = json.loads(emu_out)
    assert h["tof_received"] > 5                 # robot -> host
    assert h["output_spikes"] > 10               # the SNN fired on 20 cm
    assert e["spike_pulses"] > 10                # host -> robot: pulses on the spike line
    assert e["udp_in"] > 10 and e["udp_out"] > 5
    assert e["consoles"]["huzzah32"].startswith("/dev/")


def test_emulated_consoles_are_serial_ports_pyserial_can_open(rig_fast_forward):
    """The HUZZAH32's USB console of a real-time robot, read with pyserial as
    a bench test reads the real board's CP2104 port."""
    import serial

    from rtod_emu.realtime import RealtimeRobot
    from rtod_emu.scenario import Scenario

    rt = RealtimeRobot(Scenario.load("e3_appear").with_overrides(fast_forward=rig_fast_forward), bind=("127.0.0.1", free_udp_port("127.0.0.1")),
                       host_real=("127.0.0.1", free_udp_port("127.0.0.1")))
    try:
        path = rt.summary()["consoles"]["huzzah32"]
        with serial.Serial(path, 115200, timeout=0.2) as port:
            rt.run(0.5)
            text = port.read(4096).decode(errors="replace")
    finally:
        rt.close()
    assert "BOOT" in text and "fw=huzzah32" in text
    assert "ev=wifi_up" in text


def test_bench_target_code_against_an_emulated_robot(rig_fast_forward):
    """The bench target (BenchRig: host in real time + the HUZZAH32's USB
    console read with pyserial) driven against `rtod emu`, whose console is a
    pty: the same code a bench run uses, with an emulated peer."""
    import re
    import select
    import time

    from rtod_tools.rig import BenchRig

    robot_port = free_udp_port("127.0.0.1")
    host_port = free_udp_port("127.0.0.1")
    emu = subprocess.Popen([sys.executable, "-m", "rtod_tools.cli", "emu", "--scenario", "e1_threshold",
                            "--firmware", "romeo_ble_test", "--bind", f"127.0.0.1:{robot_port}",
                            "--host", f"127.0.0.1:{host_port}", "--duration", "14"]
                           + ([] if rig_fast_forward else ["--no-fast-forward"]),
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    rig = None
    try:
        console = None
        deadline = time.monotonic() + 30
        while console is None and time.monotonic() < deadline:
            r, _, _ = select.select([emu.stderr], [], [], 1.0)
            if r:
                m = re.search(r"huzzah32 serial port (\S+)", emu.stderr.readline())
                if m:
                    console = m.group(1)
        assert console, "rtod emu printed its console pty"
        rig = BenchRig(robot=("127.0.0.1", robot_port), bind=("127.0.0.1", host_port), console_port=console)
        rig.wait_ready()
        rig.synth_fixed(1177)
        rig.run_for(6.0)            # > one 5 s status period of the bridge
        assert len(rig.output_spikes_ms()) > 10
        assert any(line.startswith("STATUS") for line in rig.console_lines), rig.console_lines[-5:]
    finally:
        if rig is not None:
            rig.close()
        emu.terminate()
        emu.wait(timeout=10)
