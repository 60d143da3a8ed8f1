"""A run that ends at a clean point on Ctrl-C or a kill: the host's
runners, the emulated robot in real time and the rig's console all stop
this way, so each still writes its report and traces."""
from __future__ import annotations

import contextlib
import signal
import threading
from typing import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def stop_on_signals(on_stop: Callable[[int], None]):
    """While inside: SIGINT and SIGTERM call `on_stop(signum)` (which should
    only set a flag) instead of killing the process, so a run ends at a clean
    point and still reports. A no-op outside the main thread (signals are
    only delivered there)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, lambda signum, _frame: on_stop(signum)) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
