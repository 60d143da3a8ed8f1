"""`rtod view FILE.rrd | DIR`: open a saved recording in the Rerun viewer
(the native window, or `--web`: the web viewer served on 127.0.0.1, its URL
printed). The viewer is rerun-sdk's own binary (the wheel ships it)."""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

from .desktop import free_port, has_display


class BadRecording(Exception):
    """A recording that cannot be opened (one line for the user)."""


def register(sub) -> None:
    p = sub.add_parser("view", help="open a run's Rerun recording (FILE.rrd or an output folder with run.rrd)",
                       description="Opens a recording written by `rtod demo` (--rrd FILE, or --out DIR's run.rrd) "
                                   "in the Rerun viewer, on the layout of docs/view.md.")
    p.add_argument("path", help="a .rrd file, or a folder holding run.rrd")
    p.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1 and print its URL "
                                                      "(runs until interrupted)")
    p.add_argument("--web-port", type=int, default=0, help="the web viewer's HTTP port (default: a free one)")
    p.add_argument("--check", action="store_true", help="only check that the recording opens and say what it holds")
    p.set_defaults(func=run)


def resolve(path: str | Path) -> Path:
    """The .rrd file named by `path` (a file, or a folder with run.rrd);
    BadRecording when there is none or it is not a complete recording."""
    p = Path(path)
    if p.is_dir():
        p = p / "run.rrd"
    if not p.is_file():
        raise BadRecording(f"{p}: no such recording" + (" (a folder needs run.rrd)" if p.name == "run.rrd" else ""))
    open_store(p)
    return p


def open_store(path: Path):
    """The recording's chunk store (rerun.chunk.LazyStore); BadRecording for
    a file that is not a complete Rerun recording (garbage, empty, cut short:
    a complete one ends with its footer)."""
    os.environ.setdefault("RUST_LOG", "error")   # rerun's own warnings would add lines to ours
    from ..arrow import without_pandas

    without_pandas()
    try:
        from rerun.chunk import RrdReader
    except ImportError:
        raise BadRecording("rerun-sdk is not installed (pip install -e '.[view]')") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = RrdReader(path)
            if not r.recordings():
                raise BadRecording(f"{path}: not a Rerun recording (it holds no recording)")
            return r.store()
    except BadRecording:
        raise
    except (RuntimeError, ValueError, OSError) as e:
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        if "footer" in why:
            why = "cut short (no footer): the run that wrote it did not finish"
        raise BadRecording(f"{path}: not a complete Rerun recording: {why}") from None


def check_rrd_target(path: str | None) -> str | None:
    """Why `--rrd path` cannot be written (before a run spends its time), or None."""
    if not path:
        return None
    from .record import available

    if not available():
        return "--rrd needs rerun-sdk (pip install -e '.[view]')"
    p = Path(path)
    if p.is_dir():
        return f"--rrd {p}: is a folder (give a file name, e.g. {p / 'run.rrd'})"
    if not p.parent.is_dir():
        return f"--rrd {p}: no folder {p.parent}"
    if not os.access(p.parent, os.W_OK):
        return f"--rrd {p}: cannot write to {p.parent}"
    return None


def viewer_binary() -> str:
    """The viewer shipped in rerun-sdk's wheel (rerun_cli), else `rerun` on PATH."""
    try:
        import rerun_cli

        b = Path(rerun_cli.__file__).parent / "rerun"
        if b.is_file():
            return str(b)
    except ImportError:
        pass
    found = shutil.which("rerun")
    if not found:
        raise BadRecording("the Rerun viewer is not installed (pip install -e '.[view]')")
    return found


def web_command(rrd: Path, web_port: int, grpc_port: int) -> list[str]:
    return [viewer_binary(), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web_port),
            "--port", str(grpc_port), str(rrd)]


def web_url(web_port: int, grpc_port: int) -> str:
    from urllib.parse import quote

    return f"http://127.0.0.1:{web_port}/?url={quote(f'rerun+http://127.0.0.1:{grpc_port}/relay', safe='')}"


def serve_web(rrd: Path, web_port: int = 0) -> tuple[subprocess.Popen, str]:
    """The web viewer serving `rrd` on loopback: (its process, its URL) once
    the URL answers; BadRecording when it does not start."""
    import urllib.request

    web_port = web_port or free_port()
    grpc_port = free_port()
    env = dict(os.environ, RUST_LOG=os.environ.get("RUST_LOG", "warn"))
    proc = subprocess.Popen(web_command(rrd, web_port, grpc_port), stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    url = web_url(web_port, grpc_port)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            err = (proc.stderr.read() or b"").decode(errors="replace").strip().splitlines()
            raise BadRecording(f"the web viewer exited ({proc.returncode}): {err[-1] if err else 'no message'}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=1) as r:
                if r.status == 200:
                    return proc, url
        except OSError:
            time.sleep(0.1)
    proc.terminate()
    raise BadRecording(f"the web viewer did not answer on 127.0.0.1:{web_port} within 30 s")


def summary_lines(store) -> list[str]:
    """What a recording holds: its entities and their row counts on rig_time."""
    from .record import TIMELINE

    static = set(store.reader(None).to_arrow_table().column_names)
    table = store.reader(TIMELINE).to_arrow_table()
    out = [f"{name}: static" for name in sorted(static) if ":" in name]
    for name in table.column_names:
        if name == TIMELINE or ":" not in name or name in static:
            continue
        col = table.column(name)
        out.append(f"{name}: {len(col) - col.null_count} rows")
    return out


def _interrupt(_signum, _frame):
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    try:
        rrd = resolve(args.path)
        if args.check:
            from .read import load

            for line in summary_lines(load(rrd)):
                print(line)
            return 0
        if args.web:
            import signal

            proc, url = serve_web(rrd, args.web_port)
            print(f"rtod view: web viewer at {url} (Ctrl-C stops it)", flush=True)
            before = signal.signal(signal.SIGTERM, _interrupt)
            try:   # SIGTERM as Ctrl-C: the viewer process goes with us
                return proc.wait()
            except KeyboardInterrupt:
                proc.terminate()
                proc.wait(timeout=10)
                return 0
            finally:
                signal.signal(signal.SIGTERM, before)
        if not has_display():
            raise BadRecording("no display for the viewer window (DISPLAY is not set): use --web")
        return subprocess.call([viewer_binary(), str(rrd)])
    except BadRecording as e:
        print(f"rtod view: {e}", file=sys.stderr)
        return 2
