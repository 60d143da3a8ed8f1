"""rtod_link.native, the native-module service below the emulator and the
host: which package each of the rig's modules belongs to, and the hooks a
failed build runs (rtod_emu.native's sketch list uses one). The stale
check and rebuilds on a copy of the tree: emu/tests/test_native_guard.py."""
from __future__ import annotations

import pytest

from rtod_link import native


def test_the_rig_modules_and_their_packages():
    assert native.package_of("pynn") == "rtod_host"      # the PyNN replica's tick is the host's
    assert native.package_of("kernel") == "rtod_emu"
    assert native.package_of("romeo_ble") == "rtod_emu"  # every firmware image is the emulator's
    assert native.module_kind("pynn") == native.module_kind("kernel") == "native module"
    assert native.module_kind("huzzah32") == "firmware image"
    with pytest.raises(native.NativeModuleMissing, match="not one of the rig's own modules"):
        native.load_rig_module("romeo_ble")


def test_a_failed_build_runs_the_failure_hooks_once_each(tmp_path, monkeypatch):
    seen = []

    def hook(bdir, target):
        seen.append((bdir, target))

    def fail(cmd, cwd, log, label):
        raise native.FirmwareBuildError(f"{label}: x.cpp:1:1: error: nope")

    monkeypatch.setattr(native, "_FAILURE_HOOKS", [])
    monkeypatch.setattr(native, "tool_problem", lambda: None)
    monkeypatch.setattr(native, "configure_build", lambda tree, bdir: None)
    monkeypatch.setattr(native, "run_build_step", fail)
    monkeypatch.delenv("RTOD_COVERAGE", raising=False)
    monkeypatch.delenv("RTOD_SANITIZE", raising=False)
    native.on_build_failure(hook)
    native.on_build_failure(hook)   # registered once
    with pytest.raises(native.FirmwareBuildError, match="error: nope"):
        native.rebuild("sketch_romeo_0123", tmp_path, ["a.ino"])
    assert seen == [(tmp_path / "build" / "native", "_sketch_romeo_0123")]


def test_the_emulator_part_registers_the_sketch_list_hook():
    from rtod_emu import native as emu_native

    assert emu_native.forget_sketch in native._FAILURE_HOOKS
