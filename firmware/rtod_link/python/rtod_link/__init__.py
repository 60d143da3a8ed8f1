"""rtod_link - what both sides of the rig speak, in Python: the UART frame
and UDP datagram codecs (protocol.py, the twin of the C++ library in
../../src), the event-trace kinds and files (trace.py), atomic output files
(atomic.py) and the clean stop on a signal (signals.py); and the service
both sides load their native modules through: a module is used only when it
was built from the sources in front of you, else rebuilt (native.py, with
the build logs of build_log.py).

The bottom layer: rtod_host (the PC) and rtod_emu (the emulated robot)
import it, it imports neither (docs/architecture.md, "Packages and layers";
the import-linter contracts in pyproject.toml)."""
