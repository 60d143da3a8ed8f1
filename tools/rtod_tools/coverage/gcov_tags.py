"""gcov for gcovr, with the branch tags of lines that never ran.

gcovr reads gcov's text output when gcov's JSON format is older than the one
it parses (GCC 12 writes JSON version 1, gcovr 8 wants 2). In that text, GCC
12 tags a branch "(throw)" or "(fallthrough)" only when its block ran:

    call    0 returned 505
    branch  1 taken 505 (fallthrough)
    branch  2 taken 0 (throw)          <- a copy of the module where it ran
    branch  1 never executed
    branch  2 never executed           <- a copy where it never ran: no tag

so `--exclude-throw-branches` cannot drop the exception edge of a call on a
line that one object file never ran. gcovr then adds that object's untagged
edge to the other objects' lines (one source is compiled into several images:
huzzah32, huzzah32_auth, huzzah32_sta, the unit tests), and every call that
can throw shows an extra branch nobody can take.

This program is gcovr's `--gcov-executable`: it runs gcov as asked, then, if a
written `.gcov` file has untagged "never executed" branches, asks gcov for
the same counts as JSON (`--json-format --stdout --branch-probabilities`), whose branches carry
`throw` and `fallthrough` whether they ran or not, and adds the tags. The
JSON lists a line's branches in the text's order (checked: tags and counts of
every branch that ran must agree, else it stops with an error rather than
mislabel one).

    python -m rtod_tools.coverage.gcov_tags ARGS...   (gcov's own arguments)

RTOD_GCOV names the gcov to run (default `gcov`).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

_CREATING = re.compile(r"^Creating '(.+)'$")
_SOURCE_LINE = re.compile(r"^\s*[^:]+:\s*(\d+):")
_BLOCK_LINE = re.compile(r"^\s*[^:]+:\s*(\d+)-block\s+\d+")
_BRANCH = re.compile(r"^branch\s+\d+\s+(?:taken\s+(\d+)|(never executed))(?:\s+\((\w+)\))?\s*$")
_SOURCE_HEADER = re.compile(r"^\s*-:\s*0:Source:(.*)$")


class TagMismatch(RuntimeError):
    """gcov's text and JSON disagree: the tags cannot be added safely."""


def _tag(branch: dict) -> str | None:
    if branch.get("fallthrough"):
        return "fallthrough"
    if branch.get("throw"):
        return "throw"
    return None


def needs_tags(text: str) -> bool:
    """Whether a .gcov text has a "never executed" branch without a tag."""
    return any((m := _BRANCH.match(ln)) and m.group(2) and not m.group(3) for ln in text.splitlines())


def add_tags(text: str, lines: dict[int, list[dict]], where: str = "") -> tuple[str, int]:
    """The .gcov text with the tags of its untagged branches filled in from
    gcov's JSON branches per line; also how many tags were added."""
    out: list[str] = []
    cur: int | None = None
    index: dict[int, int] = {}
    added = 0
    for ln in text.splitlines(keepends=True):
        body = ln.rstrip("\n")
        m = _BRANCH.match(body)
        if m is None:
            b = _BLOCK_LINE.match(body) or _SOURCE_LINE.match(body)
            if b is not None:
                cur = int(b.group(1))
            out.append(ln)
            continue
        if cur is None:
            raise TagMismatch(f"{where}: a branch before any source line")
        k = index.get(cur, 0)
        index[cur] = k + 1
        js = lines.get(cur, [])
        if k >= len(js):
            raise TagMismatch(f"{where}:{cur}: text has branch #{k}, JSON has {len(js)}")
        want = _tag(js[k])
        taken, never, tag = m.groups()
        if never is None:
            if int(taken) != js[k]["count"] or tag != want:
                raise TagMismatch(f"{where}:{cur}: branch #{k} is {taken} ({tag}) in text, "
                                  f"{js[k]['count']} ({want}) in JSON")
        elif tag is None and want is not None:
            out.append(f"{body} ({want})\n" if ln.endswith("\n") else f"{body} ({want})")
            added += 1
            continue
        elif tag is not None and tag != want:
            raise TagMismatch(f"{where}:{cur}: branch #{k} is ({tag}) in text, ({want}) in JSON")
        out.append(ln)
    for line, n in index.items():
        if n != len(lines.get(line, [])):
            raise TagMismatch(f"{where}:{line}: text has {n} branches, JSON {len(lines[line])}")
    return "".join(out), added


def json_lines(doc: dict) -> dict[str, dict[int, list[dict]]]:
    """Branches per source file and line of one gcov JSON document."""
    files: dict[str, dict[int, list[dict]]] = {}
    for f in doc.get("files", []):
        per = files.setdefault(f["file"], {})
        for ln in f.get("lines", []):
            per.setdefault(ln["line_number"], []).extend(ln.get("branches", []))
    return files


def _data_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(the data files, the --object-directory options) of a gcov command line."""
    files, objdir = [], []
    it = iter(argv)
    for a in it:
        if a.startswith("--object-directory=") or a.startswith("--object-file="):
            objdir.append(a)
        elif a in ("-o", "--object-directory", "--object-file"):
            objdir += [a, next(it, "")]
        elif not a.startswith("-"):
            files.append(a)
    return files, objdir


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    gcov = os.environ.get("RTOD_GCOV", "gcov")
    r = subprocess.run([gcov, *argv], capture_output=True, text=True)
    sys.stdout.write(r.stdout)
    sys.stderr.write(r.stderr)
    if r.returncode != 0:
        return r.returncode
    written = [Path(m.group(1)) for ln in r.stdout.splitlines() if (m := _CREATING.match(ln.strip()))]
    untagged = [(p, t) for p in written if p.suffix == ".gcov" and p.exists() and needs_tags(t := p.read_text(errors="replace"))]
    if not untagged:
        return 0
    files, objdir = _data_args(argv)
    j = subprocess.run([gcov, "--json-format", "--stdout", "--branch-probabilities", *objdir, *files],
                       capture_output=True, text=True)
    if j.returncode != 0:
        sys.stderr.write(f"rtod gcov_tags: gcov --json-format failed: {j.stderr[-2000:]}\n")
        return j.returncode
    branches: dict[str, dict[int, list[dict]]] = {}
    for doc in j.stdout.splitlines():
        if doc.strip():
            branches.update(json_lines(json.loads(doc)))
    for path, text in untagged:
        src = next((m.group(1) for ln in text.splitlines()[:3] if (m := _SOURCE_HEADER.match(ln))), None)
        if src is None or src not in branches:
            sys.stderr.write(f"rtod gcov_tags: {path}: source {src!r} not in gcov's JSON\n")
            return 3
        try:
            fixed, _ = add_tags(text, branches[src], where=src)
        except TagMismatch as e:
            sys.stderr.write(f"rtod gcov_tags: {e}\n")
            return 3
        path.write_text(fixed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
