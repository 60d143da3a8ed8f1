"""The --view / --web options of the real-time commands (`rtod host`,
`rtod emu`) and their check before a run, apart from the live view itself
(view/live.py: numpy, the recording, rerun) so that a command line is read,
and a bad one refused, without those (~0.1 s of CPU per process)."""
from __future__ import annotations

from .desktop import has_display


def add_arguments(p) -> None:
    """--view / --web for a real-time command."""
    p.add_argument("--view", action="store_true", help="stream the run live to the Rerun viewer (docs/view.md)")
    p.add_argument("--web", action="store_true", help="with --view: serve the web viewer on 127.0.0.1 and print "
                                                      "its URL instead of opening a window")


def check_args(args) -> str | None:
    """Why --view/--web cannot be honoured (before a run starts), or None."""
    if getattr(args, "web", False) and not getattr(args, "view", False):
        return "--web goes with --view"
    if getattr(args, "view", False):
        from .record import available

        if not available():
            return "--view needs rerun-sdk (pip install -e '.[view]')"
        if not getattr(args, "web", False) and not has_display():
            return "--view: no display for the viewer window (DISPLAY is not set): use --view --web"
    return None
