"""A scenario may name a sketch folder as the Romeo's firmware: a user's copy
of the Romeo sketch closes the loop exactly as the built-in image does."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rtod_tools.cosim import LockstepRig
from rtod_emu.scenario import Scenario, ScenarioError

ROMEO = Path(__file__).resolve().parents[2] / "firmware" / "romeo_ble"


def test_a_copy_of_the_romeo_sketch_runs_the_scenario_like_the_builtin_image(tmp_path):
    mine = tmp_path / "my_romeo"
    shutil.copytree(ROMEO, mine, ignore=shutil.ignore_patterns("README.md"))
    (mine / "romeo_ble.ino").rename(mine / "my_romeo.ino")
    base = Scenario.load("e4_arena")
    ref = LockstepRig(base.with_overrides(duration_s=10.0)).run()
    got = LockstepRig(base.with_overrides(duration_s=10.0, firmware=str(mine))).run()
    keys = ("tof_messages", "injected_spikes", "output_spikes", "turns", "collisions", "pings")
    assert {k: got[k] for k in keys} == {k: ref[k] for k in keys}
    assert got["firmware"] == str(mine) and ref["tof_messages"] > 0


def test_a_relative_sketch_folder_is_relative_to_the_scenario_file(tmp_path):
    (tmp_path / "fw" / "fw").mkdir(parents=True)
    (tmp_path / "fw" / "fw" / "fw.ino").write_text("void setup(){}\nvoid loop(){}\n")
    (tmp_path / "s.toml").write_text('name = "s"\nfirmware = "fw/fw"\n')
    assert Scenario.load(tmp_path / "s.toml").firmware == str((tmp_path / "fw" / "fw").resolve())
    with pytest.raises(ScenarioError, match="sketch folder"):
        Scenario.from_dict({"firmware": str(tmp_path / "nothing")})
