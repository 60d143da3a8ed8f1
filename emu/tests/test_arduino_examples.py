"""Typical Arduino examples build with `rtod sketch build` for the ROMEO and
run 10 simulated seconds without a firmware error (the representative set
of tools/rtod_tools/arduino_examples.py; the sweep over every example is
`python -m rtod_tools.arduino_examples --all`, README)."""
from __future__ import annotations

import pytest

from rtod_tools.arduino_examples import LIBRARY_GROUPS, REPRESENTATIVE, all_examples, check_example, ide_examples_dir

FOUND = all_examples()


def test_every_group_is_represented():
    groups = {n.split("/")[0] for n in REPRESENTATIVE}
    for g in ("01.Basics", "02.Digital", "03.Analog", "04.Communication", "05.Control", "06.Sensors",
              "08.Strings", "10.StarterKit_BasicKit", *LIBRARY_GROUPS):
        assert g in groups, g


@pytest.mark.parametrize("name", REPRESENTATIVE)
def test_example_builds_and_runs_ten_seconds(name):
    if name not in FOUND:
        # the libraries' examples ship with arduino-core-avr, which the build
        # needs: missing is an error; the IDE's are unpacked by tools/setup.sh
        # from Debian's `arduino` package, which a machine may not reach
        assert name.split("/")[0] not in LIBRARY_GROUPS, f"{name}: not in the installed arduino-core-avr"
        assert ide_examples_dir() is None, f"{name}: not among the IDE examples at {ide_examples_dir()}"
        pytest.skip("the IDE examples are not unpacked: Debian's `arduino` package could not be "
                    "downloaded by tools/setup.sh (or set RTOD_ARDUINO_EXAMPLES)")
    # the timeout catches a hang; on the gcov build (make coverage) a busy
    # loop() is never idle (each pass moves its counters, which the exact
    # fast-forward's memory check sees), so every pass runs: SerialEvent
    # takes ~80 s of CPU there against ~1 s
    from rtod_link.native import coverage_mode

    r = check_example(FOUND[name], "romeo", 10.0, timeout_s=600.0 if coverage_mode() else 120.0)
    assert r["status"] == "ok", r["detail"]
