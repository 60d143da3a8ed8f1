"""Scenario tests on one rig surface (tools/rtod_tools/rig.py).

The options, fixtures (`make_rig`, `rig`) and the `emu_only` marker come from
the rig's installed pytest plugin (tools/rtod_tools/pytest_plugin.py), the
same one any other repository gets:

    pytest hil_tests                          # --rig-target emu (default): lockstep emulator
    pytest hil_tests --rig-target emu-rt      # emulated robot in real time over loopback
    pytest hil_tests --rig-target bench --rig-robot 192.168.4.1:8888 --rig-bind 0.0.0.0:8889 \
        [--rig-console /dev/ttyUSB0] [--rig-logdir out/bench-logs]

Tests marked `emu_only` need the emulator's ground truth (pins, arena,
traces) and are skipped on the other targets.
"""
