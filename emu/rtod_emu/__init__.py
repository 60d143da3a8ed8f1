"""rtod_emu - the emulator side of the spiking-rtod rig.

Native boards (``rtod_emu.board.Board``) run the real Arduino sketches,
compiled against the rig's own Arduino core (``emu/core``), in virtual time.
The native modules are ``rtod_emu._romeo_ble``, ``rtod_emu._romeo_ble_test``,
``rtod_emu._huzzah32`` and the core's test probes ``rtod_emu._core_probe``
(ROMEO) / ``rtod_emu._core_probe32`` (HUZZAH32); build them with
``pip install --no-build-isolation -e .`` from the repository root.

Importing this package is cheap: submodules are imported on demand.
"""
