"""Typical Arduino examples build with `rtod sketch build` for the ROMEO and
run 10 simulated seconds without a firmware error (the representative set
of tools/rtod_tools/arduino_examples.py; the sweep over every example is
`python -m rtod_tools.arduino_examples --all`, README)."""
from __future__ import annotations

import pytest

from rtod_tools.arduino_examples import REPRESENTATIVE, all_examples, check_example, ide_examples_dir

FOUND = all_examples()


@pytest.mark.parametrize("name", REPRESENTATIVE)
def test_example_builds_and_runs_ten_seconds(name):
    if name not in FOUND:
        pytest.skip(f"the IDE examples are not unpacked (tools/setup.sh): {ide_examples_dir()}")
    r = check_example(FOUND[name], "romeo", 10.0, timeout_s=120.0)
    assert r["status"] == "ok", r["detail"]
