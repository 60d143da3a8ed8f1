"""`rtod flash` with a faked serial port list (no boards, no tools run)."""
from __future__ import annotations

import argparse
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

from rtod_tools import flash

REPO = Path(__file__).resolve().parents[2]


@dataclass
class FakePort:
    device: str
    vid: int | None
    pid: int | None
    description: str = ""


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="rtod")
    sub = parser.add_subparsers(dest="command")
    flash.register(sub)
    return parser.parse_args(argv)


@pytest.fixture
def ports(monkeypatch):
    found: list[FakePort] = []
    monkeypatch.setattr(flash.list_ports, "comports", lambda: list(found))
    monkeypatch.setenv("RTOD_REPO", str(REPO))
    # Everything is "installed", and nothing may really run.
    monkeypatch.setattr(flash.shutil, "which", lambda name: f"/usr/bin/{name}")

    def no_run(*a, **k):
        raise AssertionError(f"subprocess.run called in a test: {a}")

    monkeypatch.setattr(flash.subprocess, "run", no_run)
    return found


def run_cli(argv: list[str]) -> int:
    args = parse(argv)
    return args.func(args)


def test_no_port_is_a_clear_error(ports, capsys):
    ports.append(FakePort("/dev/ttyS0", None, None, "n/a"))
    assert run_cli(["flash", "huzzah32"]) == 2
    err = capsys.readouterr().err
    assert "no HUZZAH32 found" in err
    assert "10c4:ea60" in err
    assert "/dev/ttyS0" in err   # lists what was found
    assert "--port" in err


def test_no_romeo_is_a_clear_error(ports, capsys):
    assert run_cli(["flash", "romeo"]) == 2
    err = capsys.readouterr().err
    assert "no Romeo BLE found" in err
    assert "(none)" in err


@pytest.mark.parametrize("board", ["romeo", "huzzah32"])
def test_dry_run_without_a_board_prints_the_commands(ports, capsys, board):
    assert run_cli(["flash", board, "--dry-run"]) == 0
    cap = capsys.readouterr()
    assert "<PORT>" in cap.out and "(dry run)" in cap.out
    assert "--port" in cap.err


def test_cp2104_port_gives_the_huzzah32_commands(ports, capsys):
    ports.append(FakePort("/dev/ttyUSB3", 0x10C4, 0xEA60, "CP2104 USB to UART Bridge Controller"))
    assert run_cli(["flash", "huzzah32", "--dry-run"]) == 0
    out = capsys.readouterr().out
    fw = REPO / "firmware"
    assert (f"(dry run) arduino-cli compile --fqbn esp32:esp32:featheresp32 {fw / 'huzzah32'} "
            f"--library {fw / 'rtod_link'} --build-property compiler.cpp.extra_flags=-I") in out
    assert "huzzah32: firmware id " in out
    assert f"(dry run) arduino-cli upload -p /dev/ttyUSB3 --fqbn esp32:esp32:featheresp32 {fw / 'huzzah32'}" in out


def test_cp2104_is_not_taken_for_a_romeo(ports, capsys):
    ports.append(FakePort("/dev/ttyUSB3", 0x10C4, 0xEA60, "CP2104"))
    assert run_cli(["flash", "romeo"]) == 2
    assert "/dev/ttyUSB3" in capsys.readouterr().err


@pytest.mark.parametrize("vidpid", [(0x2341, 0x0043), (0x1A86, 0x7523), (0x0403, 0x6001)])
def test_romeo_dry_run_commands(ports, capsys, vidpid):
    ports.append(FakePort("/dev/ttyACM0", *vidpid))
    assert run_cli(["flash", "romeo", "--image", "romeo_ble_test", "--dry-run"]) == 0
    out = capsys.readouterr().out
    fw = REPO / "firmware"
    assert f"(dry run) make -C {fw} romeo_ble_test" in out
    hexfile = fw / "build" / "romeo_ble_test" / "romeo_ble_test.hex"
    assert (f"(dry run) avrdude -p atmega328p -c arduino -P /dev/ttyACM0 -b 115200 "
            f"-U flash:w:{hexfile}:i") in out


def test_explicit_port_skips_detection(ports, capsys, monkeypatch):
    monkeypatch.setattr(flash.list_ports, "comports", lambda: pytest.fail("must not scan"))
    assert run_cli(["flash", "romeo", "--port", "/dev/ttyXYZ", "--dry-run"]) == 0
    assert "-P /dev/ttyXYZ" in capsys.readouterr().out


def test_two_candidates_ask_for_port(ports, capsys):
    ports.append(FakePort("/dev/ttyUSB0", 0x10C4, 0xEA60))
    ports.append(FakePort("/dev/ttyUSB1", 0x10C4, 0xEA60))
    assert run_cli(["flash", "huzzah32", "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "several" in err and "/dev/ttyUSB0" in err and "/dev/ttyUSB1" in err


def test_missing_tool_is_a_clear_error(ports, capsys, monkeypatch):
    ports.append(FakePort("/dev/ttyUSB3", 0x10C4, 0xEA60))
    monkeypatch.setattr(flash.shutil, "which", lambda name: None)
    assert run_cli(["flash", "huzzah32"]) == 2
    assert "arduino-cli not found" in capsys.readouterr().err


def test_real_run_runs_the_printed_commands(ports, capsys, monkeypatch):
    ports.append(FakePort("/dev/ttyACM0", 0x2341, 0x0043))
    calls = []

    def fake_run(cmd, cwd=None):
        calls.append(cmd)
        return subprocess.CompletedProcess(cmd, 0)

    monkeypatch.setattr(flash.subprocess, "run", fake_run)
    monkeypatch.setattr(flash, "avr_firmware_id", lambda repo, image: 0x1234abcd)
    hexfile = REPO / "firmware" / "build" / "romeo_ble" / "romeo_ble.hex"
    monkeypatch.setattr(Path, "is_file", lambda self: True if self == hexfile else Path.exists(self))
    assert run_cli(["flash", "romeo"]) == 0
    assert calls[0] == ["make", "-C", str(REPO / "firmware"), "romeo_ble"]
    assert calls[1][:2] == ["avrdude", "-p"]
    assert calls[1][-1] == f"flash:w:{hexfile}:i"
    out = capsys.readouterr().out
    assert "$ make -C" in out and "$ avrdude" in out
    assert "firmware id 1234abcd" in out


def test_build_failure_stops_before_flashing(ports, monkeypatch):
    ports.append(FakePort("/dev/ttyACM0", 0x2341, 0x0043))
    calls = []
    monkeypatch.setattr(flash.subprocess, "run",
                        lambda cmd, cwd=None: calls.append(cmd) or subprocess.CompletedProcess(cmd, 7))
    assert run_cli(["flash", "romeo"]) == 7
    assert len(calls) == 1
