"""Every bad input of issue 22's red-team list: exit 2, one line on stderr,
no traceback, no file left behind; and SIGTERM / SIGINT to a command that
writes files leaves no temporary file."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _rtod(*args, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "rtod_tools.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout)


def _scenario(tmp: Path, name: str, body: str) -> Path:
    p = tmp / f"{name}.toml"
    p.write_text(f'name = "{name}"\nduration_s = 1.0\nfirmware = "romeo_ble"\n' + body)
    return p


def _bomb(tmp: Path) -> Path:
    """A small .rtodrec whose events.tsv decompresses to 300 MiB."""
    p = tmp / "bomb.rtodrec"
    with zipfile.ZipFile(p, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        z.writestr("recording.json", '{"format": "rtodrec", "version": 1}')
        z.writestr("stimulus.json", "{}")
        with z.open("events.tsv", "w") as f:
            block = b"\0" * (1 << 20)
            for _ in range(300):
                f.write(block)
    return p


def _big_sweep(tmp: Path) -> Path:
    p = tmp / "huge.toml"
    vals = ", ".join(str(i / 1000) for i in range(1000))
    p.write_text(f'scenario = "e4_arena"\nseeds = [1]\nmetrics = ["collisions"]\nduration_s = 1.0\n[grid]\n'
                 f'"links.udp.loss" = [{vals}]\n"links.udp.duplicate" = [{vals}]\n'
                 f'"links.udp.reorder" = [{vals}]\n')
    return p


def cases(tmp: Path) -> list[tuple[str, list]]:
    big = tmp / "big.tsv"
    big.write_text("t_ns\tkind\tdata\n" + "1" * 400 + "\tMOTOR\t00\n")
    for f in ("a.tsv", "b.tsv"):
        (tmp / f).write_text("t_ns\tkind\tdata\n1\tMOTOR\t00\n")
    sk = tmp / "blink"
    sk.mkdir()
    (sk / "blink.ino").write_text("void setup() {}\nvoid loop() {}\n")
    bad = {
        "box at 1e300 m": '[[arena.boxes]]\ncx = 1e300\ncy = 0.0\nw = 0.1\nh = 0.1\n',
        "1e9 m/s": '[robot]\nmax_wheel_speed_mps = 1e9\n',
        "1e-300 m wheel base": '[robot]\nwheel_base_m = 1e-300\n',
        "1e12 ms latency": '[links.udp]\nlatency_ms = 1e12\njitter_ms = 0.0\n',
        "seed 1e20": 'seed = 1e20\n',
        "seed 2^64": 'seed = 18446744073709551616\n',
        "arena 1e6 m": '[arena.walled]\nwidth = 1e6\nheight = 2.0\n',
        "event at 1e300 s": 'events = [[1e300, "uplink_down"]]\n',
        "unknown event": 'events = [[1.0, "explode"]]\n',
        "up_loss 2": '[links.udp]\nup_loss = 2.0\n',
    }
    out = [(f"scenario: {k}", ["demo", "--scenario", _scenario(tmp, f"bad{i}", v)])
           for i, (k, v) in enumerate(bad.items())]
    out += [
        ("rtod host --duration 1e308", ["host", "--duration", "1e308"]),
        ("rtod host --duration -1", ["host", "--duration", "-1"]),
        *[(f"sketch run --seconds {v}", ["sketch", "run", sk, "--seconds", v]) for v in ("nan", "inf", "1e308", "-1")],
        ("trace show, a 400-digit time", ["trace", "show", big]),
        ("trace compare --tolerance-us nan", ["trace", "compare", tmp / "a.tsv", tmp / "b.tsv", "--tolerance-us", "nan"]),
        ("a recording that decompresses to 300 MiB", ["replay", _bomb(tmp), "--against", _bomb(tmp)]),
        ("a sweep of 1e9 runs", ["sweep", _big_sweep(tmp), "--out", tmp / "sweep_out"]),
        ("a scenario network script without consent",
         ["demo", "--scenario", _scenario(tmp, "script", '[host]\nbackend = "pynn-rtod"\nnetwork = "x.py"\n')]),
    ]
    return out


def test_every_bad_input_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "x.py").write_text("raise SystemExit('ran')\n")
    for what, args in cases(tmp_path):
        before = set(os.listdir(tmp_path))
        t0 = time.monotonic()
        r = _rtod(*args, cwd=tmp_path)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2, (what, r.returncode, r.stderr[-2000:])
        assert len(lines) == 1 and "Traceback" not in r.stderr, (what, r.stderr[-2000:])
        assert time.monotonic() - t0 < 60, what           # sized and refused, not ground through
        left = set(os.listdir(tmp_path)) - before - {"sweep_out"}
        assert not left, (what, left)


@pytest.mark.parametrize("cmd,sig,delay", [
    (["demo", "--scenario", "e4_arena", "--out", "out"], signal.SIGTERM, 0.8),
    (["demo", "--scenario", "e4_arena", "--out", "out"], signal.SIGINT, 0.8),
    (["record", "--target", "emu", "--scenario", "e4_arena", "--out", "out/e4.rtodrec"], signal.SIGTERM, 0.8),
    (["record", "--target", "emu", "--scenario", "e4_arena", "--out", "out/e4.rtodrec"], signal.SIGINT, 0.8),
])
def test_an_interrupted_command_leaves_no_temporary_file(tmp_path, cmd, sig, delay):
    """Interrupted at several points of its run (and of its writing, for the
    late ones): whatever it finished is complete, nothing else is there."""
    # a command started with SIGINT ignored (this suite as a background job:
    # .ci/run) ignores it too, so the demo would run to its end uninterrupted:
    # a Python handler here is reset to the default in the child (exec), and
    # the child's Python then turns SIGINT into KeyboardInterrupt
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    rcs = []
    try:
        for k in range(4):
            rcs.append(_interrupt_once(tmp_path / f"run{k}", cmd, sig, delay, k))
    finally:
        signal.signal(signal.SIGINT, before)
    # the demo runs for seconds after it made its folder: the first signal,
    # sent right then, always ends it early (an interrupt's exit code)
    assert cmd[0] != "demo" or rcs[0] in (130, 143), rcs


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_an_interrupt_that_lands_in_a_destructor_still_ends_the_command(sig):
    """A signal whose KeyboardInterrupt is raised inside a __del__ (a
    ZipFile's in a garbage collection, as a demo's writer met it): Python
    cannot raise it there, so the rig's handler raises it again outside;
    no traceback, and the command ends."""
    script = (
        "import os, signal\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "from rtod_tools.cli import _sigterm_as_interrupt\n"
        "got = _sigterm_as_interrupt()\n"
        "class Closing:\n"
        "    def __del__(self):\n"
        f"        os.kill(os.getpid(), {int(sig)})\n"
        "        for _ in range(10000): pass\n"
        "try:\n"
        "    Closing()\n"
        "    for _ in range(10 ** 8): pass\n"
        "    print('ran to its end')\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', got)\n")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.stdout.split() == ["interrupted", f"[{int(sig)}]"], r   # the signal remembered, either one
    assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr, r.stderr


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_an_interrupt_inside_an_extension_modules_import_ends_the_command(sig, code):
    """A signal that lands while an extension module initialises comes out
    of the import as ImportError ("initialization failed"; seen under load
    with a demo interrupted at start-up): the command ends as interrupted,
    with no traceback. Here the import is build_parser's, made to fail the
    way such a module's does."""
    script = (
        "import os, signal, sys, time\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "from rtod_tools import cli\n"
        "def build_parser(argv=None):\n"
        "    try:\n"
        f"        os.kill(os.getpid(), {int(sig)})\n"
        "        time.sleep(5)\n"
        "    except KeyboardInterrupt as e:\n"
        "        raise ImportError('initialization failed') from e\n"
        "cli.build_parser = build_parser\n"
        "sys.exit(cli.main(['demo']))\n")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == code and "Traceback" not in r.stderr, (r.returncode, r.stderr[-2000:])


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130), (None, 1)])
def test_an_interrupt_inside_a_class_bodys_set_name_ends_the_command(sig, code):
    """A signal that lands in a descriptor's __set_name__ while a module
    defines a class comes out as RuntimeError ("Error calling __set_name__",
    the KeyboardInterrupt its cause; seen in matplotlib's import when a demo
    was interrupted before its figure on a clean clone's CI): the command
    ends as interrupted, with no traceback. The same RuntimeError with no
    signal behind it is a real error and keeps its traceback."""
    script = (
        "import os, signal, sys, time\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "from rtod_tools import cli\n"
        "class Descr:\n"
        "    def __set_name__(self, owner, name):\n"
        + (f"        os.kill(os.getpid(), {int(sig)})\n        time.sleep(5)\n" if sig is not None else
           "        raise ValueError('a real bug')\n") +
        "def build_parser(argv=None):\n"
        "    class C:\n"
        "        x = Descr()\n"
        "cli.build_parser = build_parser\n"
        "sys.exit(cli.main(['demo']))\n")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == code, (r.returncode, r.stderr[-2000:])
    if sig is None:
        assert "Error calling __set_name__" in r.stderr and "a real bug" in r.stderr, r.stderr[-2000:]
    else:
        assert "Traceback" not in r.stderr, r.stderr[-2000:]


def _interrupt_once(d: Path, cmd: list, sig: int, delay: float, k: int) -> int:
    """One run of `cmd` in d, sent `sig` 0.35 k s after it made its output
    folder; checks what it left and returns its exit code."""
    d.mkdir()
    p = subprocess.Popen([sys.executable, "-m", "rtod_tools.cli", *cmd], cwd=d, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    # past the interpreter's own start-up (a signal there is Python's, not
    # the command's): demo makes its --out folder before it runs
    t0 = time.monotonic()
    while not (d / "out").exists() and p.poll() is None and time.monotonic() - t0 < 5 + delay:
        time.sleep(0.01)
    time.sleep(0.35 * k)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert "Traceback" not in err, err
    left = [f for f in d.rglob("*") if ".partial" in f.name or f.name.endswith(".tmp")]
    assert not left, (cmd, k, left, err)
    return p.returncode


def test_an_interrupt_inside_a_recordings_member_write_stays_an_interrupt(tmp_path, monkeypatch):
    """A signal that comes while a member is written (ZipFile then refused
    to close with that member's handle open, and its ValueError hid the
    interrupt: a traceback from an interrupted `rtod record` on a clean
    clone's CI) is delivered at the archive's end: the save raises the
    interrupt, leaves no .tmp and nothing for ZipFile's __del__ to report."""
    import gc
    import zipfile

    from rtod_tools.replay.recording import Recording

    real = zipfile._get_compressor
    sent = []

    def compressor(*a, **k):
        if not sent:
            sent.append(os.getpid())
            os.kill(os.getpid(), signal.SIGTERM)   # inside the first member's write
        return real(*a, **k)

    def on_term(*_):
        raise KeyboardInterrupt
    monkeypatch.setattr(zipfile, "_get_compressor", compressor)
    unraisable = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    before = signal.signal(signal.SIGTERM, on_term)
    try:
        with pytest.raises(KeyboardInterrupt):
            Recording(meta={"target": "emu"}).save(tmp_path / "r.rtodrec")
        gc.collect()
    finally:
        signal.signal(signal.SIGTERM, before)
    assert sent and list(tmp_path.iterdir()) == [] and unraisable == []
