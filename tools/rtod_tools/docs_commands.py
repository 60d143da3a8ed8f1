"""The command blocks of the README, docs/ and the examples, as CI runs them.

Every shell block in README.md, docs/*.md, the READMEs below the top level
and the usage lines in examples/* is either run (and must exit 0, or the code
its marker names) or carries a marker that says why not. A marker is an HTML
comment on the line before the block (invisible on the rendered page):

    <!-- ci: hardware -->                  needs boards, a SpiNNaker machine or a serial port: not run, listed
    <!-- ci: synopsis -->                  a usage line ([--opt], PLACEHOLDERS): not a command
    <!-- ci: skip: REASON -->              not run here, for the reason given (e.g. it is the suite itself)
    <!-- ci: reduce: PREFIX => ARGS -->    run, with ARGS added to each command that starts with PREFIX
                                           (the same code path, shorter: --duration 3, --sample 4); repeatable
    <!-- ci: rc N -->                      run; every command but the block's last must exit 0, the last N

Directives combine with `;`: `<!-- ci: reduce: rtod demo => --duration 5; rc 1 -->`
(a `skip:` reason runs to the end of the marker).
Each block runs as one bash script (`set -euo pipefail`; `$EDITOR` is `true`;
background jobs are ended at its end) in a scratch folder that links every
top-level entry of the tree but `out/`, so relative paths resolve as in the
tree and outputs stay in the scratch folder.

    python -m rtod_tools.docs_commands            # list every block and what CI does with it
    python -m rtod_tools.docs_commands --run      # run them all here (prints a summary)
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
COMMANDS = ("rtod", "make", "python", "python3", "pytest", "$EDITOR", "cd", "git", "mkdir", "cp", "dask",
            "avrdude", "rm", "lint-imports")
SHELL_FENCES = ("", "sh", "bash", "shell", "console")
MARKER = re.compile(r"^ {0,3}<!--\s*ci:\s*(.*?)\s*-->")   # (indented 4+: an example inside a block)
BLOCK_TIMEOUT_S = 600


class DocsError(ValueError):
    """A marker that cannot be read (the message names the file and line)."""


@dataclass
class Block:
    file: str                     # relative to the tree
    line: int                     # 1-based line of the block's first line
    text: str                     # the commands, as the reader sees them
    kind: str = "run"             # run | hardware | synopsis | skip
    reason: str = ""
    reduce: list[tuple[str, str]] = field(default_factory=list)
    rc: int = 0

    @property
    def id(self) -> str:
        return f"{self.file}:{self.line}"

    def script(self) -> str:
        """The block as it runs: continuation lines joined, the reductions applied."""
        lines = []
        for raw in re.sub(r"\\\n\s*", " ", self.text).splitlines():
            lines.append(_reduced(raw, self.reduce))
        return "\n".join(lines) + "\n"

    @property
    def paced(self) -> bool:
        """The block starts the real-time emulator (`rtod emu ... &`): it runs
        for its wall-clock seconds whatever the machine, so the suite runs it
        among its real-time tests (the `realtime` marker, docs/ci.md)."""
        return any(re.match(r"\s*rtod emu\b(?!-).*&\s*(#.*)?$", line) for line in self.script().splitlines())


def _reduced(line: str, reduce: list[tuple[str, str]]) -> str:
    stripped = line.lstrip()
    for prefix, args in reduce:
        if stripped.startswith(prefix + " ") or stripped == prefix:
            code, hash_, comment = _split_comment(line)
            code = code.rstrip()
            tail = ""
            if code.endswith("&"):
                code, tail = code[:-1].rstrip(), " &"
            return f"{code} {args}{tail}" + (f"  {hash_}{comment}" if hash_ else "")
    return line


def _split_comment(line: str) -> tuple[str, str, str]:
    """(code, '#', comment) at the first ' #' outside quotes."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i], "#", line[i + 1:]
    return line, "", ""


def _is_command_block(text: str) -> bool:
    for ln in text.splitlines():
        s = ln.strip()
        if not s or s.startswith("#"):
            continue
        return s.split()[0] in COMMANDS
    return False


def _apply_marker(b: Block, marker: str, where: str) -> None:
    head, sep, reason = marker.partition("skip:")      # a reason may hold anything, `;` included
    directives = [x.strip() for x in head.split(";")] + ([f"skip: {reason.strip()}"] if sep else [])
    for d in directives:
        if not d:
            continue
        if d in ("hardware", "synopsis", "run"):
            b.kind = d
        elif d.startswith("skip"):
            b.kind, b.reason = "skip", d[4:].lstrip(": ").strip()
            if not b.reason:
                raise DocsError(f"{where}: `ci: skip` needs a reason (`ci: skip: why`)")
        elif d.startswith("reduce"):
            spec = d[6:].lstrip(": ")
            prefix, sep, args = spec.partition("=>")
            if not sep or not prefix.strip() or not args.strip():
                raise DocsError(f"{where}: `ci: reduce: PREFIX => ARGS`, got {d!r}")
            b.reduce.append((prefix.strip(), args.strip()))
        elif re.fullmatch(r"rc\s+\d+", d):
            b.rc = int(d.split()[1])
        else:
            raise DocsError(f"{where}: unknown ci directive {d!r} (hardware, synopsis, skip: WHY, "
                            f"reduce: PREFIX => ARGS, rc N)")


def blocks_of_markdown(path: Path, rel: str) -> list[Block]:
    lines = path.read_text(encoding="utf-8").splitlines()
    out: list[Block] = []
    marker: tuple[str, int] | None = None
    i = 0
    while i < len(lines):
        ln = lines[i]
        m = MARKER.match(ln)
        if m:
            marker = (m.group(1), i + 1)
            i += 1
            continue
        fence = re.match(r"^(\s*)```\s*([\w+-]*)\s*$", ln)
        start = i
        body: list[str] | None = None
        if fence:
            indent, lang = fence.group(1), fence.group(2).lower()
            j = i + 1
            while j < len(lines) and not lines[j].strip().startswith("```"):
                j += 1
            body = [x[len(indent):] if x.startswith(indent) else x for x in lines[i + 1:j]]
            i = j + 1
            if lang not in SHELL_FENCES:
                body = None
            start += 1
        elif re.match(r"^( {4,})\S", ln) and (i == 0 or not lines[i - 1].strip() or MARKER.match(lines[i - 1])):
            ind = len(ln) - len(ln.lstrip())
            j = i
            while j < len(lines) and (lines[j].startswith(" " * ind) or not lines[j].strip()):
                j += 1
            while j > i and not lines[j - 1].strip():
                j -= 1
            body = [x[ind:] for x in lines[i:j]]
            i = j
        else:
            if ln.strip():
                marker = None      # a marker belongs to the block right after it
            i += 1
            continue
        if body is not None and _is_command_block("\n".join(body)):
            b = Block(rel, start + 1, "\n".join(body).rstrip() + "\n")
            if marker is not None:
                _apply_marker(b, marker[0], f"{rel}:{marker[1]}")
            out.append(b)
        marker = None
    return out


def blocks_of_example(path: Path, rel: str) -> list[Block]:
    """An example's usage lines: indented command lines in its docstring or
    comments (`    rtod demo --scenario examples/x.toml ...`); consecutive
    lines make one block (`rtod emu &` then the host against it)."""
    out: list[Block] = []
    prev = -2
    for n, ln in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        s = ln.lstrip("#").rstrip()
        if re.match(r"^\s{4,}(rtod|python3?) \S", s):
            if out and prev == n - 1:
                out[-1].text += s.strip() + "\n"
            else:
                out.append(Block(rel, n, s.strip() + "\n"))
            prev = n
    return out


def discover(root: Path = REPO) -> list[Block]:
    docs = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    for p in sorted(root.glob("*/**/README.md")):
        if not any(part in ("build", "out", "node_modules", ".git") for part in p.relative_to(root).parts):
            docs.append(p)
    blocks: list[Block] = []
    for p in docs:
        if p.is_file():
            blocks += blocks_of_markdown(p, p.relative_to(root).as_posix())
    for p in sorted((root / "examples").glob("*")):
        if p.suffix in (".py", ".toml") and p.is_file():
            blocks += blocks_of_example(p, p.relative_to(root).as_posix())
    return blocks


def scratch_folder(root: Path = REPO) -> tempfile.TemporaryDirectory:
    """A folder that looks like the tree (links to its entries) but has its own out/."""
    tmp = tempfile.TemporaryDirectory(prefix="rtod-docs-")
    for entry in root.iterdir():
        if entry.name not in ("out", ".git"):
            os.symlink(entry, Path(tmp.name) / entry.name)
    return tmp


PROLOGUE = """set -euo pipefail
export EDITOR=true MPLBACKEND=Agg
trap 'kill $(jobs -p) 2>/dev/null || true; wait 2>/dev/null || true' EXIT
"""


@dataclass
class Outcome:
    block: Block
    rc: int
    output: str

    @property
    def ok(self) -> bool:
        return self.rc == self.block.rc and not self.rig_traceback

    @property
    def rig_traceback(self) -> bool:
        """A traceback through the rig's own code (third-party programs a block
        starts in the background, e.g. `dask worker`, may log theirs when ended)."""
        for tb in self.output.split("Traceback (most recent call last):")[1:]:
            frames = re.findall(r'^\s+File "([^"]+)"', tb, re.M)
            if any(re.search(r"rtod_(emu|host|tools)|/examples/", f) for f in frames):
                return True
        return False


# a block that names a fixed address or port (the README's robot at
# 127.0.0.2:8888, host 127.0.0.1:8889; a Dask scheduler on 8786) runs only
# while it holds this machine-wide lock: two such blocks at once (pytest -n 2)
# would take each other's ports
FIXED_PORT = re.compile(r"\b\d{1,3}(?:\.\d{1,3}){3}:[1-9]\d{1,4}\b|--port\s+[1-9]\d*")
PORT_LOCK = Path(tempfile.gettempdir()) / "rtod-docs-fixed-ports.lock"


def run_block(b: Block, cwd: Path, timeout_s: float = BLOCK_TIMEOUT_S) -> Outcome:
    if not FIXED_PORT.search(b.text):
        return _run_block(b, cwd, timeout_s)
    import fcntl

    with open(PORT_LOCK, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            return _run_block(b, cwd, timeout_s)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _run_block(b: Block, cwd: Path, timeout_s: float) -> Outcome:
    script = PROLOGUE + b.script()
    if b.rc:   # every command but the last must succeed; the last gives the documented code
        body = b.script().rstrip().splitlines()
        last = max(i for i, ln in enumerate(body) if ln.strip() and not ln.lstrip().startswith("#"))
        script = PROLOGUE + "\n".join(body[:last]) + f"\nset +e\n{body[last]}\nexit $?\n"
    try:
        p = subprocess.run(["bash", "-c", script], cwd=cwd, capture_output=True, text=True, timeout=timeout_s,
                           stdin=subprocess.DEVNULL)
        return Outcome(b, p.returncode, p.stdout + p.stderr)
    except subprocess.TimeoutExpired as e:
        out = (e.stdout or b"").decode(errors="replace") if isinstance(e.stdout, bytes) else (e.stdout or "")
        return Outcome(b, -1, f"{out}\n(timed out after {timeout_s:g} s)")


def tally(blocks: list[Block]) -> dict[str, int]:
    t = {"run": 0, "hardware": 0, "synopsis": 0, "skip": 0}
    for b in blocks:
        t[b.kind] += 1
    return t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtod_tools.docs_commands", description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", action="store_true", help="run every runnable block (else: list them)")
    ap.add_argument("--only", metavar="FILE", help="only the blocks of this file (e.g. docs/sweeps.md)")
    args = ap.parse_args(argv)
    try:
        blocks = discover()
    except DocsError as e:
        print(f"docs_commands: {e}", file=sys.stderr)
        return 2
    if args.only:
        blocks = [b for b in blocks if b.file == args.only]
    failed = 0
    with scratch_folder() as cwd:
        for b in blocks:
            what = b.kind + (f" ({b.reason})" if b.reason else "")
            if not args.run or b.kind != "run":
                print(f"{b.id:40s} {what}")
                continue
            o = run_block(b, Path(cwd))
            print(f"{b.id:40s} {'ok' if o.ok else 'FAILED'} (exit {o.rc})", flush=True)
            if not o.ok:
                failed += 1
                print("    " + o.output[-3000:].replace("\n", "\n    "))
    t = tally(blocks)
    print(f"docs commands: {t['run']} blocks run{' ' if args.run else ' (listed)'}, {t['hardware']} need hardware, "
          f"{t['skip']} skipped with a reason, {t['synopsis']} usage synopses; {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
