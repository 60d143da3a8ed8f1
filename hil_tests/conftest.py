"""Scenario tests on one rig surface (tools/rtod_tools/rig.py).

    pytest hil_tests                      # --target emu (default): lockstep emulator
    pytest hil_tests --target emu-rt      # emulated robot in real time over loopback
    pytest hil_tests --target bench --robot 192.168.4.1:8888 --bind 0.0.0.0:8889 \
        [--huzzah-console /dev/ttyUSB0]   # real boards, test-build firmware

Tests marked `emu_only` need the emulator's ground truth (pins, arena,
traces) and are skipped on the other targets.
"""
from __future__ import annotations

import pytest


def pytest_addoption(parser):
    g = parser.getgroup("rtod rig")
    g.addoption("--target", default="emu", choices=("emu", "emu-rt", "bench"), help="rig target")
    g.addoption("--robot", default="192.168.4.1:8888", help="bench: robot (HUZZAH32) IP:PORT")
    g.addoption("--bind", default="0.0.0.0:8889", help="bench: host listen IP:PORT")
    g.addoption("--huzzah-console", default=None, help="bench: HUZZAH32 USB console serial port")


def pytest_configure(config):
    config.addinivalue_line("markers", "emu_only: needs the lockstep emulator's ground truth")


def pytest_collection_modifyitems(config, items):
    target = config.getoption("--target")
    if target == "emu":
        return
    skip = pytest.mark.skip(reason=f"emu_only test (target is {target})")
    for item in items:
        if "emu_only" in item.keywords:
            item.add_marker(skip)


def _addr(s: str) -> tuple[str, int]:
    ip, _, port = s.rpartition(":")
    return ip, int(port)


@pytest.fixture
def target(request) -> str:
    return request.config.getoption("--target")


@pytest.fixture
def make_rig(request):
    """make_rig(scenario_name, **overrides) -> a Rig on the selected target.
    On emu the scenario (with overrides) defines the whole world; on emu-rt
    the scenario file runs in `rtod emu`; on bench the scenario only names the
    firmware the robot must be running (test build for synthetic ToF)."""
    from rtod_emu.scenario import Scenario
    from rtod_tools import rig as rigmod

    target = request.config.getoption("--target")
    made = []

    def factory(name: str, **over):
        scn = Scenario.load(name)
        if over:
            scn = scn.with_overrides(**over)
        if target == "emu":
            r = rigmod.EmuRig(scn)
        elif target == "emu-rt":
            r = rigmod.EmuRtRig(name, firmware=scn.firmware, duration_s=scn.duration_s + 30)
        else:
            r = rigmod.BenchRig(_addr(request.config.getoption("--robot")),
                                _addr(request.config.getoption("--bind")),
                                console_port=request.config.getoption("--huzzah-console"))
        made.append(r)
        return r

    yield factory
    for r in made:
        r.close()
