"""What a failing rig test leaves behind (`--rig-artifacts DIR`, the pytest
plugin): each rig's files under DIR/<test id>/, so a red CI run can be read
without running it again.

- every target: `console.log` (the HUZZAH32's console lines as the rig heard
  them), `frames.log` (the messages the host received from the robot, with
  the host tick), `host/` (the host's timelines, trace and summary,
  HostStack.save);
- the lockstep emulator also: `events.tsv`, `trace.asc`, `pins.vcd`,
  `run.png` and `summary.json`, written as `rtod demo --out` writes them;
- `rtod emu` (emu-rt): `emu/` (its events.tsv, trace.asc, pins.vcd,
  run.png, summary.json: `rtod emu --out`) and `emu_stderr.log`.

Saving evidence never raises: a file that cannot be written is named in
`errors.txt` instead, and the test's own failure stays the one reported.
"""
from __future__ import annotations

import traceback
from pathlib import Path


def close_with_evidence(rig, folder: str | Path) -> list[str]:
    """Write what `rig` (a tools/rtod_tools/rig.py Rig) can tell about its run
    into `folder`, closing it on the way (a real-time emulator writes its
    files when it ends); returns the files written (relative to `folder`)."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    errors: list[str] = []

    def attempt(what: str, fn) -> None:
        try:
            fn()
        except Exception as e:  # noqa: BLE001 - evidence is best effort; the reason is kept
            errors.append(f"{what}: {type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}")

    attempt("console.log", lambda: (out / "console.log").write_text(
        "".join(f"{line}\n" for line in getattr(rig, "console_lines", []))))
    attempt("frames.log", lambda: (out / "frames.log").write_text("".join(
        f"{tick:10d}  {_describe(m)}\n" for tick, m in list(getattr(rig, "_messages", [])))))
    emu = getattr(rig, "emu", None)
    if emu is not None:
        from .demo import write_outputs

        attempt("emulator outputs", lambda: write_outputs(emu, out))
    else:
        stack = getattr(rig, "stack", None)
        if stack is not None:
            attempt("host", lambda: stack.save(out / "host"))
        if hasattr(rig, "keep_emu_out"):
            rig.keep_emu_out = out / "emu"
    attempt("close", rig.close)
    if getattr(rig, "emu_stderr", None) is not None:
        attempt("emu_stderr.log", lambda: (out / "emu_stderr.log").write_text(rig.emu_stderr))
    if errors:
        (out / "errors.txt").write_text("\n".join(errors))
    return sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())


def _describe(m) -> str:
    kind = getattr(getattr(m, "type", None), "name", None) or type(m).__name__
    values = getattr(m, "values", None)
    return f"{kind} {list(values)}" if values is not None else repr(m)
