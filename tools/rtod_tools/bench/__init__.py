"""The bench as the rig sees it (docs/plugin.md, "Bench file" and
"Strategy"): one file that says what is on the bench (`benchfile`), how to
bring the robot to a known state before each test (`reset`), and the
labgrid-like states and transitions between them (`strategy`: off,
flashed, booted, session). The pytest side is `pytest_bench`."""
