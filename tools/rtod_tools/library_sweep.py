"""Third-party Arduino libraries on the native core: a measurement.

`python -m rtod_tools.library_sweep LIBS_DIR [--seconds 5] [--board romeo]
[--json] [LIB/EXAMPLE ...]` builds each named example of a library in
LIBS_DIR (a folder of library folders, as a sketchbook's libraries/; the
libraries are never part of this repository: get them with git or the
Library Manager) with `rtod sketch build --library LIBS_DIR`, runs it for
the given virtual seconds, each in its own process, and prints one line per
example (ok, the build error's first line, or the firmware error) and the
counts. Without examples named it takes `DEFAULT`: one example each of
twelve popular libraries (docs/third_party_libraries.md has the result).

An example folder is copied into a temporary sketch folder first (an
example is a sketch folder; the copy keeps the library's checkout
untouched and its build list entry leaves with the folder).
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: library folder / example folder: one example of each library, the first
#: that needs no hardware beyond what the rig models (or a peer it lacks)
DEFAULT = (
    "PID_v1/PID_Basic",
    "Stepper/stepper_oneRevolution",
    "LiquidCrystal/HelloWorld",
    "OneWire/DS18x20_Temperature",
    "Adafruit_BusIO/i2c_address_detect",
    "RTClib/softrtc",
    "Encoder/Basic",
    "TimerOne/Interrupt",
    "ArduinoJson/JsonGeneratorExample",
    "Bounce2/bounce_basic",
    "OneButton/SimpleOneButton",
    "Servo/Sweep",
)

#: the peer an example expects on its bus (an rtod_emu.stimulus file)
STIMULUS = {
    # it probes address 0x10 and stops in `while (1);` when nothing answers
    "Adafruit_BusIO/i2c_address_detect": "[[i2c]]\naddress = 0x10\nregisters = [0]\n",
}


def _example_dir(libs: Path, spec: str) -> Path:
    lib, ex = spec.split("/", 1)
    for cand in (libs / lib / "examples" / ex, libs / lib / "examples" / ex.replace("_", " ")):
        if cand.is_dir():
            return cand
    hits = sorted((libs / lib / "examples").rglob(f"{ex}.ino")) if (libs / lib / "examples").is_dir() else []
    if hits:
        return hits[0].parent
    raise FileNotFoundError(f"{spec}: no example folder {ex} in {libs / lib / 'examples'}")


def run_one(libs: Path, spec: str, board: str, seconds: float, work: Path, stimulus: str | None = None,
            timeout: float = 1800) -> dict:
    src = _example_dir(libs, spec)
    name = src.name.replace(" ", "_").replace("-", "_")
    sk = work / spec.split("/", 1)[0] / name
    if sk.exists():
        shutil.rmtree(sk)
    shutil.copytree(src, sk)
    ino = next(iter(sorted(sk.glob("*.ino"))), None)
    if ino is not None and ino.name != f"{name}.ino":
        ino.rename(sk / f"{name}.ino")
    cmd = [sys.executable, "-m", "rtod_tools.cli", "sketch", "run", str(sk), "--board", board, "--seconds",
           str(seconds), "--json", "--library", str(libs)]
    stimulus = stimulus if stimulus is not None else STIMULUS.get(spec)
    if stimulus:
        (sk.parent / f"{name}.stimulus.toml").write_text(stimulus)
        cmd += ["--stimulus", str(sk.parent / f"{name}.stimulus.toml")]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"example": spec, "ok": False, "stage": "run", "error": f"not done in {timeout:g} s (wall)"}
    row = {"example": spec, "ok": False}
    if p.returncode not in (0, 1) or not p.stdout.strip().startswith("{"):
        err = [ln for ln in p.stderr.splitlines() if "error" in ln.lower()]
        row["error"] = (err[0] if err else (p.stderr.strip().splitlines() or ["no output"])[-1])[:300]
        row["stage"] = "build"
        return row
    r = json.loads(p.stdout)
    row.update(stage="run", firmware_error=r["firmware_error"], serial_bytes=r["serial_out_bytes"],
               serial_head=r["serial_out"][:80], libraries=[Path(d).name for d in r.get("libraries", [])])
    row["ok"] = r["firmware_error"] is None
    return row


def sweep(prog: str, root: Path, specs, board: str, seconds: float, as_json: bool, stimuli: dict | None = None,
          timeout: float = 1800, width: int = 40) -> int:
    """`run_one` for each of `specs` under `root`, one line each (or the
    rows as JSON) and the counts; the exit status: 0 when every one ran
    with no firmware error, 2 when `root` is not a folder. `stimuli`: each
    spec's stimulus (none when missing; None: run_one's own STIMULUS)."""
    root = Path(root).expanduser().resolve()
    if not root.is_dir():
        print(f"{prog}: {root}: no such folder", file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory(prefix=f"rtod-{prog.replace('_', '')}-") as tmp:
        for spec in specs:
            try:
                row = run_one(root, spec, board, seconds, Path(tmp),
                              None if stimuli is None else stimuli.get(spec, ""), timeout)
            except (FileNotFoundError, ValueError) as e:
                row = {"example": spec, "ok": False, "stage": "find", "error": str(e)}
            rows.append(row)
            if not as_json:
                what = "ok" if row["ok"] else (row.get("firmware_error") or row.get("error"))
                extra = f" ({row.get('serial_bytes', 0)} serial bytes)" if row["ok"] else ""
                print(f"{spec:{width}s} {row['stage']:5s} {what}{extra}", flush=True)
    ok = sum(r["ok"] for r in rows)
    built = sum(r["stage"] == "run" for r in rows)
    if as_json:
        print(json.dumps({"rows": rows, "built": built, "ran_ok": ok, "total": len(rows)}, indent=1))
    else:
        print(f"-- {built} of {len(rows)} build, {ok} run {seconds:g} s with no firmware error ({board})")
    return 0 if ok == len(rows) else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtod_tools.library_sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("libs", help="a folder of library folders")
    ap.add_argument("examples", nargs="*", help="LIB/EXAMPLE (default: the twelve of DEFAULT)")
    ap.add_argument("--board", choices=("romeo", "huzzah32"), default="romeo")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    return sweep("library_sweep", Path(a.libs), a.examples or DEFAULT, a.board, a.seconds, a.json)


if __name__ == "__main__":
    sys.exit(main())
